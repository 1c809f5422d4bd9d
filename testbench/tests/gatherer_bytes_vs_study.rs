//! Issue 11, "agreement with the cycle-accurate gatherer": on a recorded tile, the photon-map
//! bytes the gatherer fetches (`bytes_o` of `pm_photon_gatherer`) against the functional
//! bandwidth study's count (`pm_model::bandwidth`) for the same served order, map images (heap
//! layout) and cache geometry (`params::CACHE_*`, the study's `CacheConfig::default()`).
//!
//! The gatherer runs as its cycle model alone (`PhotonGatherer<PgProcessor>`, the `Dram` at its
//! defaults): that model is bit-exact to `rtl/pm_photon_gatherer.sv` in lockstep, every output
//! every cycle, `bytes_o` included (`tests/photon_gatherer.rs`, `pmsim cosim gatherer`), so its
//! figures at the Verilated shape (4 processors x 32 threads, 64 KiB) are the RTL's; the other
//! shapes (1 x 1, a larger cache, below) exist only as models (the RTL's `NumProc` and `Threads`
//! parameters; `PhotonGatherer::with_cache`). The tile is fed as `pmsim cosim gatherer` feeds a
//! recorded tile: its final gathers (`rc_to_pg`) and the controller's caustic and IS/Ravg
//! requests (`ctrl_to_pg`), which share the cache (the caustic map lies after the global one,
//! `RecordMemory::unified`); every result is checked by the scoreboard against the functional
//! gatherer. Fed so (both streams at once), the selector's final-gather priority serves every
//! request after the tile's last final gather; as built the tile is also fed with its requests
//! first (the recording's order within a tile, as the controller emits them in a frame), where
//! they run beside the first final gathers, and its final gathers alone (the study's own
//! scope). Observed each cycle: the jobs of every kind in the order the dispatch hands them to the processors
//! (the served order) and the processor each goes to, every record read the cache takes from a
//! processor port (port, thread, address), in the order it takes them, and the cache's event
//! log (lookups in S1, line fills).
//!
//! Asserted:
//! - records, per kind: each gather's reads on its thread (a read of a map's root starts a
//!   thread's next gather) contain the study's trace of that job (`bandwidth::job_trace`: final
//!   gathers and IS/Ravg requests search the global map alike, caustic requests the caustic
//!   map) in order, and equal it on at least the first k reads. They are not always equal: the
//!   processor's bound (the k-th distance) is updated when the insertion reaches the bank of
//!   list position k - 1, several cycles after the record's check, so a stack entry popped
//!   meanwhile is checked against the previous, larger bound and may be read (with the near
//!   path below it) where the functional search culls it; until k photons are held the bound
//!   is the maximum radius on both sides. Asserted too: a gather's first extra read is a far
//!   child (popped), its parent read on both sides. The lists and results are the same (the
//!   scoreboard); about 0.2 % more records are read;
//! - bytes, exact: the study's cache (`SetAssocCache`) fed the access sequence the gatherer's
//!   cache saw, with its timing (each lookup where the RTL's S1 decided it, each line written
//!   when it arrived from memory), takes the same decision at every lookup and fill, and its
//!   fills x 64 equal `bytes_o` and the bytes the memory served;
//! - bytes, no concurrency, exact: with one processor of one thread (one read outstanding, the
//!   jobs one after another, each miss's line written before the next read) `bytes_o` equals
//!   the one-at-a-time replay of the gatherer's own reads through the study's cache;
//! - bytes, a cache that holds the whole memory (both images; model only:
//!   `PhotonGatherer::with_cache`), exact: nothing is evicted, so the gatherer fetches each
//!   line it reads once (its compulsory bytes), whatever the concurrency, and the study its own;
//! - as built (4 x 32 concurrent traversals), the study's one-gather-at-a-time count of the
//!   same served order is lower (about 0.78 x on the Cornell tile): the reads of 128 traversals
//!   interleave, so the lines of one gather are evicted by the others' before it comes back to
//!   them. Every count lies between the compulsory bytes and 64 bytes per record read. Printed
//!   beside it: the same interleaved reads with every miss filled at once (separates the
//!   interleaving from the fill latency), and, for the final gathers, the study's own
//!   `bandwidth::replay` of them alone, its one-FIFO (arrival) order and its lazy hashed-queue
//!   order. Figures in docs/bandwidth.md, "Agreement with the cycle-accurate gatherer".
//!
//! With Verilator, the RTL runs the Cornell tile (final gathers and IS/Ravg requests) once in
//! lockstep too and must fetch the model's bytes (the same run, cycle for cycle).
//!
//! Deterministic (seed 1 unless `PM_SEED`); no wall-clock assertion.

