//! The photon gatherer's queues and selector (`pm_pg_queues` and its cycle model
//! `pm_model::hw::pg_queues`; `pm_pg_queues_legacy` with the policy before issue 10) against an
//! independent statement of the chapter's policy
//! (`tests/oracle/selector.rs`, from docs/gatherer.md "Queues" and "Selector"), request by
//! request, on random streams (ties, queues filled to the brim, tile ends, one FIFO) and on the
//! recorded request streams of a render; and the untimed `HashedQueues` of the bandwidth study
//! against the same pick rule. Seeds from `PM_SEED` (printed).
#![cfg(pm_rtl)]

mod oracle;

use oracle::selector::{hash, pick, Policy, SelectorMonitor, FG};
use oracle::{run, Dut, ModelDut, RtlDut};
use pm_model::gatherer::queues::HashedQueues;
use pm_model::hw::pg_queues::{PgQueues, PgQueuesPorts, QueuesMutation, JOB_WORDS};
use pm_model::hw::pg_queues_legacy::pg_queues_legacy;
use pm_model::render::driver::{self, Quiet};
use pm_model::render::Numerics;
use pm_model::sim::{CycleModel, PortHandle, PortMap};
use pm_testbench::cosim::gatherer::read_tiles;
use pm_testbench::harness::lockstep::Stimulus;
use pm_testbench::stim::common::{HitPattern, Producer, ReadyPattern, RESET_CYCLES};
use pm_testbench::stim::pg_queues::{QueuesStim, QueuesStimCfg};
use pm_testbench::stim::photon_gatherer::Tile;
use pm_testbench::verilated::{PM_PG_QUEUES, PM_PG_QUEUES_LEGACY};
use rand::{Rng, SeedableRng};
use rand_pcg::Pcg64;
use std::collections::VecDeque;
use std::path::Path;

fn seed() -> u64 {
    pm_model::sampling::seed_from_env(module_path!(), 1)
}

fn ports() -> PortMap {
    PgQueues::new().ports().clone()
}

fn handles() -> PgQueuesPorts {
    PgQueues::new().p
}

fn monitored(
    dut: &mut dyn Dut,
    stim: &mut dyn Stimulus,
    policy: Policy,
    cycles: u64,
) -> SelectorMonitor {
    let p = ports();
    let mut mon = SelectorMonitor::new(&p, policy);
    run(dut, &p, stim, cycles, |c, i, o| {
        mon.observe(c, i, o);
        true
    });
    mon
}

fn must_pass(label: &str, m: &SelectorMonitor) {
    println!("{label}: {:?}", m.cov);
    assert!(m.errors.is_empty(), "{label}:\n{}", m.errors.join("\n"));
}

/// The random configurations: the default mix (a few cells, so queues tie often), every hit in
/// one queue behind a slow consumer (full queues, refusals), hits spread over every queue, and
/// the one-FIFO configuration.
fn random_configs() -> Vec<(&'static str, QueuesStimCfg, u64)> {
    let s = seed();
    let mut one = QueuesStimCfg::new(s ^ 0x11);
    one.pattern = HitPattern::OneCell;
    one.fg_rate = 256;
    one.drain = ReadyPattern::new(5000, 4);
    let mut spread = QueuesStimCfg::new(s ^ 0x22);
    spread.pattern = HitPattern::Spread;
    spread.tile_len = 300;
    let mut fifo = QueuesStimCfg::new(s ^ 0x33);
    fifo.reorder = false;
    vec![
        ("few cells", QueuesStimCfg::new(s), 200_000),
        ("one cell", one, 100_000),
        ("spread", spread, 100_000),
        ("one FIFO", fifo, 100_000),
    ]
}

