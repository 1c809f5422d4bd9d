//! The processor's figures (`testbench/tests/pg_processor.rs`; docs/gatherer.md "Processor"):
//! cycles per job on the Cornell box, and the soak and speed runs kept out of CI.

use super::*;

/// Figures (cycle model alone, deterministic; docs/gatherer.md "Processor"): cycles per job
/// and records examined per cycle on the Cornell box (20k photons, k = 50; final-gather hits
/// and IS/Ravg requests near stored photons, every job a search) for 1, 2, 4 and 8 threads
/// with an ideal memory (always ready, one cycle) and a 100-cycle one; every result equals
/// the functional gatherer's. Records examined per job against the functional gatherer's
/// depth-first count.
#[test]
pub(super) fn cycle_model_figures_on_the_cornell_box() {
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
pub(super) fn soak_caustics_scene_in_lockstep() {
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
pub(super) fn thread_cpu_secs() -> f64 {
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
pub(super) fn speeds() {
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
