//! The photon processor (`rtl/pm_pg_processor.sv`, seed section 7.3.4: pipelined, several
//! hardware threads) in lockstep with its cycle model (`pm_model::hw::pg_processor::
//! PgProcessor`), every port every cycle, with the tagged record port served by `RecordMemory`
//! (seeded random latency, out-of-order responses, long stalls) and the result port under
//! random backpressure; every result is also compared with the functional gatherer
//! (`Gatherer::fg/caustic/is_ravg`) bit for bit, independently of timing. Jobs: random ones on
//! traced maps, and the recorded requests of small Cornell-box and caustics renders. Mutations
//! of the model (a wrong tag routing, a wrong tie-break, a missing cull, a flipped result bit)
//! are caught at their first differing cycle; the SVAs and the watchdog are live. Seeds come
//! from `PM_SEED` (printed).
// The RTL exists only when build.rs found Verilator.
#![cfg(pm_rtl)]

use glam::DVec3;
use pm_model::controller::packets::{CausticRequest, GatherRequest, IsRavgRequest};
use pm_model::gatherer::config::{job_kind, PgConfig, K_MAX};
use pm_model::gatherer::functional::{GatherStats, Gatherer, ImageMap};
use pm_model::gatherer::memory::{Latency, RecordMemory};
use pm_model::gatherer::packets::GatherResult;
use pm_model::hw::pg_processor::{PgProcessor, ProcMutation};
use pm_model::hw::pg_queues::JobKind;
use pm_model::num::{Fp16, QDir, QPos};
use pm_model::packet::{encode, Family, PacketBits, PartialBrdf, PixelOffset, Rgb16};
use pm_model::params::Params;
use pm_model::photon_map::trace::{trace_photons, TraceOptions};
use pm_model::photon_map::MapView;
use pm_model::ray_caster::packets::FgHit;
use pm_model::render::driver::{self, Quiet};
use pm_model::render::Numerics;
use pm_model::scene::{self, Scene};
use pm_model::sim::CycleModel;
use pm_testbench::cosim::gatherer::{read_tiles, real_setup_of};
use pm_testbench::harness::lockstep::{run, Injection, Options, Outcome, Stimulus};
use pm_testbench::stim::pg_processor::{PgJob, PgLog, PgStim, ResPressure, RESET_CYCLES};
use pm_testbench::verilated::PM_PG_PROCESSOR;
use rand::{Rng, SeedableRng};
use rand_pcg::Pcg64;
use std::cell::RefCell;
use std::path::Path;
use std::rc::Rc;

fn seed(name: &str) -> u64 {
    pm_model::sampling::seed_from_env(name, 0x9e_0001)
}

fn load(name: &str) -> Scene {
    let path = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../scenes")
        .join(name);
    scene::load(&path).unwrap_or_else(|e| panic!("{e}"))
}

/// Traced images of a scene: (global, caustic).
fn images(s: &Scene, global: u64, caustic: u64) -> (Vec<u8>, Option<Vec<u8>>) {
    let o = TraceOptions {
        global_photons: global,
        caustic_photons: caustic,
        ..TraceOptions::from_run(s.run())
    };
    let m = trace_photons(s, &o).unwrap_or_else(|e| panic!("{e}"));
    (m.global.to_image(), m.caustic.map(|c| c.to_image()))
}

fn words(bits: &PacketBits, n: usize) -> Vec<u32> {
    let mut w = vec![0u32; n.div_ceil(32)];
    for (i, b) in bits.iter().by_vals().enumerate().take(n) {
        if b {
            w[i / 32] |= 1 << (i % 32);
        }
    }
    w
}

fn fp(rng: &mut Pcg64, hi: f64) -> Fp16 {
    Fp16::from_f64(rng.random_range(0.0..hi))
}

fn rgb(rng: &mut Pcg64, hi: f64) -> Rgb16 {
    Rgb16 {
        r: fp(rng, hi),
        g: fp(rng, hi),
        b: fp(rng, hi),
    }
}

fn random_dir(rng: &mut Pcg64) -> QDir {
    loop {
        let v = DVec3::new(
            rng.random_range(-1.0..1.0),
            rng.random_range(-1.0..1.0),
            rng.random_range(-1.0..1.0),
        );
        if v.length_squared() > 0.01 && v.length_squared() <= 1.0 {
            return QDir::encode(v).unwrap();
        }
    }
}

/// Where jobs are placed.
#[derive(Clone, Copy, PartialEq)]
enum Place {
    /// Near a stored photon (mostly with its arrival hemisphere as the normal).
    NearPhotons,
    /// Anywhere in the position frame (mostly empty space).
    Anywhere,
}

/// Random jobs of all kinds with the functional gatherer's answers as expected results.
fn make_jobs(
    g: &Gatherer<'_>,
    n: usize,
    place: Place,
    hit_p: f64,
    rng: &mut Pcg64,
    stats: &mut GatherStats,
) -> Vec<PgJob> {
    make_jobs_of(g, n, place, hit_p, &[0, 1, 2], rng, stats)
}