use bitvec::prelude::*;
use pm_model::bandwidth::{self, CacheConfig, FgQuery, Job, JobTrace, SetAssocCache};
use pm_model::controller::packets::GatherRequest;
use pm_model::gatherer::functional::{Gatherer, ImageMap};
use pm_model::gatherer::memory::RecordMemory;
use pm_model::hw::pg_cache::{CacheEvent, CacheGeometry};
use pm_model::hw::pg_processor::PgProcessor;
use pm_model::hw::pg_processor::ProcessorPorts;
use pm_model::hw::pg_queues::{JobKind, PG_REQ_W, RC_FG_HIT_W};
use pm_model::hw::photon_gatherer::GathererPorts;
use pm_model::hw::photon_gatherer::PhotonGatherer;
use pm_model::num::QDir;
use pm_model::packet::{decode, Family};
use pm_model::params::{Params, QUEUE_SLOTS};
use pm_model::photon_map::{MapKind, MapView};
use pm_model::ray_caster::packets::FgHit;
use pm_model::render::driver::{self, Quiet};
use pm_model::render::streams::Recording;
use pm_model::render::Numerics;
use pm_model::sim::PortKind;
use pm_model::sim::{get_bits, CycleModel};
use pm_testbench::cosim::gatherer::{real_setup_of, tiles_of};
use pm_testbench::harness::lockstep::Stimulus;
use pm_testbench::stim::photon_gatherer::{GathererCfg, GathererStim, Tile};
use std::collections::BTreeSet;
use std::path::Path;
use std::rc::Rc;

fn seed() -> u64 {
    pm_model::sampling::seed_from_env(module_path!(), 1)
}

/// The job kinds, in `JobKind` order (the index of [`kind`]).
const KINDS: [&str; 3] = ["final gather", "caustic", "IS/Ravg"];

fn kind(j: &Job) -> usize {
    match j {
        Job::FinalGather(_) => JobKind::FinalGather as usize,
        Job::Caustic(_) => JobKind::Caustic as usize,
        Job::IsRavg(_) => JobKind::IsRavg as usize,
    }
}

/// Where the maps lie in the gatherer's memory, as `real_setup` lays them out
/// (`RecordMemory::unified`: the global image at 0, the caustic one at the next 4 KiB).
#[derive(Clone, Copy, Debug)]
struct Memory {
    caustic_base: Option<u32>,
    /// Bytes from 0 to the end of the last image.
    bytes: usize,
}

impl Memory {
    fn of(rec: &Recording) -> Memory {
        let c = rec.maps.get("caustic").map(|c| c.as_slice());
        let (v, base) = RecordMemory::unified(&rec.maps["global"], c);
        Memory {
            caustic_base: c.map(|_| base),
            bytes: v.len(),
        }
    }

    fn base(&self, m: MapKind) -> u32 {
        match m {
            MapKind::Indirect => 0,
            MapKind::Caustic => self.caustic_base.expect("a caustic map"),
        }
    }

    fn is_caustic(&self, addr: u32) -> bool {
        self.caustic_base.is_some_and(|b| addr >= b)
    }

    /// Byte address of node `node` of map `m`.
    fn address(&self, m: MapKind, node: u32) -> u32 {
        self.base(m) + bandwidth::record_address(node) as u32
    }

    /// The node an address of map `m` holds.
    fn node(&self, m: MapKind, addr: u32) -> u32 {
        (addr - self.address(m, 1)) / 16 + 1
    }

    /// The roots' addresses: a read of one starts a gather.
    fn roots(&self) -> Vec<u32> {
        let mut r = vec![self.address(MapKind::Indirect, 1)];
        if self.caustic_base.is_some() {
            r.push(self.address(MapKind::Caustic, 1));
        }
        r
    }
}

/// The functional gatherer over the recording's maps (the scoreboard's oracle's maps).
fn gatherer_of(rec: &Recording) -> Gatherer<'_> {
    fn map<'a>(b: &'a [u8], rec: &Recording) -> ImageMap<'a> {
        let view = MapView::parse(b).unwrap();
        ImageMap::new(view, rec.manifest.k as usize, rec.manifest.max_radius).unwrap()
    }
    Gatherer {
        global: map(&rec.maps["global"], rec),
        caustic: rec.maps.get("caustic").map(|c| map(c, rec)),
        params: Params::HARDWARE,
    }
}

/// What the gatherer's cycle model did on one tile.
struct Observed {
    /// Jobs in dispatch order, with the processor each went to.
    served: Vec<(Job, usize)>,
    /// Record reads in the order the cache took them from the processor ports: (port = the
    /// processor, id = its thread, byte address).
    reads: Vec<(usize, usize, u32)>,
    /// `bytes_o` at the end of the run.
    bytes_o: u64,
    /// Bytes the memory served.
    dram_bytes: u64,
    /// The cache's log replayed into `SetAssocCache`: lookups, of them hits, and fills (of
    /// them, lines of the caustic map).
    lookups: u64,
    lookup_hits: u64,
    fills: u64,
    caustic_fills: u64,
    cycles: u64,
}

/// The gatherer's shape: processors (`NumProc`), threads per processor (`Threads`) and the
/// cache's bytes (model only unless `CACHE_BYTES`).
#[derive(Clone, Copy, Debug)]
struct Shape {
    procs: usize,
    threads: usize,
    cache: usize,
}

