//! Lockstep of `pm_selftest_top` against its cycle model: passes on random traffic, catches a
//! single flipped bit at the right cycle and port, stops on an SVA failure, writes waveforms.
//! Seeds come from `PM_SEED` (default 1) and are printed.
// The RTL exists only when build.rs found Verilator.
#![cfg(pm_rtl)]

use pm_model::hw::selftest_top::SelftestTop;
use pm_model::params::Params;
use pm_model::sim::{CycleModel, PortMap};
use pm_testbench::harness::lockstep::{run, Injection, Options, Stimulus, VcdMode};
use pm_testbench::harness::vcd::WaveClock;
use pm_testbench::stim::selftest_top::SelftestStim;
use pm_testbench::verilated::PM_SELFTEST_TOP;
use std::collections::BTreeSet;

fn seed() -> u64 {
    pm_model::sampling::seed_from_env(module_path!(), 1)
}

fn stim_factory(seed: u64) -> impl Fn() -> Box<dyn Stimulus> {
    move || Box::new(SelftestStim::new(&Params::HARDWARE, seed)) as Box<dyn Stimulus>
}

fn model() -> SelftestTop {
    SelftestTop::new(&Params::HARDWARE)
}

#[test]
fn selftest_passes_in_lockstep() {
    let seed = seed();
    let mut m = model();
    let make = stim_factory(seed);
    let opts = Options {
        cycles: 300_000,
        repro: format!("PM_SEED={seed} cargo test --release --test selftest_top"),
        ..Options::default()
    };
    let o = run(&mut m, &PM_SELFTEST_TOP, &make, &opts).unwrap();
    if let Some(mm) = &o.mismatch {
        panic!("{mm}");
    }
    assert_eq!(o.cycles, 300_000);
    // Both handshakes of the FIFO path are counted (the loop below would pass on none).
    let labels: Vec<&str> = o.transactions.iter().map(|(l, _)| l.as_str()).collect();
    for want in ["in_valid_i/in_ready_o", "out_valid_o/out_ready_i"] {
        assert!(labels.contains(&want), "no {want} transfers: {labels:?}");
    }
    for (hs, n) in &o.transactions {
        assert!(*n > 10_000, "too little traffic on {hs}: {n}");
    }
}

/// The stimulus must reach the corners that make the comparison meaningful: a full FIFO (so
/// the no-push-when-full rule is exercised), an empty one, and both handshakes stalled.
#[test]
fn selftest_traffic_fills_and_drains_the_fifo() {
    let seed = seed();
    let mut m = model();
    let ports = m.ports().clone();
    let mut stim = SelftestStim::new(&Params::HARDWARE, seed);
    let count = ports.handle("fifo_count_o");
    let (mut inp, mut out, mut prev) = (
        vec![0; ports.in_words()],
        vec![0; ports.out_words()],
        vec![0; ports.out_words()],
    );
    let (mut full, mut empty) = (0, 0);
    for c in 0..300_000 {
        stim.drive(c, &prev, &mut inp);
        m.eval(&inp, &mut out);
        m.tick(&inp);
        match count.get(&out) {
            128 => full += 1,
            0 => empty += 1,
            _ => {}
        }
        std::mem::swap(&mut prev, &mut out);
    }
    assert!(full > 1000, "FIFO full in only {full} cycles");
    assert!(empty > 1000, "FIFO empty in only {empty} cycles");
}