/// Random jobs of `kinds` (drawn uniformly).
fn make_jobs_of(
    g: &Gatherer<'_>,
    n: usize,
    place: Place,
    hit_p: f64,
    kinds: &[u8],
    rng: &mut Pcg64,
    stats: &mut GatherStats,
) -> Vec<PgJob> {
    let p = g.params;
    let res_w = GatherResult::bus_width(&p);
    let req_w = GatherRequest::bus_width(&p);
    let mut jobs = Vec::with_capacity(n);
    for _ in 0..n {
        let kind = kinds[rng.random_range(0..kinds.len())];
        let view = match (&g.caustic, kind) {
            (Some(c), job_kind::CAUSTIC) if !c.view.is_empty() => &c.view,
            _ => &g.global.view,
        };
        let (x, n) = if place == Place::NearPhotons && !view.is_empty() {
            let node = rng.random_range(1..=view.len());
            let ph = view.record(node).unwrap().photon;
            let c = ph.coords();
            let j = |v: u16, rng: &mut Pcg64| {
                (i32::from(v) + rng.random_range(-40..=40)).clamp(0, 65535) as u16
            };
            let x = QPos {
                x: j(c[0], rng),
                y: j(c[1], rng),
                z: j(c[2], rng),
            };
            let n = if rng.random_bool(0.7) {
                QDir::encode(-ph.dir().decode()).unwrap()
            } else {
                random_dir(rng)
            };
            (x, n)
        } else {
            (
                QPos {
                    x: rng.random(),
                    y: rng.random(),
                    z: rng.random(),
                },
                random_dir(rng),
            )
        };
        let tag = rng.random_bool(0.5);
        let ofs = PixelOffset::new(rng.random_range(0..16), rng.random_range(0..16)).unwrap();
        let f_p = PartialBrdf {
            n,
            f_d: rgb(rng, 0.4),
        };
        let (bits, expect) = match kind {
            job_kind::FINAL_GATHER => {
                let hit = FgHit {
                    tag,
                    ofs,
                    hit: rng.random_bool(hit_p),
                    y: x,
                    w_acc: rgb(rng, 2.0),
                    w_ic: fp(rng, 2.0),
                    f_p,
                };
                let r = GatherResult::FinalGather(g.fg(&hit, stats));
                (
                    words(&encode(&hit, &p).unwrap(), req_w),
                    words(&r.encode(&p).unwrap(), res_w),
                )
            }
            job_kind::CAUSTIC => {
                let req = CausticRequest {
                    tag,
                    ofs,
                    x,
                    omega_o: random_dir(rng),
                    w_acc: rgb(rng, 2.0),
                    f_p,
                };
                let r = GatherResult::Caustic(g.caustic(&req, stats));
                (
                    words(&GatherRequest::Caustic(req).encode(&p).unwrap(), req_w),
                    words(&r.encode(&p).unwrap(), res_w),
                )
            }
            _ => {
                let req = IsRavgRequest { tag, ofs, x, n };
                let r = GatherResult::IsRavg(g.is_ravg(&req, stats));
                (
                    words(&GatherRequest::IsRavg(req).encode(&p).unwrap(), req_w),
                    words(&r.encode(&p).unwrap(), res_w),
                )
            }
        };
        jobs.push(PgJob { kind, bits, expect });
    }
    jobs
}

/// Jobs whose expected result carries a non-zero value above the header bits (tag, type,
/// offset: bits 10:0), ignoring an IS/Ravg result's "no Ravg" code.
fn nonzero_results(jobs: &[PgJob]) -> usize {
    (0..3).map(|k| nonzero_of_kind(jobs, k)).sum()
}

/// [`nonzero_results`] for one job kind.
fn nonzero_of_kind(jobs: &[PgJob], kind: u8) -> usize {
    jobs.iter()
        .filter(|j| j.kind == kind)
        .filter(|j| {
            let mut w = j.expect.clone();
            w[0] &= !0x7ff;
            if j.kind == job_kind::IS_RAVG {
                // r_avg in bits 26:11: drop it, keep the energy table.
                w[0] &= !(0xffff << 11);
            }
            w.iter().any(|&x| x != 0)
        })
        .count()
}

struct Setup {
    jobs: Rc<Vec<PgJob>>,
    cfg: Vec<u32>,
    image: Vec<u8>,
}

fn setup(
    global: &[u8],
    caustic: Option<&[u8]>,
    k: usize,
    radius: f64,
    n: usize,
    place: Place,
    rng: &mut Pcg64,
) -> (Setup, GatherStats) {
    setup_of(global, caustic, k, radius, n, place, &[0, 1, 2], 0.9, rng)
}

/// `n` jobs of `kinds` near the stored photons of the Cornell box (20k global photons, no
/// caustic map, k = 50, the scene's radius): full lists.
fn cornell_setup(seed: u64, n: usize, kinds: &[u8], hit_p: f64) -> (Setup, GatherStats) {
    let s = load("cornell_box.toml");
    let (g, c) = images(&s, 20_000, 0);
    let mut rng = Pcg64::seed_from_u64(seed);
    let radius = s.run().max_radius;
    setup_of(
        &g,
        c.as_deref(),
        50,
        radius,
        n,
        Place::NearPhotons,
        kinds,
        hit_p,
        &mut rng,
    )
}