impl Shape {
    /// As Verilated: `PG_PROCESSORS` x `PG_THREADS`, `CACHE_BYTES`.
    const HARDWARE: Shape = Shape {
        procs: pm_model::params::PG_PROCESSORS,
        threads: pm_model::gatherer::config::PG_THREADS,
        cache: pm_model::params::CACHE_BYTES,
    };
    /// No concurrency: one processor with one thread.
    const SERIAL: Shape = Shape {
        procs: 1,
        threads: 1,
        ..Self::HARDWARE
    };

    /// The study's cache of this shape: the gatherer's geometry with `cache` bytes.
    fn study_cache(&self) -> CacheConfig {
        CacheConfig {
            bytes: self.cache,
            ..CacheConfig::default()
        }
    }
}

fn run_gatherer(rec: &Recording, tiles: Vec<Tile>, shape: Shape, seed: u64) -> Observed {
    let setup = real_setup_of(rec).unwrap();
    let mem = Memory::of(rec);
    let mut cfg = GathererCfg::new(seed);
    cfg.pg_cfg = setup.pg_cfg.clone();
    let mut m = PhotonGatherer::with_cache(
        "pm_photon_gatherer",
        (0..shape.procs)
            .map(|_| PgProcessor::with_threads(&Params::HARDWARE, shape.threads))
            .collect(),
        PortKind::Packet("pg_res"),
        CacheGeometry {
            bytes: shape.cache,
            ..CacheGeometry::with_ports(shape.procs)
        },
    );
    let ports = m.ports().clone();
    let h = GathererPorts::bind(&ports);
    let g = m.core.cache.model.geometry();
    let study = shape.study_cache();
    assert_eq!(
        (g.bytes, g.line, g.ways),
        (study.bytes, study.line_bytes, study.ways),
        "the study's cache is the gatherer's"
    );
    if shape.cache == pm_model::params::CACHE_BYTES {
        assert_eq!(
            study,
            CacheConfig::default(),
            "the study's default is the gatherer's"
        );
    }
    m.core.cache.model.enable_log();
    let mut shadow = study.build().unwrap();
    let mut stim = GathererStim::new(
        &ports,
        cfg,
        Rc::new(tiles),
        setup.oracle.clone(),
        setup.image.clone(),
    );
    let board = stim.board.clone();
    let pp = m.core.procs[0].model.proc_ports().clone();
    let (mut inp, mut out, mut prev) = (
        vec![0u32; ports.in_words()],
        vec![0u32; ports.out_words()],
        vec![0u32; ports.out_words()],
    );
    let mut o = Observed {
        served: Vec::new(),
        reads: Vec::new(),
        bytes_o: 0,
        dram_bytes: 0,
        lookups: 0,
        lookup_hits: 0,
        fills: 0,
        caustic_fills: 0,
        cycles: 0,
    };
    let params = Params::HARDWARE;
    loop {
        stim.drive(o.cycles, &prev, &mut inp);
        m.eval(&inp, &mut out);
        // This cycle's handshakes, from the blocks' outputs before the edge. A job leaves the
        // queues when one is offered and some processor is ready (the dispatch then grants).
        let c = &m.core;
        let q = &c.queues.model;
        let ready = c.procs.iter().any(|p| pp.job_ready_o.bit(&p.out));
        let job = (q.job_valid() && ready).then(|| {
            let v = q.job_bits().view_bits::<Lsb0>();
            let (kind_q, job) = (
                q.job_kind(),
                match q.job_kind() {
                    JobKind::FinalGather => Job::FinalGather(
                        decode::<FgHit>(&v[..RC_FG_HIT_W], &params).expect("a served rc_fg_hit"),
                    ),
                    _ => GatherRequest::decode(&v[..PG_REQ_W], &params)
                        .expect("a served pg_req")
                        .into(),
                },
            );
            assert_eq!(
                kind(&job),
                kind_q as usize,
                "the word's type is the job's kind"
            );
            job
        });
        let cp = &c.cache.model.p;
        let taken = cp.req_valid_i.get(&c.cache.inp) & cp.req_ready_o.get(&c.cache.out);
        let addrs = cp.req_addr_i.words(&c.cache.inp);
        let ids = cp.req_id_i.words(&c.cache.inp);
        for (k, &a) in addrs.iter().enumerate() {
            if taken >> k & 1 == 1 {
                o.reads
                    .push((k, get_bits(ids, k * g.id_w, g.id_w) as usize, a));
            }
        }
        m.tick(&inp);
        // The edge drove `job_valid_i` of the processor the dispatch granted.
        if let Some(job) = job {
            let k = (0..m.core.procs.len())
                .find(|&k| pp.job_valid_i.bit(&m.core.procs[k].inp))
                .expect("a served job went to a processor");
            o.served.push((job, k));
        }
        for ev in m.core.cache.model.take_log() {
            match ev {
                CacheEvent::Lookup { cycle, addr, hit } => {
                    let w = shadow.probe(addr as u64);
                    assert_eq!(w.is_some(), hit, "cycle {cycle}: lookup {addr:#x}");
                    o.lookups += 1;
                    if let Some(w) = w {
                        shadow.touch(shadow.set_of(addr as u64), w);
                        o.lookup_hits += 1;
                    }
                }
                CacheEvent::Fill { cycle, addr, way } => {
                    assert!(
                        shadow.probe(addr as u64).is_none(),
                        "cycle {cycle}: {addr:#x}"
                    );
                    assert_eq!(
                        shadow.fill(addr as u64),
                        way,
                        "cycle {cycle}: fill {addr:#x}"
                    );
                    o.fills += 1;
                    o.caustic_fills += u64::from(mem.is_caustic(addr));
                }
            }
        }
        std::mem::swap(&mut prev, &mut out);
        o.cycles += 1;
        if let Some(why) = stim.finished() {
            assert_eq!(why, "done", "the gatherer's run stopped");
            break;
        }
    }
    o.bytes_o = h.bytes_o.get(&prev);
    let b = board.borrow();
    assert!(b.errors.is_empty(), "scoreboard: {:?}", b.errors);
    o.dram_bytes = b.mem.bytes;
    o
}

