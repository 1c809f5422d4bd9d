//! The processor test's runs (`testbench/tests/pg_processor.rs`): the stimulus, the cycle model
//! alone, and lockstep with the functional check.

use super::*;

pub(super) fn stim(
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
pub(super) fn model_run(
    m: &mut PgProcessor,
    st: &mut PgStim,
    log: &Rc<RefCell<PgLog>>,
) -> (u64, PgLog) {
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
pub(super) fn model_only(
    s: &Setup,
    lat: Latency,
    res: ResPressure,
    seed: u64,
) -> (u64, PgLog, PgProcessor) {
    let mut m = PgProcessor::new(&Params::HARDWARE);
    let log = Rc::new(RefCell::new(PgLog::default()));
    let mut st = stim(&m.p, s, lat, res, seed, &log);
    let (c, l) = model_run(&mut m, &mut st, &log);
    (c, l, m)
}

pub(super) fn check_functional(what: &str, log: &PgLog, n: usize) {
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
pub(super) fn lockstep(
    what: &str,
    s: &Setup,
    lat: Latency,
    res: ResPressure,
    seed: u64,
) -> (u64, f64, PgLog) {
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