#[allow(clippy::too_many_arguments)]
fn setup_of(
    global: &[u8],
    caustic: Option<&[u8]>,
    k: usize,
    radius: f64,
    n: usize,
    place: Place,
    kinds: &[u8],
    hit_p: f64,
    rng: &mut Pcg64,
) -> (Setup, GatherStats) {
    let (image, cbase) = RecordMemory::unified(global, caustic);
    let gm = ImageMap::new(MapView::parse(global).unwrap(), k, radius).unwrap();
    let cm = caustic.map(|c| ImageMap::new(MapView::parse(c).unwrap(), k, radius).unwrap());
    let cfg = PgConfig::from_maps(&gm, cm.as_ref(), cbase).unwrap();
    let g = Gatherer {
        global: gm,
        caustic: cm,
        params: Params::HARDWARE,
    };
    let mut stats = GatherStats::default();
    let jobs = make_jobs_of(&g, n, place, hit_p, kinds, rng, &mut stats);
    (
        Setup {
            jobs: Rc::new(jobs),
            cfg: cfg.to_words(),
            image,
        },
        stats,
    )
}

/// The jobs of a recorded render of `scene` at `size` x `size` (`render --record`, the
/// gatherer's input streams of its first tile): every final-gather hit and controller
/// request, interleaved as the recording lists them per port (at most `cap` of each), with the
/// functional gatherer's answers as expected results.
fn recorded(scene_name: &str, size: u32, cap: usize) -> Setup {
    let scene = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../scenes")
        .join(scene_name);
    let mut s = scene::load(&scene).unwrap();
    s.set_image_size(size, size);
    let dir =
        std::env::temp_dir().join(format!("pm_pgproc_rec_{}_{scene_name}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    driver::run(&s, Numerics::Packet, Some(&dir), &Quiet).unwrap();
    let tiles = read_tiles(&dir).unwrap();
    let rec = pm_model::render::streams::read(&dir).unwrap_or_else(|e| panic!("{e}"));
    let rs = real_setup_of(&rec).unwrap();
    let global = std::fs::read(dir.join("global.pmkd")).unwrap();
    let caustic = std::fs::read(dir.join("caustic.pmkd")).ok();
    let (image, _) = RecordMemory::unified(&global, caustic.as_deref());
    let t = &tiles[0];
    let mut jobs = Vec::new();
    let (mut fg, mut req) = (t.fg.iter().take(cap), t.req.iter().take(cap));
    loop {
        let (a, b) = (fg.next(), req.next());
        if a.is_none() && b.is_none() {
            break;
        }
        if let Some(w) = a {
            let expect = (rs.oracle)(JobKind::FinalGather, w);
            jobs.push(PgJob {
                kind: job_kind::FINAL_GATHER,
                bits: w.clone(),
                expect,
            });
        }
        if let Some(w) = b {
            let (kind, jk) = if w[0] >> 1 & 1 == 1 {
                (job_kind::IS_RAVG, JobKind::IsRavg)
            } else {
                (job_kind::CAUSTIC, JobKind::Caustic)
            };
            let expect = (rs.oracle)(jk, w);
            jobs.push(PgJob {
                kind,
                bits: w.clone(),
                expect,
            });
        }
    }
    let _ = std::fs::remove_dir_all(&dir);
    Setup {
        jobs: Rc::new(jobs),
        cfg: rs.pg_cfg.clone(),
        image,
    }
}

fn stim(
    ports: &pm_model::hw::pg_processor::PgProcessorPorts,
    s: &Setup,
    lat: Latency,
    res: ResPressure,
    seed: u64,
    log: &Rc<RefCell<PgLog>>,
) -> PgStim {
    PgStim::new(
        ports,
        s.jobs.clone(),
        s.cfg.clone(),
        s.image.clone(),
        lat,
        res,
        seed,
        log.clone(),
    )
}

/// The cycle model `m` alone until the stimulus ends the run: (cycles, log).
fn model_run(m: &mut PgProcessor, st: &mut PgStim, log: &Rc<RefCell<PgLog>>) -> (u64, PgLog) {
    let ports = m.ports().clone();
    let (mut inp, mut out, mut prev) = (
        vec![0; ports.in_words()],
        vec![0; ports.out_words()],
        vec![0; ports.out_words()],
    );
    let mut cycle = 0u64;
    while st.finished().is_none() {
        st.drive(cycle, &prev, &mut inp);
        m.eval(&inp, &mut out);
        m.tick(&inp);
        std::mem::swap(&mut prev, &mut out);
        cycle += 1;
    }
    let l = log.borrow().clone();
    (cycle, l)
}

/// The default cycle model alone until every job is answered.
fn model_only(s: &Setup, lat: Latency, res: ResPressure, seed: u64) -> (u64, PgLog, PgProcessor) {
    let mut m = PgProcessor::new(&Params::HARDWARE);
    let log = Rc::new(RefCell::new(PgLog::default()));
    let mut st = stim(&m.p, s, lat, res, seed, &log);
    let (c, l) = model_run(&mut m, &mut st, &log);
    (c, l, m)
}

fn check_functional(what: &str, log: &PgLog, n: usize) {
    if let Some(s) = &log.stuck {
        panic!("{what}: {s}");
    }
    assert_eq!(log.done, n, "{what}: answered {} of {n} jobs", log.done);
    assert_eq!(log.extra, 0, "{what}: results without a job");
    if let Some((i, e, g)) = log.wrong.first() {
        panic!(
            "{what}: {} of {n} results differ from the functional gatherer; first: job {i}\n  expected {e:08x?}\n  got      {g:08x?}",
            log.wrong.len()
        );
    }
}

/// Lockstep run until every job is answered (the model alone first: functional check and the
/// cycle budget). Returns (cycles, cycles/s, log).
fn lockstep(what: &str, s: &Setup, lat: Latency, res: ResPressure, seed: u64) -> (u64, f64, PgLog) {
    let (cycles, log, _) = model_only(s, lat, res, seed);
    check_functional(what, &log, s.jobs.len());
    let mut m = PgProcessor::new(&Params::HARDWARE);
    let ports = m.p.clone();
    let log = Rc::new(RefCell::new(PgLog::default()));
    let make = || Box::new(stim(&ports, s, lat, res, seed, &log)) as Box<dyn Stimulus>;
    let opts = Options {
        cycles: cycles + 8,
        repro: format!("PM_SEED={seed} cargo test --release -p pm-testbench --test pg_processor"),
        ..Options::default()
    };
    let t = std::time::Instant::now();
    let o = run(&mut m, &PM_PG_PROCESSOR, &make, &opts).unwrap();
    let secs = t.elapsed().as_secs_f64();
    if let Some(mm) = &o.mismatch {
        panic!("{what}: {mm}");
    }
    assert_eq!(o.stopped.as_deref(), Some("done"), "{what}");
    let log = log.borrow().clone();
    check_functional(what, &log, s.jobs.len());
    let rate = o.cycles as f64 / secs;
    println!(
        "{what}: {} jobs, {} cycles in lockstep ({:.0} cycles/s), {} reads, {} overtaking \
         responses, at most {} outstanding",
        s.jobs.len(),
        o.cycles,
        rate,
        log.reads,
        log.overtakes,
        log.max_outstanding
    );
    (o.cycles, rate, log)
}

/// (a) Random jobs of all three kinds over a small traced map (tiny scene: global and caustic
/// maps), the scene's k and radius, random memory latency with out-of-order responses and long
/// stalls, random result backpressure.
#[test]
fn random_jobs_in_lockstep_and_equal_to_the_functional_gatherer() {
    let seed = seed("random_jobs");
    let s = load("tiny.toml");
    let (g, c) = images(&s, 2000, 500);
    assert!(c.is_some(), "the tiny scene has a caustic map");
    let mut rng = Pcg64::seed_from_u64(seed);
    let run_k = s.run().k as usize;
    let (st, stats) = setup(
        &g,
        c.as_deref(),
        run_k,
        s.run().max_radius,
        150,
        Place::NearPhotons,
        &mut rng,
    );
    println!(
        "seed {seed}: k {run_k}, {} gathers, {} photons examined, {} used",
        stats.gathers, stats.photons_examined, stats.photons_used
    );
    assert!(stats.photons_used > 0);
    // The comparison is not vacuous: most answers carry radiance or energy.
    let nz = nonzero_results(&st.jobs);
    println!("{nz} of {} expected results are non-zero", st.jobs.len());
    assert!(nz * 2 > st.jobs.len(), "only {nz} non-zero results");
    for kind in 0..3 {
        assert!(
            nonzero_of_kind(&st.jobs, kind) > 0,
            "no non-zero answer of kind {kind}"
        );
    }
    // Some IS/Ravg answers carry a Ravg (bits 26:11 not the "none" code 0x7C00).
    let with_ravg = st
        .jobs
        .iter()
        .filter(|j| j.kind == job_kind::IS_RAVG && (j.expect[0] >> 11) & 0xffff != 0x7c00)
        .count();
    assert!(with_ravg > 0, "no IS/Ravg answer with a Ravg");
    let (_, _, log) = lockstep(
        "random jobs",
        &st,
        Latency::default(),
        ResPressure::RANDOM,
        seed,
    );
    // The memory exercised the tagged port: several reads in flight, answered out of order.
    assert!(log.max_outstanding >= 4, "{}", log.max_outstanding);
    assert!(log.overtakes > 100, "{}", log.overtakes);
}

/// (b) Edge cases, each in lockstep and against the functional gatherer: fewer photons than
/// k (k = K_MAX, tiny radius), jobs in empty space, hit = 0, no caustic map (caustic jobs
/// answer zeros without reads), k = 1, long memory stalls, heavy result backpressure, a fixed
/// 100-cycle in-order memory.
#[test]
fn edge_cases_in_lockstep() {
    let seed = seed("edge_cases");
    let s = load("tiny.toml");
    let (g, c) = images(&s, 2000, 500);
    let mut rng = Pcg64::seed_from_u64(seed);
    let r = s.run().max_radius;
    // Fewer photons than k everywhere: K_MAX with a small radius.
    let (st, _) = setup(
        &g,
        c.as_deref(),
        K_MAX,
        r * 0.3,
        60,
        Place::NearPhotons,
        &mut rng,
    );
    lockstep(
        "k = K_MAX, small radius",
        &st,
        Latency::default(),
        ResPressure::RANDOM,
        seed,
    );
    // k = K_MAX with the full radius: full lists of 64, the bound in the last bank.
    let (st, _) = setup(&g, c.as_deref(), K_MAX, r, 40, Place::NearPhotons, &mut rng);
    lockstep(
        "k = K_MAX",
        &st,
        Latency::default(),
        ResPressure::RANDOM,
        seed + 4,
    );
    // Empty regions of the frame.
    let (st, _) = setup(&g, c.as_deref(), 50, r, 60, Place::Anywhere, &mut rng);
    lockstep(
        "empty space",
        &st,
        Latency::default(),
        ResPressure::RANDOM,
        seed + 1,
    );
    // No caustic map; k = 1; misses (hit = 0) are a third of the final-gather jobs.
    let (image, _) = RecordMemory::unified(&g, None);
    let gm = ImageMap::new(MapView::parse(&g).unwrap(), 1, r).unwrap();
    let cfg = PgConfig::from_maps(&gm, None, 1 << 20).unwrap();
    let gat = Gatherer {
        global: gm,
        caustic: None,
        params: Params::HARDWARE,
    };
    let mut stats = GatherStats::default();
    let jobs = make_jobs(&gat, 90, Place::NearPhotons, 0.66, &mut rng, &mut stats);
    let st = Setup {
        jobs: Rc::new(jobs),
        cfg: cfg.to_words(),
        image,
    };
    lockstep(
        "k = 1, no caustic map, misses",
        &st,
        Latency::default(),
        ResPressure::RANDOM,
        seed + 2,
    );
    // Long memory stalls and a result port that is mostly stalled.
    let (st, _) = setup(&g, c.as_deref(), 50, r, 30, Place::NearPhotons, &mut rng);
    let slow = Latency {
        ready_p: 0.3,
        min: 1,
        max: 20,
        long_p: 0.2,
        long_max: 2000,
        ..Latency::default()
    };
    let heavy = ResPressure {
        ready_p: 0.1,
        stall_p: 0.6,
    };
    lockstep("long stalls, backpressure", &st, slow, heavy, seed + 3);
    // A slow memory: every read 100 cycles, in order, one response every other cycle.
    let (st, _) = setup(&g, c.as_deref(), 50, r, 30, Place::NearPhotons, &mut rng);
    let far = Latency {
        gap: 2,
        ..Latency::fixed(100)
    };
    lockstep("100-cycle memory", &st, far, ResPressure::NONE, seed + 5);
}

/// Full lists on a bigger map: Cornell box, 20k photons, k = 50 and the scene's radius, in
/// lockstep with the default memory and backpressure.
#[test]
fn cornell_jobs_in_lockstep() {
    let seed = seed("cornell_lockstep");
    let (st, stats) = cornell_setup(seed, 120, &[0, 1, 2], 0.9);
    assert!(
        stats.photons_used > 20 * stats.gathers,
        "lists are mostly full"
    );
    lockstep(
        "cornell, k = 50",
        &st,
        Latency::default(),
        ResPressure::RANDOM,
        seed,
    );
}

/// The recorded requests of a 16 x 16 Cornell-box render (final gathers and the controller's
/// IS/Ravg requests, the render's k and radius) in lockstep.
#[test]
fn recorded_cornell_jobs_in_lockstep() {
    let seed = seed("recorded_cornell");
    let st = recorded("cornell_box.toml", 16, 200);
    let n = st.jobs.len();
    assert!(n >= 300, "{n} recorded jobs");
    assert!(st.jobs.iter().any(|j| j.kind == job_kind::IS_RAVG));
    assert!(nonzero_results(&st.jobs) * 2 > n);
    lockstep(
        "recorded cornell",
        &st,
        Latency::default(),
        ResPressure::RANDOM,
        seed,
    );
}

/// The recorded requests of a 16 x 16 caustics render: final gathers, caustic requests (the
/// caustic map after the global one) and IS/Ravg requests.
#[test]
fn recorded_caustics_jobs_in_lockstep() {
    let seed = seed("recorded_caustics");
    let st = recorded("cornell_caustics.toml", 16, 150);
    let n = st.jobs.len();
    assert!(st.jobs.iter().any(|j| j.kind == job_kind::CAUSTIC));
    assert!(nonzero_of_kind(&st.jobs, job_kind::CAUSTIC) > 0);
    assert!(nonzero_results(&st.jobs) * 2 > n);
    lockstep(
        "recorded caustics",
        &st,
        Latency::default(),
        ResPressure::RANDOM,
        seed,
    );
}

/// A result that differs from the functional gatherer is reported (the functional check is
/// live): one expected word is corrupted.
#[test]
fn a_wrong_result_is_reported() {
    let seed = seed("wrong_result");
    let s = load("tiny.toml");
    let (g, c) = images(&s, 2000, 500);
    let mut rng = Pcg64::seed_from_u64(seed);
    let (mut st, _) = setup(
        &g,
        c.as_deref(),
        10,
        s.run().max_radius,
        8,
        Place::NearPhotons,
        &mut rng,
    );
    let mut jobs = (*st.jobs).clone();
    jobs[5].expect[1] ^= 1 << 4;
    st.jobs = Rc::new(jobs);
    let (_, log, _) = model_only(&st, Latency::default(), ResPressure::RANDOM, seed);
    assert_eq!(log.done, 8);
    assert_eq!(log.wrong.len(), 1);
    assert_eq!(log.wrong[0].0, 5);
}

/// Small tiny-scene jobs for the mutation tests.
fn small_setup(seed: u64, n: usize) -> Setup {
    let s = load("tiny.toml");
    let (g, c) = images(&s, 2000, 500);
    let mut rng = Pcg64::seed_from_u64(seed);
    setup(
        &g,
        c.as_deref(),
        s.run().k as usize,
        s.run().max_radius,
        n,
        Place::NearPhotons,
        &mut rng,
    )
    .0
}

/// Lockstep of a (possibly mutated) model: the outcome.
fn lockstep_outcome(
    m: &mut PgProcessor,
    st: &Setup,
    seed: u64,
    inject: Option<Injection>,
) -> Outcome {
    let ports = m.p.clone();
    let log = Rc::new(RefCell::new(PgLog::default()));
    let make = || {
        Box::new(stim(
            &ports,
            st,
            Latency::default(),
            ResPressure::RANDOM,
            seed,
            &log,
        )) as Box<dyn Stimulus>
    };
    let opts = Options {
        cycles: 2_000_000,
        inject,
        ..Options::default()
    };
    run(m, &PM_PG_PROCESSOR, &make, &opts).unwrap()
}

/// The first cycle at which the faithful model and one with `mutation` differ on an output,
/// under the same stimulus (each model's outputs drive its own stimulus; they are equal up to
/// that cycle).
fn first_difference(st: &Setup, seed: u64, mutation: ProcMutation) -> u64 {
    let mut good = PgProcessor::new(&Params::HARDWARE);
    let mut bad = PgProcessor::new(&Params::HARDWARE);
    bad.mutation = Some(mutation);
    let p = good.ports().clone();
    let log = Rc::new(RefCell::new(PgLog::default()));
    let mut s = stim(
        &good.p,
        st,
        Latency::default(),
        ResPressure::RANDOM,
        seed,
        &log,
    );
    let (mut inp, mut og, mut ob, mut prev) = (
        vec![0; p.in_words()],
        vec![0; p.out_words()],
        vec![0; p.out_words()],
        vec![0; p.out_words()],
    );
    for c in 0..2_000_000 {
        s.drive(c, &prev, &mut inp);
        good.eval(&inp, &mut og);
        bad.eval(&inp, &mut ob);
        if og != ob {
            return c;
        }
        good.tick(&inp);
        bad.tick(&inp);
        std::mem::swap(&mut prev, &mut og);
        assert!(
            s.finished().is_none(),
            "{mutation:?} never showed on an output"
        );
    }
    panic!("{mutation:?} never showed on an output");
}

/// Mutations of the model are caught by lockstep at the first cycle where they show on an
/// output: a response routed to the wrong thread, the bound read from the wrong list
/// position, far subtrees pushed although beyond the bound.
#[test]
fn mutated_models_are_caught_at_their_first_differing_cycle() {
    let seed = seed("mutations");
    let st = small_setup(seed, 40);
    for m in [
        ProcMutation::SwapTag,
        ProcMutation::BoundOffByOne,
        ProcMutation::NoEarlyCull,
    ] {
        let first = first_difference(&st, seed, m);
        let mut bad = PgProcessor::new(&Params::HARDWARE);
        bad.mutation = Some(m);
        let o = lockstep_outcome(&mut bad, &st, seed, None);
        let mm = o.mismatch.unwrap_or_else(|| panic!("{m:?} was not caught"));
        println!(
            "{m:?}: caught at cycle {} ({:?})",
            mm.cycle,
            mm.ports.iter().map(|d| &d.port).collect::<Vec<_>>()
        );
        assert_eq!(mm.cycle, first, "{m:?}: {mm}");
        assert!(!mm.sva, "{m:?}: {mm}");
    }
}

/// A flipped bit of the model's result word (while a result is offered), and of its address
/// output, are caught at their cycle, on that port alone: the comparison is live.
#[test]
fn flipped_result_and_address_bits_are_caught() {
    let seed = seed("flip");
    let st = small_setup(seed, 10);
    // The first cycle a result is offered, from the model alone.
    let (_, log, _) = model_only(&st, Latency::default(), ResPressure::RANDOM, seed);
    let at_res = log.done_at[0];
    for (at, port, bit) in [
        (at_res, "res_o", 60),
        (RESET_CYCLES + 40, "mem_req_addr_o", 9),
    ] {
        let mut m = PgProcessor::new(&Params::HARDWARE);
        let o = lockstep_outcome(
            &mut m,
            &st,
            seed,
            Some(Injection {
                cycle: at,
                port: port.into(),
                bit,
            }),
        );
        let mm = o.mismatch.expect("the flipped bit must be caught");
        assert_eq!(mm.cycle, at);
        assert_eq!(mm.ports.len(), 1);
        assert_eq!(mm.ports[0].port, port);
    }
}

/// A response the processor did not ask for trips the RTL's tag assertion; the harness stops
/// with an SVA report (the assertions are live).
#[test]
fn an_unrequested_response_trips_the_sva() {
    struct Spurious(PgStim, u64);
    impl Stimulus for Spurious {
        fn drive(&mut self, cycle: u64, prev: &[u32], inp: &mut [u32]) {
            self.0.drive(cycle, prev, inp);
            if cycle == self.1 {
                let m = PgProcessor::new(&Params::HARDWARE);
                m.p.mem_rsp_valid_i.set(inp, 1);
                m.p.mem_rsp_id_i.set(inp, 3);
            }
        }
    }
    let seed = seed("sva");
    let st = small_setup(seed, 3);
    let mut m = PgProcessor::new(&Params::HARDWARE);
    let ports = m.p.clone();
    let log = Rc::new(RefCell::new(PgLog::default()));
    // Right after reset every thread is free: no read is outstanding.
    let make = || {
        Box::new(Spurious(
            stim(&ports, &st, Latency::FAST, ResPressure::NONE, seed, &log),
            RESET_CYCLES,
        )) as Box<dyn Stimulus>
    };
    let opts = Options {
        cycles: 200,
        ..Options::default()
    };
    let o = run(&mut m, &PM_PG_PROCESSOR, &make, &opts).unwrap();
    let mm = o.mismatch.expect("the SVA must fire");
    assert!(mm.sva, "{mm}");
    assert_eq!(mm.cycle, RESET_CYCLES);
}

/// Results never taken: every thread fills up and the processor stops; the watchdog ends the
/// lockstep run with a description instead of hanging.
#[test]
fn watchdog_reports_a_stuck_processor() {
    let seed = seed("watchdog");
    let mut m = PgProcessor::new(&Params::HARDWARE);
    // More jobs than threads, so that the processor fills up.
    let jobs = 2 * m.threads() + 2;
    let st = small_setup(seed, jobs);
    let ports = m.p.clone();
    let log = Rc::new(RefCell::new(PgLog::default()));
    let make = || {
        let mut s = stim(&ports, &st, Latency::FAST, ResPressure::NEVER, seed, &log);
        s.watchdog = 3_000;
        Box::new(s) as Box<dyn Stimulus>
    };
    let opts = Options {
        cycles: 1_000_000,
        ..Options::default()
    };
    let o = run(&mut m, &PM_PG_PROCESSOR, &make, &opts).unwrap();
    assert!(o.mismatch.is_none());
    let why = o.stopped.expect("the watchdog must stop the run");
    assert!(why.starts_with("watchdog"), "{why}");
    // Every thread took a job and none was answered; the thread of the result on offer was
    // freed when its list had been read and took one more.
    let threads = m.threads();
    assert!(
        why.contains(&format!(
            "{} of {jobs} jobs accepted, 0 answered",
            threads + 1
        )) && why.contains("busy true, job_ready false, res_valid true"),
        "{why}"
    );
    assert!(o.cycles < 50_000);
    println!("{why}\nmodel: {}", m.describe());
}

/// Figures (cycle model alone, deterministic; docs/gatherer.md "Processor"): cycles per job
/// and records examined per cycle on the Cornell box (20k photons, k = 50; final-gather hits
/// and IS/Ravg requests near stored photons, every job a search) for 1, 2, 4 and 8 threads
/// with an ideal memory (always ready, one cycle) and a 100-cycle one; every result equals
/// the functional gatherer's. Records examined per job against the functional gatherer's
/// depth-first count.
#[test]
fn cycle_model_figures_on_the_cornell_box() {
    let seed = seed("cornell_model");
    let (st, stats) = cornell_setup(seed, 400, &[job_kind::FINAL_GATHER, job_kind::IS_RAVG], 1.0);
    let jobs = st.jobs.len() as f64;
    assert_eq!(stats.gathers, st.jobs.len() as u64, "every job searches");
    println!(
        "seed {seed}: {} jobs, functional gatherer: {:.1} records examined per job",
        st.jobs.len(),
        stats.photons_examined as f64 / jobs
    );
    println!("| threads | memory | cycles/job | records/cycle | records/job | model Mcycles/s |");
    println!("|---:|---|---:|---:|---:|---:|");
    let mut per_job = Vec::new();
    for (mem, lat) in [
        ("ideal", Latency::FAST),
        ("100 cycles", Latency::fixed(100)),
    ] {
        for threads in [1, 2, 4, 8] {
            let mut m = PgProcessor::with_threads(&Params::HARDWARE, threads);
            let log = Rc::new(RefCell::new(PgLog::default()));
            let mut sm = stim(&m.p, &st, lat, ResPressure::NONE, seed, &log).no_gaps();
            let t = std::time::Instant::now();
            let (cycles, l) = model_run(&mut m, &mut sm, &log);
            let secs = t.elapsed().as_secs_f64();
            check_functional(&format!("{threads} threads, {mem}"), &l, st.jobs.len());
            let recs = m.stats.records as f64;
            println!(
                "| {threads} | {mem} | {:.1} | {:.3} | {:.1} | {:.2} |",
                cycles as f64 / jobs,
                recs / cycles as f64,
                recs / jobs,
                cycles as f64 / secs / 1e6
            );
            per_job.push((threads, mem, cycles));
        }
    }
    // More threads hide latency: with the 100-cycle memory 8 threads are several times faster.
    let at = |t, m: &str| per_job.iter().find(|x| x.0 == t && x.1 == m).unwrap().2;
    assert!(at(8, "100 cycles") * 4 < at(1, "100 cycles"));
    assert!(at(8, "ideal") < at(1, "ideal"));
}

/// Soak (not in CI: `cargo test --release -p pm-testbench --test pg_processor -- --ignored`):
/// 2000 random jobs on the caustics scene's maps (global and caustic).
#[test]
#[ignore]
fn soak_caustics_scene_in_lockstep() {
    let seed = seed("soak");
    let s = load("cornell_caustics.toml");
    let (g, c) = images(&s, 30_000, 20_000);
    let mut rng = Pcg64::seed_from_u64(seed);
    let (st, _) = setup(
        &g,
        c.as_deref(),
        s.run().k as usize,
        s.run().max_radius,
        2000,
        Place::NearPhotons,
        &mut rng,
    );
    lockstep("soak", &st, Latency::default(), ResPressure::RANDOM, seed);
}

/// CPU seconds of this thread (the machine may be shared: wall time is not a rate).
fn thread_cpu_secs() -> f64 {
    let mut t = libc::timespec {
        tv_sec: 0,
        tv_nsec: 0,
    };
    // SAFETY: `t` is a valid timespec for the call to fill.
    unsafe { libc::clock_gettime(libc::CLOCK_THREAD_CPUTIME_ID, &mut t) };
    t.tv_sec as f64 + t.tv_nsec as f64 * 1e-9
}

/// Simulation speeds (not in CI: `cargo test --release -p pm-testbench --test pg_processor
/// speeds -- --ignored --nocapture`): the Verilated processor alone, the cycle model alone and
/// both in lockstep, in cycles per CPU second, on 150 Cornell-box jobs with the default memory.
#[test]
#[ignore]
fn speeds() {
    let seed = seed("speeds");
    let s = load("cornell_box.toml");
    let (g, c) = images(&s, 20_000, 0);
    let mut rng = Pcg64::seed_from_u64(seed);
    let (st, _) = setup(
        &g,
        c.as_deref(),
        50,
        s.run().max_radius,
        150,
        Place::NearPhotons,
        &mut rng,
    );
    let lat = Latency::default();
    let res = ResPressure::RANDOM;
    // Model alone.
    let t = thread_cpu_secs();
    let (cycles, log, _) = model_only(&st, lat, res, seed);
    let model = cycles as f64 / (thread_cpu_secs() - t);
    check_functional("speeds", &log, st.jobs.len());
    // RTL alone, its outputs driving the stimulus.
    let m = PgProcessor::new(&Params::HARDWARE);
    let log = Rc::new(RefCell::new(PgLog::default()));
    let mut sm = stim(&m.p, &st, lat, res, seed, &log);
    let mut rtl = pm_testbench::verilated::Rtl::new(&PM_PG_PROCESSOR, false);
    let (mut inp, mut out, mut prev) = (
        vec![0; m.p.map.in_words()],
        vec![0; m.p.map.out_words()],
        vec![0; m.p.map.out_words()],
    );
    let t = thread_cpu_secs();
    let mut c = 0;
    while sm.finished().is_none() {
        sm.drive(c, &prev, &mut inp);
        rtl.cycle(&inp, &mut out);
        std::mem::swap(&mut prev, &mut out);
        c += 1;
    }
    let rtl_rate = c as f64 / (thread_cpu_secs() - t);
    assert_eq!(c, cycles, "the RTL alone took as many cycles as the model");
    check_functional("speeds, RTL", &log.borrow(), st.jobs.len());
    // Lockstep, serial.
    let t = thread_cpu_secs();
    let (lc, _, _) = lockstep("speeds", &st, lat, res, seed);
    // (lockstep() also runs the model alone once first.)
    let both = lc as f64 / (thread_cpu_secs() - t - cycles as f64 / model);
    println!(
        "{cycles} cycles: RTL alone {:.0}, model alone {:.0}, lockstep {:.0} cycles per CPU second",
        rtl_rate, model, both
    );
}
