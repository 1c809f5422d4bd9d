//! The photon processor (`rtl/pm_pg_processor.sv`, seed section 7.3.4) in lockstep with its
//! cycle model (`pm_model::hw::pg_processor::PgProcessor`), every port every cycle, with the
//! record port served by `RecordMemory` (seeded random latency and long stalls) and the result
//! port under random backpressure; every result is also compared with the functional
//! gatherer (`Gatherer::fg/caustic/is_ravg`) bit for bit, independently of timing. Seeds come
//! from `PM_SEED` (printed).
// The RTL exists only when build.rs found Verilator.
#![cfg(pm_rtl)]

use glam::DVec3;
use pm_model::controller::packets::{CausticRequest, GatherRequest, IsRavgRequest};
use pm_model::gatherer::config::{job_kind, PgConfig, K_MAX};
use pm_model::gatherer::functional::{GatherStats, Gatherer, ImageMap};
use pm_model::gatherer::memory::{Latency, RecordMemory};
use pm_model::gatherer::packets::GatherResult;
use pm_model::hw::pg_processor::PgProcessor;
use pm_model::num::{Fp16, QDir, QPos};
use pm_model::packet::{encode, Family, PacketBits, PartialBrdf, PixelOffset, Rgb16};
use pm_model::params::Params;
use pm_model::photon_map::trace::{trace_photons, TraceOptions};
use pm_model::photon_map::MapView;
use pm_model::ray_caster::packets::FgHit;
use pm_model::scene::{self, Scene};
use pm_model::sim::CycleModel;
use pm_testbench::harness::lockstep::{run, Injection, Options, Stimulus};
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

/// Random jobs with the functional gatherer's answers as expected results.
fn make_jobs(
    g: &Gatherer<'_>,
    n: usize,
    place: Place,
    hit_p: f64,
    rng: &mut Pcg64,
    stats: &mut GatherStats,
) -> Vec<PgJob> {
    let p = g.params;
    let res_w = GatherResult::bus_width(&p);
    let req_w = GatherRequest::bus_width(&p);
    let mut jobs = Vec::with_capacity(n);
    for _ in 0..n {
        let kind = rng.random_range(0..3u8);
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
    let jobs = make_jobs(&g, n, place, 0.9, rng, &mut stats);
    (
        Setup {
            jobs: Rc::new(jobs),
            cfg: cfg.to_words(),
            image,
        },
        stats,
    )
}

fn stim(
    ports: &pm_model::sim::PortMap,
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

/// The cycle model alone until every job is answered: (cycles, log). Checks every result
/// against the functional gatherer.
fn model_only(s: &Setup, lat: Latency, res: ResPressure, seed: u64) -> (u64, PgLog, PgProcessor) {
    let mut m = PgProcessor::new(&Params::HARDWARE);
    let ports = m.ports().clone();
    let log = Rc::new(RefCell::new(PgLog::default()));
    let mut st = stim(&ports, s, lat, res, seed, &log);
    let (mut inp, mut out, mut prev) = (
        vec![0; ports.in_words()],
        vec![0; ports.out_words()],
        vec![0; ports.out_words()],
    );
    let mut cycle = 0u64;
    while log.borrow().done < s.jobs.len() {
        st.drive(cycle, &prev, &mut inp);
        m.eval(&inp, &mut out);
        m.tick(&inp);
        std::mem::swap(&mut prev, &mut out);
        cycle += 1;
        assert!(cycle < 200_000_000, "the processor stopped answering");
    }
    let l = log.borrow().clone();
    (cycle, l, m)
}

fn check_functional(what: &str, log: &PgLog, n: usize) {
    assert_eq!(log.done, n, "{what}: answered {} of {n} jobs", log.done);
    if let Some((i, e, g)) = log.wrong.first() {
        panic!(
            "{what}: {} of {n} results differ from the functional gatherer; first: job {i}\n  expected {e:08x?}\n  got      {g:08x?}",
            log.wrong.len()
        );
    }
}

/// Lockstep run of exactly the cycles the model needed (plus a few).
fn lockstep(what: &str, s: &Setup, lat: Latency, res: ResPressure, seed: u64) -> (u64, f64) {
    let (cycles, log, _) = model_only(s, lat, res, seed);
    check_functional(what, &log, s.jobs.len());
    let mut m = PgProcessor::new(&Params::HARDWARE);
    let ports = m.ports().clone();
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
    check_functional(what, &log.borrow(), s.jobs.len());
    let rate = o.cycles as f64 / secs;
    println!(
        "{what}: {} jobs, {} cycles in lockstep ({:.0} cycles/s), {} reads",
        s.jobs.len(),
        o.cycles,
        rate,
        log.borrow().reads
    );
    (o.cycles, rate)
}

/// (a) Random jobs of all three kinds over a small traced map (tiny scene: global and caustic
/// maps), the scene's k and radius, random memory latency with long stalls, random result
/// backpressure.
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
    lockstep(
        "random jobs",
        &st,
        Latency::default(),
        ResPressure::RANDOM,
        seed,
    );
}

/// (b) Edge cases, each in lockstep and against the functional gatherer: fewer photons than
/// k (k = K_MAX, tiny radius), jobs in empty space, hit = 0, no caustic map (caustic jobs
/// answer zeros without reads), k = 1, long memory stalls, heavy result backpressure.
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
    };
    let heavy = ResPressure {
        ready_p: 0.1,
        stall_p: 0.6,
    };
    lockstep("long stalls, backpressure", &st, slow, heavy, seed + 3);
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