/// The study's query for a final-gather hit (only `hit` matters to a replay; the tile for the
/// queues' tile ends).
fn query(h: &FgHit, seq: u32) -> FgQuery {
    FgQuery {
        tile: 0,
        pixel: 0,
        seq,
        dir: QDir::default(),
        hit: h.hit.then_some((h.y, h.f_p.n)),
    }
}

/// `small` is a subsequence of `big` (in order, gaps allowed).
fn is_subsequence(small: &[u32], big: &[u32]) -> bool {
    let mut it = big.iter();
    small.iter().all(|x| it.any(|y| y == x))
}

/// The gatherer's reads split into gathers: on each (processor, thread) a read of a root
/// (node 1 of either map, its image's first record) starts the thread's next gather. Per
/// processor, in the order of their first reads.
fn segments(reads: &[(usize, usize, u32)], procs: usize, roots: &[u32]) -> Vec<Vec<Vec<u32>>> {
    let mut open: std::collections::BTreeMap<(usize, usize), usize> = Default::default();
    let mut segs: Vec<Vec<Vec<u32>>> = vec![Vec::new(); procs];
    for &(k, id, a) in reads {
        if roots.contains(&a) {
            open.insert((k, id), segs[k].len());
            segs[k].push(Vec::new());
        }
        let s = *open.get(&(k, id)).expect("a thread's first read is a root");
        segs[k][s].push(a);
    }
    segs
}

/// Cache misses x line of the record reads `addrs`, in order, through an empty cache, per tag
/// (`tags` of them).
fn one_cache_by(
    cache: CacheConfig,
    tags: usize,
    addrs: impl Iterator<Item = (usize, u32)>,
) -> Vec<u64> {
    let mut c: SetAssocCache = cache.build().unwrap();
    let mut by = vec![0u64; tags];
    for (t, a) in addrs {
        let before = c.stats().misses;
        c.access(a as u64);
        by[t] += (c.stats().misses - before) * cache.line_bytes as u64;
    }
    by
}

/// Cache misses x line of the record reads `addrs`, in order, through an empty cache.
fn one_cache(cache: CacheConfig, addrs: impl Iterator<Item = u32>) -> u64 {
    one_cache_by(cache, 1, addrs.map(|a| (0, a)))[0]
}

/// Distinct lines x line of `addrs`.
fn distinct_bytes(line: u64, addrs: impl Iterator<Item = u32>) -> u64 {
    addrs
        .map(|a| u64::from(a) / line)
        .collect::<BTreeSet<_>>()
        .len() as u64
        * line
}