fn random_streams(mk: &dyn Fn() -> Box<dyn Dut>, label: &str, policy: Policy) {
    let p = handles();
    let mut total = oracle::selector::Coverage::default();
    for (name, cfg, cycles) in random_configs() {
        let mut stim = QueuesStim::new(&p, cfg);
        let m = monitored(mk().as_mut(), &mut stim, policy, cycles);
        must_pass(&format!("{label}, {name}"), &m);
        assert!(
            m.cov.jobs.iter().sum::<u64>() > 5_000,
            "{name}: jobs {:?}",
            m.cov.jobs
        );
        assert!(m.cov.tile_ends > 5, "{name}: tile ends {}", m.cov.tile_ends);
        total.tile_ends += m.cov.tile_ends;
        total.tied_picks += m.cov.tied_picks;
        total.full_refusals += m.cov.full_refusals;
        total.preemptions += m.cov.preemptions;
        total.switches += m.cov.switches;
        total.max_fill = total.max_fill.max(m.cov.max_fill);
        for k in 0..3 {
            total.jobs[k] += m.cov.jobs[k];
        }
    }
    assert!(total.tied_picks > 100, "ties: {total:?}");
    assert!(total.full_refusals > 100, "full queues: {total:?}");
    if policy.preempt_cis {
        assert!(
            total.preemptions > 100,
            "caustic/IS pre-emptions: {total:?}"
        );
    }
    assert_eq!(total.max_fill, 128, "a hash queue fills to the brim");
    assert!(total.tile_ends > 50, "tile ends: {total:?}");
    assert!(total.jobs.iter().all(|&j| j > 1000), "{total:?}");
}

#[test]
fn queue_model_follows_the_policy_on_random_streams() {
    random_streams(
        &|| -> Box<dyn Dut> { Box::new(ModelDut(PgQueues::new())) },
        "model",
        Policy::CHAPTER,
    );
}

#[test]
fn queue_rtl_follows_the_policy_on_random_streams() {
    let p = ports();
    random_streams(
        &|| -> Box<dyn Dut> { Box::new(RtlDut::new(&PM_PG_QUEUES, &p)) },
        "RTL",
        Policy::CHAPTER,
    );
}

#[test]
fn legacy_queue_model_and_rtl_follow_the_legacy_policy_on_random_streams() {
    random_streams(
        &|| -> Box<dyn Dut> { Box::new(ModelDut(pg_queues_legacy())) },
        "legacy model",
        Policy::LEGACY,
    );
    let p = ports();
    random_streams(
        &|| -> Box<dyn Dut> { Box::new(RtlDut::new(&PM_PG_QUEUES_LEGACY, &p)) },
        "legacy RTL",
        Policy::LEGACY,
    );
}

/// A selector whose ties go to the highest index (the cycle model's mutation) is reported, and
/// so is the faithful model held to a reference with that tie-break: the comparison can fail.
#[test]
fn a_flipped_tie_break_is_reported() {
    let p = handles();
    let mut bad = PgQueues::new();
    bad.mutation = Some(QueuesMutation::TieToHighest);
    let mut stim = QueuesStim::new(&p, QueuesStimCfg::new(seed()));
    let m = monitored(&mut ModelDut(bad), &mut stim, Policy::CHAPTER, 50_000);
    assert!(
        !m.errors.is_empty(),
        "the mutated selector must be reported"
    );
    println!("mutated model: {}", m.errors[0]);
    let mut stim = QueuesStim::new(&p, QueuesStimCfg::new(seed()));
    let policy = Policy {
        ties_to_highest: true,
        ..Policy::CHAPTER
    };
    let m = monitored(&mut ModelDut(PgQueues::new()), &mut stim, policy, 50_000);
    assert!(
        !m.errors.is_empty(),
        "a reference with another tie-break must disagree"
    );
    println!("mutated reference: {}", m.errors[0]);
}

/// The pre-emption and flush rules are observable: the chapter's selector is reported against a
/// policy with pre-emption (or flushes), the legacy one against a policy without.
#[test]
fn the_preemption_and_flush_rules_are_observable() {
    let p = handles();
    let with_preempt = Policy {
        preempt_cis: true,
        ..Policy::CHAPTER
    };
    let with_flush = Policy {
        tile_end_flushes: true,
        ..Policy::CHAPTER
    };
    for (what, policy) in [("pre-emption", with_preempt), ("flushes", with_flush)] {
        let mut stim = QueuesStim::new(&p, QueuesStimCfg::new(seed()));
        let m = monitored(&mut ModelDut(PgQueues::new()), &mut stim, policy, 100_000);
        assert!(
            !m.errors.is_empty(),
            "the chapter's selector has no {what}, the monitor must say so"
        );
    }
    let mut stim = QueuesStim::new(&p, QueuesStimCfg::new(seed()));
    let m = monitored(
        &mut ModelDut(pg_queues_legacy()),
        &mut stim,
        Policy::CHAPTER,
        100_000,
    );
    assert!(
        !m.errors.is_empty(),
        "the legacy selector pre-empts and flushes, the chapter's policy must disagree"
    );
}

