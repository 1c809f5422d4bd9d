//! The processor test's proofs that the checks are live (`testbench/tests/pg_processor.rs`): a
//! wrong result, mutated models caught at their first differing cycle, flipped bits, an
//! unrequested response (SVA) and a stuck processor (watchdog).

use super::*;

/// A result that differs from the functional gatherer is reported (the functional check is
/// live): one expected word is corrupted.
#[test]
pub(super) fn a_wrong_result_is_reported() {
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
pub(super) fn small_setup(seed: u64, n: usize) -> Setup {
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
pub(super) fn lockstep_outcome(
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
pub(super) fn first_difference(st: &Setup, seed: u64, mutation: ProcMutation) -> u64 {
    let mut good = PgProcessor::new(&Params::HARDWARE);
    let mut bad = PgProcessor::new(&Params::HARDWARE);
    bad.mutation = Some(mutation);
    let log = Rc::new(RefCell::new(PgLog::default()));
    let mut s = stim(
        &good.p,
        st,
        Latency::default(),
        ResPressure::RANDOM,
        seed,
        &log,
    );
    first_divergence(&mut good, &mut bad, &mut s, 2_000_000)
        .unwrap_or_else(|| panic!("{mutation:?} never showed on an output"))
}

/// Mutations of the model are caught by lockstep at the first cycle where they show on an
/// output: a response routed to the wrong thread, the bound read from the wrong list
/// position, far subtrees pushed although beyond the bound.
#[test]
pub(super) fn mutated_models_are_caught_at_their_first_differing_cycle() {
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
pub(super) fn flipped_result_and_address_bits_are_caught() {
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
pub(super) fn an_unrequested_response_trips_the_sva() {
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
pub(super) fn watchdog_reports_a_stuck_processor() {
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