/// The first tile of a `size` x `size` render of `scene` with `overrides`, recorded
/// (docs/streams.md): the recording and the tile, its final gathers and controller requests
/// (as `pm_testbench::cosim::gatherer` replays a tile).
fn record(scene: &str, size: u32, overrides: &[&str]) -> (Recording, Tile) {
    let path = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../scenes")
        .join(scene);
    let ov: Vec<String> = overrides.iter().map(|s| s.to_string()).collect();
    let mut s = pm_model::scene::load_with_run_overrides(&path, &ov).unwrap();
    s.set_image_size(size, size);
    let dir =
        std::env::temp_dir().join(format!("pm_bytes_vs_study_{}_{scene}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    driver::run(&s, Numerics::Packet, Some(&dir), &Quiet).unwrap();
    let rec = pm_model::render::streams::read(&dir).unwrap_or_else(|e| panic!("{e}"));
    std::fs::remove_dir_all(&dir).ok();
    let mut tiles = tiles_of(&rec);
    (rec, tiles.swap_remove(0))
}

/// What [`compare`] measured.
#[derive(Clone, Copy, Debug)]
struct Figures {
    bytes_o: u64,
    compulsory: u64,
    study_one: u64,
    hw_one: u64,
    interleaved: u64,
}

/// One kind's jobs and the records they read.
#[derive(Clone, Copy, Debug, Default)]
struct KindFigures {
    jobs: usize,
    /// Jobs that search (final gathers that hit; requests with a map to search).
    searching: usize,
    study_records: u64,
    records: u64,
    /// Gathers that read more than the study's trace, and the most extra reads in one.
    extra_gathers: usize,
    max_extra: usize,
}

/// Run the gatherer of `shape` on `tile` and compare with the study; prints the figures.
fn compare(what: &str, rec: &Recording, tiles: Vec<Tile>, shape: Shape) -> Figures {
    let params = Params::HARDWARE;
    let arrival: Vec<FgHit> = tiles
        .iter()
        .flat_map(|t| &t.fg)
        .map(|w| decode(&w.view_bits::<Lsb0>()[..RC_FG_HIT_W], &params).unwrap())
        .collect();
    let requests: usize = tiles.iter().map(|t| t.req.len()).sum();

    let t0 = std::time::Instant::now();
    let o = run_gatherer(rec, tiles, shape, seed());
    assert_eq!(
        o.served.len(),
        arrival.len() + requests,
        "every job served once"
    );

    let g = gatherer_of(rec);
    let mem = Memory::of(rec);
    let k = rec.manifest.k as usize;
    let cache = shape.study_cache();
    let line = cache.line_bytes as u64;
    let procs = shape.procs;

    // (a) The records read, job by job: the study's trace of each served job (record
    // addresses in the gatherer's memory, in read order), and the reads of the thread that
    // ran it.
    let traces: Vec<Option<(MapKind, Vec<u32>)>> = o
        .served
        .iter()
        .map(|(j, _)| {
            bandwidth::job_trace(&g, j).unwrap().map(|t: JobTrace| {
                let a = t.nodes.iter().map(|&n| mem.address(t.map, n)).collect();
                (t.map, a)
            })
        })
        .collect();
    let mut hw_traces: Vec<Option<Vec<u32>>> = vec![None; o.served.len()];
    for (p, segs) in segments(&o.reads, procs, &mem.roots())
        .into_iter()
        .enumerate()
    {
        // The jobs dispatched to processor p that search, in dispatch order; each segment is
        // the earliest one not yet matched whose study trace it contains in order (threads
        // may issue their first reads out of dispatch order).
        let mut free: Vec<usize> = (0..o.served.len())
            .filter(|&j| o.served[j].1 == p && traces[j].is_some())
            .collect();
        for seg in segs {
            let at = free
                .iter()
                .position(|&j| is_subsequence(&traces[j].as_ref().unwrap().1, &seg))
                .unwrap_or_else(|| {
                    panic!(
                        "processor {p}: a gather of {} reads matches no job",
                        seg.len()
                    )
                });
            hw_traces[free.remove(at)] = Some(seg);
        }
        assert!(
            free.is_empty(),
            "processor {p}: {} jobs read nothing",
            free.len()
        );
    }
    let mut kinds = [KindFigures::default(); 3];
    for (j, (t, hw)) in traces.iter().zip(&hw_traces).enumerate() {
        let kf = &mut kinds[kind(&o.served[j].0)];
        kf.jobs += 1;
        let (Some((map, t)), Some(hw)) = (t, hw) else {
            assert!(
                t.is_none() && hw.is_none(),
                "job {j}: a search on one side only"
            );
            continue;
        };
        // Until k photons are held the bound is the maximum radius on both sides, so the
        // first k reads (at least) are the same; after that the hardware may read more.
        let same = t.iter().zip(hw).take_while(|(a, b)| a == b).count();
        assert!(
            same == t.len() || same >= k,
            "job {j}: the reads differ after {same} of {} (k = {k})",
            t.len()
        );
        if same < hw.len() {
            // The first extra read is a far child, popped from the stack: a subtree the
            // functional search culled when it popped it, its parent read on both sides.
            let node = |a: u32| mem.node(*map, a);
            let first = node(hw[same]);
            assert!(
                first > 1 && t[..same].iter().any(|&a| node(a) == first / 2),
                "job {j}: the first extra read (node {first}) is not a child of a node read"
            );
            let parent_pos = t[..same]
                .iter()
                .position(|&a| node(a) == first / 2)
                .unwrap();
            assert!(
                parent_pos + 1 < same && node(t[parent_pos + 1]) != first,
                "job {j}: node {first} is a near child (read right after its parent)"
            );
        }
        kf.searching += 1;
        kf.records += hw.len() as u64;
        kf.study_records += t.len() as u64;
        if hw.len() > t.len() {
            kf.extra_gathers += 1;
            kf.max_extra = kf.max_extra.max(hw.len() - t.len());
        }
    }
    let records: u64 = kinds.iter().map(|f| f.records).sum();
    let study_records: u64 = kinds.iter().map(|f| f.study_records).sum();
    assert_eq!(
        records,
        o.reads.len() as u64,
        "every read belongs to a gather"
    );
    assert_eq!(kinds[0].jobs, arrival.len(), "every final gather served");

    // (b) The gatherer's bytes: the study's cache fed the gatherer's timed access sequence
    // (checked decision by decision in `run_gatherer`).
    assert_eq!(
        o.fills * line,
        o.bytes_o,
        "fills of the replayed log x line = bytes_o"
    );
    assert_eq!(o.bytes_o, o.dram_bytes, "bytes_o = bytes the memory served");

    // (c) The study's one-at-a-time counts, and the decomposition of the difference. Each
    // kind's share: the misses its own reads cause in the one-at-a-time replay.
    let study_by_kind = one_cache_by(
        cache,
        KINDS.len(),
        traces.iter().enumerate().flat_map(|(j, t)| {
            let kd = kind(&o.served[j].0);
            t.iter()
                .flat_map(move |t| t.1.iter().map(move |&a| (kd, a)))
        }),
    );
    let study_one: u64 = study_by_kind.iter().sum();
    let study_addrs = || traces.iter().flatten().flat_map(|t| t.1.iter().copied());
    let hw_one = one_cache(cache, hw_traces.iter().flatten().flatten().copied());
    let interleaved = one_cache(cache, o.reads.iter().map(|r| r.2));
    let compulsory = distinct_bytes(line, study_addrs());
    // The final gathers alone through the study's own `replay` (its scope): served order,
    // arrival order (one FIFO) and its lazy hashed queues on the arrival order.
    let fg_only = |t: &(usize, &Option<(MapKind, Vec<u32>)>)| kind(&o.served[t.0].0) == 0;
    let fg_addrs = || {
        traces
            .iter()
            .enumerate()
            .filter(fg_only)
            .flat_map(|(_, t)| t.iter().flat_map(|t| t.1.iter().copied()))
    };
    let served_q: Vec<FgQuery> = o
        .served
        .iter()
        .filter_map(|(j, _)| match j {
            Job::FinalGather(h) => Some(h),
            _ => None,
        })
        .enumerate()
        .map(|(i, h)| query(h, i as u32))
        .collect();
    let all: Vec<usize> = (0..served_q.len()).collect();
    let fg_served = bandwidth::replay(&served_q, &all, &g.global, cache).unwrap();
    assert_eq!(fg_served.records_read, kinds[0].study_records);
    assert_eq!(
        fg_served.cache.bytes_fetched,
        one_cache(cache, fg_addrs()),
        "the study's replay is its traces through one cache"
    );
    assert_eq!(
        fg_served.distinct_lines * line,
        distinct_bytes(line, fg_addrs())
    );
    let arrival_q: Vec<FgQuery> = arrival
        .iter()
        .enumerate()
        .map(|(i, h)| query(h, i as u32))
        .collect();
    let fifo = bandwidth::replay(&arrival_q, &all, &g.global, cache).unwrap();
    let (lazy_order, _) = bandwidth::order::through_queues(&arrival_q, &all, QUEUE_SLOTS);
    let lazy = bandwidth::replay(&arrival_q, &lazy_order, &g.global, cache).unwrap();

    // Where the requests fall in the served order (the selector serves them only while every
    // hash queue is empty).
    let last_fg = o.served.iter().rposition(|(j, _)| kind(j) == 0);
    let early = last_fg.map_or(0, |l| {
        o.served[..l].iter().filter(|(j, _)| kind(j) != 0).count()
    });

    let hw = o.bytes_o;
    let r = |x: u64| x as f64 / hw as f64;
    let mut per_kind = String::new();
    for (name, (f, b)) in KINDS.iter().zip(kinds.iter().zip(&study_by_kind)) {
        if f.jobs == 0 {
            continue;
        }
        per_kind.push_str(&format!(
            "\n    {name}: {} jobs ({} search), records read: study {}, gatherer {} (+{}, \
             {:.3} %, in {} gathers, at most {} in one); study one at a time: {b} bytes",
            f.jobs,
            f.searching,
            f.study_records,
            f.records,
            f.records - f.study_records,
            100.0 * (f.records - f.study_records) as f64 / f.study_records.max(1) as f64,
            f.extra_gathers,
            f.max_extra,
        ));
    }
    println!(
        "{what}, {} processors x {} threads, {} KiB cache, seed {}: {} jobs ({} search), \
         {} cycles; requests served before the last final gather: {early} of \
         {requests}{per_kind}\n  \
         records read: study {study_records}, gatherer {records} (+{}, {:.3} %)\n  \
         bytes (/ gatherer):\n  \
         gatherer bytes_o {hw} (global map {}, caustic map {}; = the study's cache fed its timed \
         log: {} lookups, {} hits, {} fills)\n  \
         study, served order, one gather at a time {study_one} ({:.4})\n  \
         the gatherer's own reads per gather, one at a time {hw_one} ({:.4})\n  \
         the gatherer's reads interleaved as its cache took them, every miss filled at once \
         {interleaved} ({:.4})\n  \
         final gathers alone, study's replay: served order {} ({:.4}); arrival order (one FIFO) \
         {} ({:.4}); lazy hashed queues on the arrival order {} ({:.4})\n  \
         compulsory {compulsory} ({:.4}); 64 B per record read {} ({:.4}); the maps span {} \
         bytes of memory [{:.1} s]",
        shape.procs,
        shape.threads,
        shape.cache >> 10,
        seed(),
        o.served.len(),
        kinds.iter().map(|f| f.searching).sum::<usize>(),
        o.cycles,
        records - study_records,
        100.0 * (records - study_records) as f64 / study_records as f64,
        (o.fills - o.caustic_fills) * line,
        o.caustic_fills * line,
        o.lookups,
        o.lookup_hits,
        o.fills,
        r(study_one),
        r(hw_one),
        r(interleaved),
        fg_served.cache.bytes_fetched,
        r(fg_served.cache.bytes_fetched),
        fifo.cache.bytes_fetched,
        r(fifo.cache.bytes_fetched),
        lazy.cache.bytes_fetched,
        r(lazy.cache.bytes_fetched),
        r(compulsory),
        records * line,
        r(records * line),
        mem.bytes,
        t0.elapsed().as_secs_f64(),
    );
    for (what, b) in [
        ("gatherer", hw),
        ("study, served order", study_one),
        ("own reads one at a time", hw_one),
        ("interleaved", interleaved),
    ] {
        assert!(
            compulsory <= b && b <= records * line,
            "{what}: {b} outside [{compulsory}, {}]",
            records * line
        );
    }
    if cache.bytes >= mem.bytes {
        // A cache that holds the whole memory (a contiguous range: no set gets more lines than
        // it has ways) never evicts: every line is fetched once, whatever the concurrency
        // (a read of a line in flight merges into its MSHR) and whatever the order.
        // (Each side's own compulsory bytes: the gatherer's extra reads touch a few more lines.)
        let hw_compulsory = distinct_bytes(line, o.reads.iter().map(|r| r.2));
        assert_eq!(
            hw, hw_compulsory,
            "a cache holding the memory: bytes_o = compulsory"
        );
        assert_eq!(interleaved, hw_compulsory);
        assert_eq!(hw_one, hw_compulsory);
        assert_eq!(study_one, compulsory, "the study too");
    }
    if shape.procs * shape.threads == 1 {
        // No concurrency: one thread with one read outstanding takes its jobs one at a time
        // and each miss's line is written before its next read, so the gatherer's cache sees
        // exactly the one-at-a-time sequence of its own reads, and fetches what the study's
        // cache fetches for it.
        assert!(
            o.reads
                .iter()
                .map(|r| r.2)
                .eq(hw_traces.iter().flatten().flatten().copied()),
            "one thread reads its gathers one after another"
        );
        assert_eq!(hw, hw_one, "one thread: bytes_o = the one-at-a-time replay");
    }
    Figures {
        bytes_o: hw,
        compulsory,
        study_one,
        hw_one,
        interleaved,
    }
}

/// Final gathers and controller requests the serial gatherer (one thread) runs: about 1.5-2 M
/// cycles.
const SERIAL_GATHERS: usize = 200;
const SERIAL_REQUESTS: usize = 100;

/// The smallest power-of-two cache that holds `bytes`.
fn cache_holding(bytes: usize) -> usize {
    bytes.next_power_of_two()
}

/// The tile's controller requests, then (after a tile end) its final gathers: the recording's
/// order within a tile (docs/streams.md), as the controller emits them in a frame. Fed this
/// way the requests are served first and run beside the first final gathers; fed as
/// `pmsim cosim gatherer` feeds a tile (both streams at once) the selector's final-gather
/// priority serves every request after the last final gather.
fn requests_first(tile: &Tile) -> Vec<Tile> {
    vec![
        Tile {
            fg: Vec::new(),
            req: tile.req.clone(),
        },
        Tile {
            fg: tile.fg.clone(),
            req: Vec::new(),
        },
    ]
}

/// The recorded tile as `pmsim cosim gatherer` feeds it (final gathers and controller
/// requests at once) through the gatherer as built and through one whose cache holds the
/// whole memory (model only); its first [`SERIAL_GATHERS`] final gathers and
/// [`SERIAL_REQUESTS`] requests through a gatherer with one processor of one thread; as
/// built, the requests first ([`requests_first`]) and the final gathers alone.
fn check_scene(scene: &str, overrides: &[&str]) {
    let (rec, tile) = record(scene, 16, overrides);
    let mut first = tile.clone();
    first.fg.truncate(SERIAL_GATHERS);
    first.req.truncate(SERIAL_REQUESTS);
    let whole = Shape {
        cache: cache_holding(Memory::of(&rec).bytes),
        ..Shape::HARDWARE
    };
    let mut fg = tile.clone();
    fg.req.clear();
    let hw = Shape::HARDWARE;
    let all = compare(scene, &rec, vec![tile.clone()], hw);
    compare(scene, &rec, vec![tile.clone()], whole);
    compare(scene, &rec, vec![first], Shape::SERIAL);
    let before = compare(
        &format!("{scene}, requests first"),
        &rec,
        requests_first(&tile),
        hw,
    );
    let alone = compare(&format!("{scene}, final gathers alone"), &rec, vec![fg], hw);
    let add = |f: &Figures| {
        format!(
            "{} ({:+.2} %)",
            f.bytes_o as i64 - alone.bytes_o as i64,
            100.0 * (f.bytes_o as f64 / alone.bytes_o as f64 - 1.0)
        )
    };
    println!(
        "{scene}: the controller's requests add to the final gathers' {} bytes_o: {} fed at \
         once, {} first",
        alone.bytes_o,
        add(&all),
        add(&before)
    );
}

/// One 16 x 16 tile of the Cornell box (16 final-gather rays per pixel; no caustic map: its
/// requests are IS/Ravg requests).
#[test]
fn cornell_tile_bytes_equal_the_study_on_the_gatherers_access_sequence() {
    check_scene("cornell_box.toml", &["final_gather_rays=16"]);
}

/// The same on the caustics scene: caustic requests too, in the caustic map (in memory after
/// the global one).
#[test]
fn caustics_tile_bytes_equal_the_study_on_the_gatherers_access_sequence() {
    check_scene("cornell_caustics.toml", &["final_gather_rays=16"]);
}

/// The Cornell tile at the render's defaults (64 final-gather rays per pixel), and on its first
/// 1000 final gathers the sweeps over processors x threads and over the cache's size (about a
/// minute, not in CI: `cargo test --profile ci -p pm-testbench --test gatherer_bytes_vs_study
/// -- --ignored --nocapture`; docs/bandwidth.md has the tables). Final gathers only (the
/// tables' scope).
#[test]
#[ignore]
fn cornell_tile_at_the_render_defaults_and_concurrency() {
    let scene = "cornell_box.toml";
    let (rec, mut tile) = record(scene, 16, &[]);
    tile.req.clear();
    let mut first = tile.clone();
    first.fg.truncate(1000);
    compare(scene, &rec, vec![tile], Shape::HARDWARE);
    let mut table = String::from(
        "| processors x threads | bytes_o | study, served order (/ bytes_o) | own reads one at a time | interleaved, filled at once |\n|---|---:|---:|---:|---:|\n",
    );
    for (procs, threads) in [(1, 1), (1, 4), (1, 32), (4, 1), (4, 8), (4, 32), (8, 32)] {
        let shape = Shape {
            procs,
            threads,
            ..Shape::HARDWARE
        };
        let f = compare(scene, &rec, vec![first.clone()], shape);
        let r = |x: u64| x as f64 / f.bytes_o as f64;
        table.push_str(&format!(
            "| {procs} x {threads} | {} | {} ({:.4}) | {} ({:.4}) | {} ({:.4}) |\n",
            f.bytes_o,
            f.study_one,
            r(f.study_one),
            f.hw_one,
            r(f.hw_one),
            f.interleaved,
            r(f.interleaved)
        ));
    }
    println!("first 1000 final gathers of the tile:\n{table}");
    // The concurrency's cost against the cache's size (4 x 32).
    let mut table = String::from(
        "| cache | bytes_o | study, served order (/ bytes_o) | compulsory |\n|---|---:|---:|---:|\n",
    );
    let image = Memory::of(&rec).bytes;
    for kib in [16, 64, 256, 1024, 4096, cache_holding(image) >> 10] {
        let shape = Shape {
            cache: kib << 10,
            ..Shape::HARDWARE
        };
        let f = compare(scene, &rec, vec![first.clone()], shape);
        table.push_str(&format!(
            "| {kib} KiB | {} | {} ({:.4}) | {} |\n",
            f.bytes_o,
            f.study_one,
            f.study_one as f64 / f.bytes_o as f64,
            f.compulsory
        ));
    }
    println!("first 1000 final gathers of the tile, 4 x 32, image {image} bytes:\n{table}");
}

/// The RTL itself on the Cornell tile (final gathers and IS/Ravg requests), in lockstep with
/// its cycle model (every output every cycle, `bytes_o` included): it fetches the bytes the
/// model-only run above measured.
#[cfg(pm_rtl)]
#[test]
fn cornell_tile_rtl_fetches_the_models_bytes() {
    use pm_testbench::cosim::gatherer::{run_tiles, Procs};
    use pm_testbench::harness::lockstep::VcdMode;
    let (rec, tile) = record("cornell_box.toml", 16, &["final_gather_rays=16"]);
    assert!(!tile.req.is_empty(), "the tile's IS/Ravg requests are fed");
    let o = run_gatherer(&rec, vec![tile.clone()], Shape::HARDWARE, seed());
    let setup = Rc::new(real_setup_of(&rec).unwrap());
    let r = run_tiles(
        Rc::new(vec![tile]),
        GathererCfg::new(seed()),
        VcdMode::Off,
        &Procs::Real(setup),
    )
    .unwrap();
    if let Some(mm) = &r.outcome.mismatch {
        panic!("{mm}");
    }
    let b = r.board.borrow();
    assert!(b.errors.is_empty(), "{:?}", b.errors);
    assert_eq!(r.outcome.stopped.as_deref(), Some("done"), "{:?}", b.stuck);
    assert_eq!(r.outcome.cycles, o.cycles, "the same run");
    assert_eq!(b.mem.bytes, o.bytes_o, "the RTL's fetched bytes");
    println!(
        "RTL in lockstep: {} jobs, {} cycles, {} bytes fetched ({:.1} s)",
        o.served.len(),
        r.outcome.cycles,
        b.mem.bytes,
        r.secs
    );
}