/// Recorded request streams: each tile's final gathers (`rc_to_pg`) and controller requests
/// (`ctrl_to_pg`) in recorded order, interleaved at random, a tile end after each tile, the
/// consumer with stall phases.
struct Recorded {
    tiles: Vec<Tile>,
    rng: Pcg64,
    rst: PortHandle,
    reorder: PortHandle,
    job_ready: PortHandle,
    fg: Producer,
    req: Producer,
    te: Producer,
    tile: usize,
    next_fg: usize,
    next_req: usize,
    drain: ReadyPattern,
}

impl Recorded {
    fn new(p: &PortMap, tiles: Vec<Tile>, seed: u64) -> Self {
        Recorded {
            tiles,
            rng: Pcg64::seed_from_u64(seed),
            rst: p.handle("rst_ni"),
            reorder: p.handle("cfg_reorder_i"),
            job_ready: p.handle("job_ready_i"),
            fg: Producer::new(p, "fg_valid_i", "fg_ready_o", Some("fg_i")),
            req: Producer::new(p, "req_valid_i", "req_ready_o", Some("req_i")),
            te: Producer::new(p, "tile_end_valid_i", "tile_end_ready_o", None),
            tile: 0,
            next_fg: 0,
            next_req: 0,
            drain: ReadyPattern::new(3000, 2),
        }
    }
}

impl Stimulus for Recorded {
    fn drive(&mut self, cycle: u64, prev: &[u32], inp: &mut [u32]) {
        self.rst.set(inp, (cycle >= RESET_CYCLES) as u64);
        self.reorder.set(inp, 1);
        if cycle > RESET_CYCLES {
            self.fg.observe(prev);
            self.req.observe(prev);
            let before = self.te.sent;
            self.te.observe(prev);
            if self.te.sent != before {
                self.tile += 1;
                (self.next_fg, self.next_req) = (0, 0);
            }
        }
        if cycle >= RESET_CYCLES && self.tile < self.tiles.len() {
            let t = &self.tiles[self.tile];
            let rng = &mut self.rng;
            if self.fg.idle() && self.te.idle() && self.next_fg < t.fg.len() && rng.random_bool(0.7)
            {
                self.fg.offer(t.fg[self.next_fg].clone());
                self.next_fg += 1;
            }
            if self.req.idle() && self.next_req < t.req.len() && rng.random_bool(0.3) {
                self.req.offer(t.req[self.next_req].clone());
                self.next_req += 1;
            }
            if self.fg.idle()
                && self.req.idle()
                && self.te.idle()
                && self.next_fg == t.fg.len()
                && self.next_req == t.req.len()
            {
                self.te.offer(Vec::new());
            }
        }
        self.fg.drive(inp);
        self.req.drive(inp);
        self.te.drive(inp);
        let r = cycle >= RESET_CYCLES && self.drain.next(&mut self.rng);
        self.job_ready.set(inp, r as u64);
    }
}