#[test]
fn a_flipped_bit_is_caught_at_its_cycle_and_port() {
    let seed = seed();
    let cases = [
        (1234u64, "out_sum_o", 3usize),
        (777, "in_ready_o", 0),
        (5000, "pg_res_is_ravg_o", 530),
        (4321, "rc_eye_result_o", 0),
        (90, "fifo_count_o", 7),
        (2500, "ctrl_pg_caustic_o", 217),
    ];
    for (cycle, port, bit) in cases {
        let mut m = model();
        let make = stim_factory(seed);
        let opts = Options {
            cycles: 10_000,
            inject: Some(Injection {
                cycle,
                port: port.to_string(),
                bit,
            }),
            ..Options::default()
        };
        let o = run(&mut m, &PM_SELFTEST_TOP, &make, &opts).unwrap();
        let mm = o.mismatch.expect("the flipped bit must be caught");
        assert_eq!(mm.cycle, cycle, "{mm}");
        assert!(!mm.sva);
        assert_eq!(mm.ports.len(), 1, "only the flipped port differs: {mm}");
        let d = &mm.ports[0];
        assert_eq!(d.port, port);
        let diff: Vec<u32> = d
            .expected
            .iter()
            .zip(&d.actual)
            .map(|(a, b)| a ^ b)
            .collect();
        let mut want = vec![0u32; diff.len()];
        want[bit / 32] = 1 << (bit % 32);
        assert_eq!(diff, want, "exactly bit {bit} differs");
        // The report names the cycle and the port, and says how to reproduce.
        assert!(mm.text.contains(&format!("cycle {cycle}")));
        assert!(mm.text.contains(port));
        assert!(mm.text.contains("repro:"));
    }
}

/// Fills the FIFO, then withdraws an offered word while it is still refused: the RTL's
/// handshake-stability assertion must stop the run in that cycle.
struct Violator {
    rst: pm_model::sim::PortHandle,
    valid: pm_model::sim::PortHandle,
    data: pm_model::sim::PortHandle,
    out_ready: pm_model::sim::PortHandle,
    drop_at: u64,
}

impl Stimulus for Violator {
    fn drive(&mut self, cycle: u64, _prev: &[u32], inp: &mut [u32]) {
        self.rst.set(inp, (cycle >= 2) as u64);
        self.out_ready.set(inp, 0);
        self.valid
            .set(inp, (cycle >= 2 && cycle < self.drop_at) as u64);
        self.data.set(inp, 0x3c00_4000);
    }
}

#[test]
fn sva_failure_stops_the_run() {
    let mut m = model();
    let p = m.ports().clone();
    // 2 reset cycles + 128 pushes fill the FIFO; valid stays up while refused, then drops.
    let drop_at = 2 + 128 + 5;
    let make = move || {
        Box::new(Violator {
            rst: p.handle("rst_ni"),
            valid: p.handle("in_valid_i"),
            data: p.handle("in_data_i"),
            out_ready: p.handle("out_ready_i"),
            drop_at,
        }) as Box<dyn Stimulus>
    };
    let o = run(
        &mut m,
        &PM_SELFTEST_TOP,
        &make,
        &Options {
            cycles: 1000,
            ..Options::default()
        },
    )
    .unwrap();
    let mm = o.mismatch.expect("the assertion must fire");
    assert!(mm.sva, "{mm}");
    assert_eq!(mm.cycle, drop_at, "{mm}");
    assert!(
        mm.ports.is_empty(),
        "outputs agree; only the assertion fired: {mm}"
    );
}

fn vcd_vars(path: &std::path::Path) -> (BTreeSet<String>, u64, u64) {
    let f = std::io::BufReader::new(std::fs::File::open(path).unwrap());
    let mut p = vcd::Parser::new(f);
    let h = p.parse_header().unwrap();
    let mut names = BTreeSet::new();
    fn walk(items: &[vcd::ScopeItem], prefix: &str, out: &mut BTreeSet<String>) {
        for it in items {
            match it {
                vcd::ScopeItem::Scope(s) => {
                    walk(&s.items, &format!("{prefix}{}.", s.identifier), out)
                }
                vcd::ScopeItem::Var(v) => {
                    let idx = v.index.map(|i| i.to_string()).unwrap_or_default();
                    out.insert(format!("{prefix}{}{idx}:{}", v.reference, v.size));
                }
                _ => {}
            }
        }
    }
    walk(&h.items, "", &mut names);
    let (mut first, mut last) = (u64::MAX, 0);
    for cmd in p {
        if let vcd::Command::Timestamp(t) = cmd.unwrap() {
            first = first.min(t);
            last = last.max(t);
        }
    }
    (names, first, last)
}

