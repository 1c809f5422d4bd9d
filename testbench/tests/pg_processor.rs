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
//! Parts: the jobs (`pg_processor/jobs.rs`), the runs (`run.rs`), the proofs that the checks
//! are live (`faults.rs`), the figures and the runs kept out of CI (`figures.rs`).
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
use pm_testbench::harness::diverge::first_divergence;
use pm_testbench::harness::lockstep::{run, Injection, Options, Outcome, Stimulus};
use pm_testbench::stim::pg_processor::{PgJob, PgLog, PgStim, ResPressure, RESET_CYCLES};
use pm_testbench::verilated::PM_PG_PROCESSOR;
use rand::{Rng, SeedableRng};
use rand_pcg::Pcg64;
use std::cell::RefCell;
use std::path::Path;
use std::rc::Rc;

#[path = "pg_processor/faults.rs"]
mod faults;
#[path = "pg_processor/figures.rs"]
mod figures;
#[path = "pg_processor/jobs.rs"]
mod jobs;
#[path = "pg_processor/run.rs"]
mod run;

use jobs::*;
use run::*;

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