/// Two tiles of a 16 x 16 render of the caustics scene: final gathers, caustic and IS/Ravg
/// requests as the controller and ray caster sent them.
fn recorded_tiles() -> Vec<Tile> {
    let scene = Path::new(env!("CARGO_MANIFEST_DIR")).join("../scenes/cornell_caustics.toml");
    let mut s = pm_model::scene::load(&scene).unwrap();
    s.set_image_size(32, 16);
    let dir = std::env::temp_dir().join(format!("pm_queues_oracle_{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    driver::run(&s, Numerics::Packet, Some(&dir), &Quiet).unwrap();
    let mut tiles = read_tiles(&dir).unwrap();
    let _ = std::fs::remove_dir_all(&dir);
    for t in &mut tiles {
        for w in t.fg.iter_mut().chain(t.req.iter_mut()) {
            w.resize(JOB_WORDS, 0);
        }
    }
    tiles
}

fn recorded(mk: &dyn Fn() -> Box<dyn Dut>, label: &str, tiles: &[Tile], policy: Policy) {
    let p = ports();
    let n_fg: usize = tiles.iter().map(|t| t.fg.len()).sum();
    let n_req: usize = tiles.iter().map(|t| t.req.len()).sum();
    assert!(
        tiles.len() >= 2 && n_fg > 1000 && n_req > 100,
        "{n_fg} {n_req}"
    );
    let mut stim = Recorded::new(&p, tiles.to_vec(), seed());
    let mut mon = SelectorMonitor::new(&p, policy);
    let mut dut = mk();
    let mut done_at = None;
    run(dut.as_mut(), &p, &mut stim, 20_000_000, |c, i, o| {
        mon.observe(c, i, o);
        let served = mon.cov.jobs.iter().sum::<u64>() as usize;
        if served == n_fg + n_req && mon.cov.tile_ends == tiles.len() as u64 {
            done_at = Some(c);
            return false;
        }
        true
    });
    must_pass(&format!("{label}, recorded"), &mon);
    assert!(done_at.is_some(), "{label}: every recorded request served");
    assert_eq!(mon.cov.jobs[0] as usize, n_fg);
    assert!(
        mon.cov.jobs[1] > 0 && mon.cov.jobs[2] > 0,
        "{:?}",
        mon.cov.jobs
    );
    assert!(
        mon.cov.tied_picks > 10 && mon.cov.switches > 100,
        "{:?}",
        mon.cov
    );
}

#[test]
fn queue_model_and_rtl_follow_the_policy_on_recorded_streams() {
    let tiles = recorded_tiles();
    recorded(
        &|| -> Box<dyn Dut> { Box::new(ModelDut(PgQueues::new())) },
        "model",
        &tiles,
        Policy::CHAPTER,
    );
    let p = ports();
    recorded(
        &|| -> Box<dyn Dut> { Box::new(RtlDut::new(&PM_PG_QUEUES, &p)) },
        "RTL",
        &tiles,
        Policy::CHAPTER,
    );
    recorded(
        &|| -> Box<dyn Dut> { Box::new(RtlDut::new(&PM_PG_QUEUES_LEGACY, &p)) },
        "legacy RTL",
        &tiles,
        Policy::LEGACY,
    );
}

/// `HashedQueues` (the bandwidth study's lazy queues) serves in the order the documented rule
/// gives: a push into a full queue is held while the processors take one job at a time from the
/// selected queue (a queue stays selected until empty; then the pick: fullest, ties to the lowest
/// index) until the target queue has room; the end drains the same way.
#[test]
fn hashed_queues_serve_in_the_documented_order() {
    let mut g = Pcg64::seed_from_u64(seed() ^ 0x44);
    for slots in [1usize, 2, 3, 8] {
        let mut h = HashedQueues::new(slots);
        let mut q: Vec<VecDeque<usize>> = vec![VecDeque::new(); FG];
        let mut sel: Option<usize> = None;
        let mut served = Vec::new();
        // The selector is free when nothing is selected or its queue is empty; it then picks
        // at once (after every arrival and every job), so a queue is chosen when its first
        // request arrives, not when a processor next asks.
        let settle = |q: &Vec<VecDeque<usize>>, sel: &mut Option<usize>| {
            if sel.is_none_or(|s| q[s].is_empty()) {
                let f: Vec<usize> = q.iter().map(VecDeque::len).collect();
                *sel = pick(&f, false).0;
            }
        };
        let serve = |q: &mut Vec<VecDeque<usize>>,
                     sel: &mut Option<usize>,
                     served: &mut Vec<usize>|
         -> bool {
            settle(q, sel);
            let Some(r) = sel.and_then(|s| q[s].pop_front()) else {
                return false;
            };
            served.push(r);
            settle(q, sel);
            true
        };
        for r in 0..20_000usize {
            // A few queues, so that fills tie.
            let y = [
                g.random_range(0..3u16) << 12,
                g.random_range(0..2u16) << 12,
                0,
            ];
            let t = hash(y);
            while q[t].len() >= slots {
                serve(&mut q, &mut sel, &mut served);
            }
            q[t].push_back(r);
            settle(&q, &mut sel);
            h.push(r, t);
        }
        while serve(&mut q, &mut sel, &mut served) {}
        let (got, stats) = h.finish();
        assert_eq!(got.len(), served.len());
        let first = got.iter().zip(&served).position(|(a, b)| a != b);
        assert_eq!(
            first, None,
            "{slots} slots: orders part at request {first:?}"
        );
        assert!(stats.full_arrivals > 1000, "{stats:?}");
    }
}