#[test]
fn window_waveforms_cover_the_cycles_before_a_mismatch() {
    let seed = seed();
    let dir = std::env::temp_dir().join(format!("pmsim-vcd-window-{}", std::process::id()));
    let mut m = model();
    let make = stim_factory(seed);
    let opts = Options {
        cycles: 5000,
        vcd: VcdMode::Window(dir.clone(), 50),
        inject: Some(Injection {
            cycle: 3000,
            port: "out_prod_o".into(),
            bit: 15,
        }),
        ..Options::default()
    };
    let o = run(&mut m, &PM_SELFTEST_TOP, &make, &opts).unwrap();
    assert_eq!(o.mismatch.as_ref().map(|m| m.cycle), Some(3000));
    let (rtl, r0, r1) = vcd_vars(&dir.join("rtl.vcd"));
    let (model, m0, m1) = vcd_vars(&dir.join("model.vcd"));
    // Same window: cycles 2951..=3000, one clock period per cycle (5 ns at the default
    // 200 MHz), the rising edge half a period in.
    let c = WaveClock::default();
    assert_eq!((m0, m1), (c.low(2951), c.high(3000)));
    assert_eq!((m0, m1), (14_755_000, 15_002_500));
    assert_eq!((r0, r1), (m0, m1));
    // Every signal of the model's trace exists in the RTL's, same path and width.
    let missing: Vec<_> = model.difference(&rtl).collect();
    assert!(
        missing.is_empty(),
        "model signals not in the RTL trace: {missing:?}"
    );
    assert!(
        model.contains("TOP.pm_selftest_top.out_prod_o[15:0]:16"),
        "{model:?}"
    );
    assert!(model.contains("TOP.pm_selftest_top.u_fifo.count_q[7:0]:8"));
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn full_waveforms_of_a_passing_run() {
    let seed = seed();
    let dir = std::env::temp_dir().join(format!("pmsim-vcd-full-{}", std::process::id()));
    let mut m = model();
    let make = stim_factory(seed);
    let opts = Options {
        cycles: 300,
        vcd: VcdMode::Full(dir.clone()),
        ..Options::default()
    };
    let o = run(&mut m, &PM_SELFTEST_TOP, &make, &opts).unwrap();
    assert!(o.passed());
    let (rtl, r0, r1) = vcd_vars(&dir.join("rtl.vcd"));
    let (model, m0, m1) = vcd_vars(&dir.join("model.vcd"));
    let c = WaveClock::default();
    assert_eq!((r0, r1), (0, c.high(299)));
    assert_eq!((m0, m1), (0, 1_497_500));
    assert!(model.is_subset(&rtl));
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn port_lists_are_checked_against_the_rtl() {
    use pm_model::sim::Port;
    use pm_testbench::verilated::Rtl;
    assert!(Rtl::check_ports(&PM_SELFTEST_TOP, model().ports()).is_ok());
    let mut ports: Vec<Port> = model().ports().ports().to_vec();
    ports[2].name = "in_ready_q".into();
    let err = Rtl::check_ports(&PM_SELFTEST_TOP, &PortMap::new(ports))
        .unwrap_err()
        .to_string();
    assert!(
        err.contains("in_ready_o") && err.contains("in_ready_q"),
        "{err}"
    );
}

/// Several Verilated models in one thread: an assertion is reported by the model that fired it,
/// and freeing models in any order works (Verilator 5.006 keys both on the thread's current
/// context; the shim makes each model's context current on every call).
#[test]
fn models_in_one_thread_keep_their_own_context() {
    use pm_testbench::verilated::Rtl;
    let m = model();
    let p = m.ports().clone();
    let idle = Rtl::new(&PM_SELFTEST_TOP, false);
    let mut dut = Rtl::new(&PM_SELFTEST_TOP, false);
    let younger = Rtl::new(&PM_SELFTEST_TOP, false);
    drop(younger);
    let mut v = Violator {
        rst: p.handle("rst_ni"),
        valid: p.handle("in_valid_i"),
        data: p.handle("in_data_i"),
        out_ready: p.handle("out_ready_i"),
        drop_at: 2 + 128 + 3,
    };
    let (mut inp, mut out) = (vec![0; p.in_words()], vec![0; p.out_words()]);
    for c in 0..200 {
        v.drive(c, &out.clone(), &mut inp);
        dut.cycle(&inp, &mut out);
    }
    assert!(dut.got_error(), "the violating model reports its assertion");
    assert!(!idle.got_error(), "the idle model does not");
    drop(dut);
    drop(idle);
}