/// A flipped bit of the model's address output is caught at its cycle: the comparison is live.
#[test]
fn a_flipped_address_bit_is_caught() {
    let seed = seed("flip");
    let s = load("tiny.toml");
    let (g, c) = images(&s, 2000, 500);
    let mut rng = Pcg64::seed_from_u64(seed);
    let (st, _) = setup(
        &g,
        c.as_deref(),
        50,
        s.run().max_radius,
        5,
        Place::NearPhotons,
        &mut rng,
    );
    let mut m = PgProcessor::new(&Params::HARDWARE);
    let ports = m.ports().clone();
    let log = Rc::new(RefCell::new(PgLog::default()));
    let make = || {
        Box::new(stim(
            &ports,
            &st,
            Latency::FAST,
            ResPressure::NONE,
            seed,
            &log,
        )) as Box<dyn Stimulus>
    };
    let at = RESET_CYCLES + 40;
    let opts = Options {
        cycles: 2000,
        inject: Some(Injection {
            cycle: at,
            port: "mem_req_addr_o".into(),
            bit: 9,
        }),
        ..Options::default()
    };
    let o = run(&mut m, &PM_PG_PROCESSOR, &make, &opts).unwrap();
    let mm = o.mismatch.expect("the flipped bit must be caught");
    assert_eq!(mm.cycle, at);
    assert_eq!(mm.ports.len(), 1);
    assert_eq!(mm.ports[0].port, "mem_req_addr_o");
}

/// Timing-independent check on a bigger map (Cornell box, 20k photons, k = 50): the cycle model
/// alone answers many jobs exactly as the functional gatherer; prints cycles per gather.
#[test]
fn cycle_model_equals_the_functional_gatherer_on_the_cornell_box() {
    let seed = seed("cornell_model");
    let s = load("cornell_box.toml");
    let (g, c) = images(&s, 20_000, 0);
    let mut rng = Pcg64::seed_from_u64(seed);
    let (st, stats) = setup(
        &g,
        c.as_deref(),
        50,
        s.run().max_radius,
        600,
        Place::NearPhotons,
        &mut rng,
    );
    let t = std::time::Instant::now();
    let (cycles, log, m) = model_only(&st, Latency::FAST, ResPressure::NONE, seed);
    let secs = t.elapsed().as_secs_f64();
    check_functional("cornell, model", &log, st.jobs.len());
    println!(
        "seed {seed}: {} jobs in {cycles} cycles ({:.0} cycles/job, {:.1} cycles/record read, \
         {:.0} photons examined/gather), model {:.2} Mcycles/s; cycles per state {:?}",
        st.jobs.len(),
        cycles as f64 / st.jobs.len() as f64,
        cycles as f64 / log.reads.max(1) as f64,
        stats.photons_examined as f64 / stats.gathers.max(1) as f64,
        cycles as f64 / secs / 1e6,
        m.state_cycles
    );
}

/// Full lists on a bigger map: Cornell box, 20k photons, k = 50 and the scene's radius, in
/// lockstep with the default memory and backpressure.
#[test]
fn cornell_jobs_in_lockstep() {
    let seed = seed("cornell_lockstep");
    let s = load("cornell_box.toml");
    let (g, c) = images(&s, 20_000, 0);
    let mut rng = Pcg64::seed_from_u64(seed);
    let (st, stats) = setup(
        &g,
        c.as_deref(),
        50,
        s.run().max_radius,
        80,
        Place::NearPhotons,
        &mut rng,
    );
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

/// A response the processor did not ask for trips the RTL's one-outstanding-read assertion;
/// the harness stops with an SVA report (the assertions are live).
#[test]
fn an_unrequested_response_trips_the_sva() {
    struct Spurious(PgStim, u64);
    impl Stimulus for Spurious {
        fn drive(&mut self, cycle: u64, prev: &[u32], inp: &mut [u32]) {
            self.0.drive(cycle, prev, inp);
            if cycle == self.1 {
                let m = PgProcessor::new(&Params::HARDWARE);
                m.ports().handle("mem_rsp_valid_i").set(inp, 1);
            }
        }
    }
    let seed = seed("sva");
    let s = load("tiny.toml");
    let (g, c) = images(&s, 2000, 500);
    let mut rng = Pcg64::seed_from_u64(seed);
    let (st, _) = setup(
        &g,
        c.as_deref(),
        10,
        s.run().max_radius,
        3,
        Place::NearPhotons,
        &mut rng,
    );
    let mut m = PgProcessor::new(&Params::HARDWARE);
    let ports = m.ports().clone();
    let log = Rc::new(RefCell::new(PgLog::default()));
    // Right after reset the processor is idle: no read is outstanding.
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

/// Soak (not in CI: `cargo test --release -p pm-testbench --test pg_processor -- --ignored`):
/// 2000 random jobs on the Cornell box with its caustic scene's maps (global and caustic).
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
