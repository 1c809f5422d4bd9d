//! Lockstep of `pm_pg_queues` (the photon gatherer's queues and selector, seed section 7.3.4)
//! against `pm_model::hw::pg_queues::PgQueues`, and of `pm_pg_queues_legacy` (the policy
//! before issue 10) against `PgQueues::legacy()`: random and adversarial traffic (every request
//! in one queue, queues filled to the brim, long output backpressure, tile ends, the one-FIFO
//! configuration, recorded request streams), flipped output bits and a mutated selector caught
//! at their cycle, a handshake violation caught by the SVA.
//!
//! The service order is also checked against an independent statement of the chapter's
//! policy, `pm_model::gatherer::queues::HashedQueues` (plain queues of request ids, no pointers,
//! arrays or prefetch): [`RefCheck`] tells it each cycle's handshakes of the cycle model and
//! requires, request by request, that every job the model offers is the one the reference
//! serves, that the input readies are the reference's "queue not full", and that a job is
//! offered exactly when the reference has one (one bubble per selection). Seeds from `PM_SEED`
//! (printed).

use pm_model::catalog;
use pm_model::gatherer::hash::queue_of;
use pm_model::gatherer::queues::{HashedQueues, QueuePolicy, CAUSTIC_QUEUE, IS_RAVG_QUEUE};
use pm_model::hw::pg_queues::{
    PgQueues, PgQueuesPorts, QueuesMutation, COUNT_W, PG_REQ_W, RC_FG_HIT_W,
};
use pm_model::num::QPos;
use pm_model::params::{Params, CIS_QUEUE_SLOTS, FG_QUEUES, QUEUE_SLOTS};
use pm_model::render::driver::{self, Quiet};
use pm_model::render::Numerics;
use pm_model::sim::{get_bits, CycleModel};
use pm_testbench::cosim::gatherer::read_tiles;
use pm_testbench::harness::lockstep::{run, Injection, Options, Outcome, Stimulus};
use pm_testbench::stim::common::{HitPattern, ReadyPattern, RESET_CYCLES};
use pm_testbench::stim::pg_queues::{QueuesStim, QueuesStimCfg};
use pm_testbench::verilated::{TopFns, PG_QUEUES, PG_QUEUES_LEGACY};
use std::collections::BTreeMap;
use std::path::Path;
use std::sync::Arc;

fn seed() -> u64 {
    pm_model::sampling::seed_from_env(module_path!(), 1)
}

/// Which block: the chapter's (`pm_pg_queues`) or the legacy one.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Block {
    Chapter,
    Legacy,
}

impl Block {
    fn model(self) -> PgQueues {
        match self {
            Block::Chapter => PgQueues::new(),
            Block::Legacy => PgQueues::legacy(),
        }
    }
    fn rtl(self) -> &'static TopFns {
        match self {
            Block::Chapter => &PG_QUEUES,
            Block::Legacy => &PG_QUEUES_LEGACY,
        }
    }
}

fn lockstep_with(
    mut m: PgQueues,
    top: &'static TopFns,
    cfg: QueuesStimCfg,
    cycles: u64,
    inject: Option<Injection>,
) -> Outcome {
    let ports = m.p.clone();
    let make = move || Box::new(QueuesStim::new(&ports, cfg.clone())) as Box<dyn Stimulus>;
    let opts = Options {
        cycles,
        inject,
        repro: "cargo test --release -p pm-testbench --test pg_queues".into(),
        ..Options::default()
    };
    run(&mut m, top, &make, &opts).unwrap()
}

fn lockstep(b: Block, cfg: QueuesStimCfg, cycles: u64, inject: Option<Injection>) -> Outcome {
    lockstep_with(b.model(), b.rtl(), cfg, cycles, inject)
}

fn must_pass(o: &Outcome) {
    if let Some(mm) = &o.mismatch {
        panic!("{mm}");
    }
}

fn transfers(o: &Outcome, label: &str) -> u64 {
    o.transactions
        .iter()
        .find(|(l, _)| l == label)
        .map_or(0, |t| t.1)
}

/// The independent check of one run's service order: the reference queues, told each cycle's
/// handshakes, predict every ready, every offer and every job.
struct RefCheck {
    r: HashedQueues,
    p: PgQueuesPorts,
    reorder: bool,
    /// Bit offset of `y` in rc_fg_hit and of the type code in pg_req, from the catalogue.
    y_off: usize,
    type_off: usize,
    /// The word and tile of every request id.
    words: Vec<(Vec<u32>, u64)>,
    /// Legacy policy: a tile end is being flushed.
    flushing: bool,
    /// Requests held per tile (final gathers).
    held_per_tile: BTreeMap<u64, u64>,
    tile: u64,
    cov: Coverage,
}

/// What a run exercised.
#[derive(Clone, Debug, Default)]
struct Coverage {
    cycles: u64,
    jobs: [u64; 3],
    /// Largest fill of any hash queue.
    max_fill: usize,
    /// Largest fill of the caustic / IS/Ravg queues.
    max_cis_fill: usize,
    tile_ends: u64,
    flush_cycles: u64,
    selections: u64,
    tied_selections: u64,
    /// Offers refused because the target queue was full.
    full_refusals: u64,
    /// Final gathers accepted while a request of an earlier tile was still queued.
    overlapping_pushes: u64,
    /// Cycles in which the bypass register supplied the offered head.
    bypass_cycles: u64,
    /// Caustic or IS/Ravg jobs taken while a hash queue held a request (drain until empty).
    cis_jobs_with_fg_waiting: u64,
    /// Longest run of cycles with a job offered and refused (output backpressure).
    longest_refusal: u64,
}

impl RefCheck {
    fn new(p: &PgQueuesPorts, policy: QueuePolicy, reorder: bool) -> Self {
        let params = Params::HARDWARE;
        let hit = catalog::find(&params, "rc_fg_hit").unwrap();
        let req = catalog::buses(&params)
            .into_iter()
            .find(|b| b.name == "pg_req")
            .unwrap();
        RefCheck {
            r: HashedQueues::with_policy(QUEUE_SLOTS, CIS_QUEUE_SLOTS, policy),
            p: p.clone(),
            reorder,
            y_off: hit.field("y").unwrap().offset,
            type_off: req.type_offset,
            words: Vec::new(),
            flushing: false,
            held_per_tile: BTreeMap::new(),
            tile: 0,
            cov: Coverage::default(),
        }
    }

    fn fg_queue(&self, w: &[u32]) -> usize {
        if !self.reorder {
            return 0;
        }
        let c = |k: usize| get_bits(w, self.y_off + 16 * k, 16) as u16;
        queue_of(QPos {
            x: c(0),
            y: c(1),
            z: c(2),
        })
    }

    fn req_queue(&self, w: &[u32]) -> usize {
        if get_bits(w, self.type_off, 1) == 1 {
            IS_RAVG_QUEUE
        } else {
            CAUSTIC_QUEUE
        }
    }

    fn kind_of(q: usize) -> u64 {
        match q {
            CAUSTIC_QUEUE => 1,
            IS_RAVG_QUEUE => 2,
            _ => 0,
        }
    }

    /// One cycle's inputs and outputs (sampled before the edge).
    fn cycle(&mut self, c: u64, inp: &[u32], out: &[u32], refusal: &mut u64) -> Result<(), String> {
        let p = self.p.clone();
        if !p.rst_ni.bit(inp) {
            return Ok(());
        }
        self.cov.cycles += 1;
        let err = |what: String| Err(format!("cycle {c}: {what}"));
        // Readies and the offer, from the state before this cycle's events.
        let (fg_v, fg_r) = (p.fg_valid_i.bit(inp), p.fg_ready_o.bit(out));
        let fg_w = p.fg_i.words(inp).to_vec();
        let fg_q = self.fg_queue(&fg_w);
        if fg_v {
            let want = !self.flushing && self.r.has_room(fg_q);
            if fg_r != want {
                return err(format!(
                    "fg_ready_o {fg_r}, reference {want} (queue {fg_q})"
                ));
            }
            if !self.r.has_room(fg_q) {
                self.cov.full_refusals += 1;
            }
        }
        let (rq_v, rq_r) = (p.req_valid_i.bit(inp), p.req_ready_o.bit(out));
        let rq_w = p.req_i.words(inp).to_vec();
        let rq_q = self.req_queue(&rq_w);
        if rq_v {
            let want = self.r.has_room(rq_q);
            if rq_r != want {
                return err(format!(
                    "req_ready_o {rq_r}, reference {want} (queue {rq_q})"
                ));
            }
            if !want {
                self.cov.full_refusals += 1;
            }
        }
        let (te_v, te_r) = (p.tile_end_valid_i.bit(inp), p.tile_end_ready_o.bit(out));
        let te_want = !self.r.policy().tile_flush || (self.flushing && !self.r.fg_held());
        if te_r != te_want {
            return err(format!("tile_end_ready_o {te_r}, reference {te_want}"));
        }
        // counts_o shows the fills before this cycle's events.
        let w = p.counts_o.words(out);
        for q in 0..FG_QUEUES + 2 {
            let n = get_bits(w, q * COUNT_W, COUNT_W) as usize;
            if n != self.r.len(q) {
                return err(format!("queue {q} holds {n}, reference {}", self.r.len(q)));
            }
            if q < FG_QUEUES {
                self.cov.max_fill = self.cov.max_fill.max(n);
            } else {
                self.cov.max_cis_fill = self.cov.max_cis_fill.max(n);
            }
        }
        let jv = p.job_valid_o.bit(out);
        if jv != self.r.offers() {
            return err(format!(
                "job_valid_o {jv}, reference {} (selected {:?})",
                self.r.offers(),
                self.r.selected()
            ));
        }
        if jv {
            // The offer is the head of the reference's selected queue, whether or not it is
            // taken in this cycle.
            let q = self.r.selected().unwrap();
            let k = p.job_kind_o.get(out);
            if k != Self::kind_of(q) {
                return err(format!("job_kind_o {k}, reference queue {q}"));
            }
            let id = self.r.front(q).unwrap();
            let got = p.job_bits_o.words(out);
            if got != &self.words[id].0[..] {
                return err(format!(
                    "job_bits_o {got:08x?} is not request {id}, the head of queue {q}: {:08x?}",
                    self.words[id].0
                ));
            }
        }
        // The job taken in this cycle.
        if jv && p.job_ready_i.bit(inp) {
            *refusal = 0;
            let fg_waiting = self.r.fg_held();
            let (q, id) = self.r.serve().ok_or("reference has no job")?;
            let tile = &self.words[id].1;
            self.cov.jobs[Self::kind_of(q) as usize] += 1;
            if q < FG_QUEUES {
                *self.held_per_tile.get_mut(tile).unwrap() -= 1;
            } else if fg_waiting {
                self.cov.cis_jobs_with_fg_waiting += 1;
            }
        } else if jv {
            *refusal += 1;
            self.cov.longest_refusal = self.cov.longest_refusal.max(*refusal);
        }
        // Pushes.
        if fg_v && fg_r {
            let id = self.words.len();
            let mut w = fg_w;
            pm_model::hw::pg_queues::mask_to(&mut w, RC_FG_HIT_W);
            w.resize(p.job_bits_o.words(out).len(), 0);
            self.words.push((w, self.tile));
            if !self.r.try_push(id, fg_q) {
                return err(format!(
                    "the model took a final gather into full queue {fg_q}"
                ));
            }
            if self.held_per_tile.range(..self.tile).any(|(_, &n)| n > 0) {
                self.cov.overlapping_pushes += 1;
            }
            *self.held_per_tile.entry(self.tile).or_default() += 1;
        }
        if rq_v && rq_r {
            let id = self.words.len();
            let mut w = rq_w;
            pm_model::hw::pg_queues::mask_to(&mut w, PG_REQ_W);
            self.words.push((w, self.tile));
            if !self.r.try_push(id, rq_q) {
                return err(format!("the model took a request into full queue {rq_q}"));
            }
        }
        // Tile end (with TileFlush: the flush starts the cycle after the marker is offered
        // and ends with its handshake).
        if te_v && te_r {
            self.cov.tile_ends += 1;
            self.tile += 1;
        }
        if self.r.policy().tile_flush {
            if self.flushing {
                self.cov.flush_cycles += 1;
            }
            if !self.flushing && te_v {
                self.flushing = true;
            } else if self.flushing && te_v && te_r {
                self.flushing = false;
            }
        }
        self.r.settle();
        let s = self.r.stats();
        self.cov.selections = s.selections;
        self.cov.tied_selections = s.tied_selections;
        Ok(())
    }
}

/// Run the model alone (faithful or mutated) with the stimulus and the reference check; the
/// coverage, or the first disagreement with the reference.
fn replay(m: &mut PgQueues, cfg: QueuesStimCfg, cycles: u64) -> Result<Coverage, String> {
    let p = m.p.clone();
    let reorder = cfg.reorder;
    let recorded = cfg.recorded.is_some();
    let mut stim = QueuesStim::new(&p, cfg);
    let mut chk = RefCheck::new(&p, m.policy(), reorder);
    let (mut inp, mut out, mut prev) = (
        vec![0; p.map.in_words()],
        vec![0; p.map.out_words()],
        vec![0; p.map.out_words()],
    );
    let mut refusal = 0;
    for c in 0..cycles {
        stim.drive(c, &prev, &mut inp);
        m.eval(&inp, &mut out);
        if m.regs().3 || m.regs().4 {
            chk.cov.bypass_cycles += p.job_valid_o.get(&out);
        }
        chk.cycle(c, &inp, &out, &mut refusal)?;
        m.tick(&inp);
        std::mem::swap(&mut prev, &mut out);
        if recorded && stim.recorded_done() && chk.r.held() == 0 {
            break;
        }
    }
    if recorded && !stim.recorded_done() {
        return Err(format!(
            "the recorded streams did not get through in {cycles} cycles"
        ));
    }
    Ok(chk.cov)
}

/// The reference agrees with the model over the whole run.
fn replay_ok(b: Block, cfg: QueuesStimCfg, cycles: u64) -> Coverage {
    let cov = replay(&mut b.model(), cfg, cycles).unwrap_or_else(|e| panic!("{e}"));
    println!("{b:?}: {cov:?}");
    cov
}

#[test]
fn queues_random_traffic_in_lockstep_and_in_reference_order() {
    let cfg = QueuesStimCfg::new(seed());
    let o = lockstep(Block::Chapter, cfg.clone(), 400_000, None);
    must_pass(&o);
    assert!(
        transfers(&o, "fg_valid_i/fg_ready_o") > 20_000,
        "{:?}",
        o.transactions
    );
    // Controller requests are served only while every hash queue is empty (final gathers
    // first, no flush at tile ends), so the req port moves less than the fg port: 3 604 at
    // seed 1.
    assert!(
        transfers(&o, "req_valid_i/req_ready_o") > 2_000,
        "{:?}",
        o.transactions
    );
    assert!(transfers(&o, "job_valid_o/job_ready_i") > 20_000);
    let c = replay_ok(Block::Chapter, cfg, 400_000);
    assert!(c.tile_ends > 50, "tile ends: {}", c.tile_ends);
    assert_eq!(
        c.max_fill, QUEUE_SLOTS,
        "some hash queue must fill to the brim"
    );
    assert_eq!(
        c.max_cis_fill, CIS_QUEUE_SLOTS,
        "a controller queue must fill"
    );
    assert!(
        c.jobs.iter().all(|&k| k > 1_000),
        "jobs per kind {:?}",
        c.jobs
    );
    assert!(
        c.tied_selections > 100,
        "ties decided: {}",
        c.tied_selections
    );
    assert!(c.full_refusals > 1_000);
    assert!(c.bypass_cycles > 100, "bypass: {}", c.bypass_cycles);
    // Two tiles in flight: the next tile's final gathers enter while the last tile's wait.
    assert!(c.overlapping_pushes > 1_000, "{}", c.overlapping_pushes);
    // Drain until empty: a selected caustic or IS/Ravg queue is not left for waiting final
    // gathers.
    assert!(c.cis_jobs_with_fg_waiting > 100);
    assert_eq!(c.flush_cycles, 0);
}

#[test]
fn legacy_queues_in_lockstep_and_in_reference_order() {
    let cfg = QueuesStimCfg::new(seed() ^ 0x55);
    let o = lockstep(Block::Legacy, cfg.clone(), 300_000, None);
    must_pass(&o);
    let c = replay_ok(Block::Legacy, cfg, 300_000);
    assert!(c.tile_ends > 50, "tile ends: {}", c.tile_ends);
    assert!(
        c.flush_cycles > 1_000,
        "tile-end flushes: {} cycles",
        c.flush_cycles
    );
    assert_eq!(c.overlapping_pushes, 0, "the flush keeps tiles apart");
    assert_eq!(c.max_fill, QUEUE_SLOTS);
    assert!(
        c.jobs.iter().all(|&k| k > 1_000),
        "jobs per kind {:?}",
        c.jobs
    );
    assert!(c.tied_selections > 100);
}

#[test]
fn queues_every_request_in_one_queue() {
    let mut cfg = QueuesStimCfg::new(seed() ^ 0x11);
    cfg.pattern = HitPattern::OneCell;
    cfg.fg_rate = 256;
    cfg.drain = ReadyPattern::new(5000, 4);
    let o = lockstep(Block::Chapter, cfg.clone(), 150_000, None);
    must_pass(&o);
    let c = replay_ok(Block::Chapter, cfg, 150_000);
    assert_eq!(c.max_fill, QUEUE_SLOTS);
    assert!(c.full_refusals > 10_000, "{}", c.full_refusals);
}

/// The consumer stalls for up to 20 000 cycles at a time: every queue fills to the brim and
/// stays there; offers are held for thousands of cycles.
#[test]
fn queues_under_long_output_backpressure() {
    let mut cfg = QueuesStimCfg::new(seed() ^ 0x66);
    cfg.pattern = HitPattern::Spread;
    cfg.req_rate = 120;
    cfg.drain = ReadyPattern::new(20_000, 10);
    // Long pauses of the final-gather stream after tile ends, so that the hash queues empty
    // now and then and the controller's queues (served only then) are drained too.
    cfg.tile_len = 400;
    cfg.tile_gap = 60_000;
    for b in [Block::Chapter, Block::Legacy] {
        let o = lockstep(b, cfg.clone(), 500_000, None);
        must_pass(&o);
        let c = replay_ok(b, cfg.clone(), 500_000);
        assert!(c.longest_refusal > 5_000, "{}", c.longest_refusal);
        assert_eq!(c.max_cis_fill, CIS_QUEUE_SLOTS);
        if b == Block::Chapter {
            assert_eq!(c.max_fill, QUEUE_SLOTS);
        } else {
            // Stalled flushes keep the fg input closed most of the run.
            assert!(c.flush_cycles > 100_000, "{}", c.flush_cycles);
        }
        assert!(
            c.jobs.iter().all(|&k| k > 300),
            "jobs per kind {:?}",
            c.jobs
        );
    }
}

#[test]
fn queues_one_fifo_configuration_and_spread_hits() {
    for reorder in [false, true] {
        let mut cfg = QueuesStimCfg::new(seed() ^ 0x22);
        cfg.reorder = reorder;
        cfg.pattern = HitPattern::Spread;
        cfg.tile_len = 300;
        let o = lockstep(Block::Chapter, cfg.clone(), 250_000, None);
        must_pass(&o);
        let c = replay_ok(Block::Chapter, cfg, 250_000);
        assert!(c.tile_ends > 50, "tile ends: {}", c.tile_ends);
        // Controller requests are served only while every hash queue is empty: with spread
        // hits that is rare (110 and 115 jobs at seed 1).
        assert!(
            c.jobs[0] > 10_000 && c.jobs[1] > 50 && c.jobs[2] > 50,
            "jobs per kind {:?}",
            c.jobs
        );
        if !reorder {
            assert_eq!(c.max_fill, QUEUE_SLOTS, "the one FIFO fills");
        }
    }
}

/// A small render's recorded request streams (`render --record`, several tiles), tile by tile
/// with tile ends, through both blocks in lockstep and in reference order.
#[test]
fn queues_on_recorded_streams() {
    for (name, size) in [("cornell_box.toml", 32), ("cornell_caustics.toml", 32)] {
        let scene = Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("../scenes")
            .join(name);
        let mut s = pm_model::scene::load(&scene).unwrap();
        s.set_image_size(size, size);
        let dir = std::env::temp_dir().join(format!("pm_pgq_rec_{}_{name}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        driver::run(&s, Numerics::Packet, Some(&dir), &Quiet).unwrap();
        let tiles = read_tiles(&dir).unwrap();
        let _ = std::fs::remove_dir_all(&dir);
        assert!(tiles.len() >= 4, "{name}: {} tiles", tiles.len());
        let n: usize = tiles.iter().map(|t| t.fg.len() + t.req.len()).sum();
        let mut cfg = QueuesStimCfg::new(seed() ^ 0x77);
        cfg.recorded = Some(Arc::new(tiles));
        cfg.fg_rate = 256;
        cfg.req_rate = 128;
        cfg.tile_gap = 50;
        cfg.drain = ReadyPattern::new(2000, 2);
        let cycles = 40 * n as u64 + 100_000;
        for b in [Block::Chapter, Block::Legacy] {
            let c = replay_ok(b, cfg.clone(), cycles);
            assert_eq!(
                c.jobs.iter().sum::<u64>() as usize,
                n,
                "{name}: every request served"
            );
            assert!(
                c.tile_ends >= 4 && c.max_fill == QUEUE_SLOTS,
                "{name} {b:?}"
            );
            if b == Block::Chapter {
                assert!(c.overlapping_pushes > 0, "{name}: tiles overlap");
            }
            let o = lockstep(b, cfg.clone(), c.cycles + RESET_CYCLES + 10, None);
            must_pass(&o);
        }
    }
}

/// A one-bit change of the model's selection (`sel_o`) or of its datapath (`job_bits_o`) is
/// caught at that cycle on that port alone.
#[test]
fn queues_flipped_selector_or_data_bit_is_caught() {
    let seed = seed();
    for (cycle, port, bit) in [
        (5_000u64, "sel_o", 0usize),
        (7_777, "job_bits_o", 201),
        (900, "job_kind_o", 1),
    ] {
        let o = lockstep(
            Block::Chapter,
            QueuesStimCfg::new(seed),
            10_000,
            Some(Injection {
                cycle,
                port: port.into(),
                bit,
            }),
        );
        let mm = o.mismatch.expect("the flipped bit must be caught");
        assert_eq!(mm.cycle, cycle, "{mm}");
        assert_eq!(mm.ports.len(), 1, "{mm}");
        assert_eq!(mm.ports[0].port, port);
    }
}

fn mutated() -> PgQueues {
    let mut m = PgQueues::new();
    m.mutation = Some(QueuesMutation::TieToHighest);
    m
}

/// A mutated selector (ties to the highest index instead of the lowest) is caught by lockstep
/// at the first cycle where its outputs differ from the faithful model's, on `sel_o`; and the
/// reference rejects the mutated model's service order.
#[test]
fn queues_mutated_tie_break_is_caught_at_its_cycle() {
    let cfg = QueuesStimCfg::new(seed() ^ 0x33);
    // Where the two models first part, found by running them side by side.
    let mut good = PgQueues::new();
    let mut bad = mutated();
    let p = good.p.clone();
    let mut stim = QueuesStim::new(&p, cfg.clone());
    let (mut inp, mut og, mut ob, mut prev) = (
        vec![0; p.map.in_words()],
        vec![0; p.map.out_words()],
        vec![0; p.map.out_words()],
        vec![0; p.map.out_words()],
    );
    let mut first = None;
    for c in 0..100_000 {
        stim.drive(c, &prev, &mut inp);
        good.eval(&inp, &mut og);
        bad.eval(&inp, &mut ob);
        if og != ob {
            first = Some(c);
            break;
        }
        good.tick(&inp);
        bad.tick(&inp);
        std::mem::swap(&mut prev, &mut og);
    }
    let first = first.expect("the stimulus must reach a tie");
    let o = lockstep_with(mutated(), &PG_QUEUES, cfg.clone(), 100_000, None);
    let mm = o.mismatch.expect("the mutation must be caught");
    assert_eq!(mm.cycle, first, "{mm}");
    assert!(mm.ports.iter().any(|d| d.port == "sel_o"), "{mm}");
    // The reference: the mutated model offers the wrong queue's head in the cycle its wrong
    // pick takes effect, the same cycle.
    let e = replay(&mut mutated(), cfg, 100_000).expect_err("the reference must reject it");
    println!("reference: {e}");
    let at: u64 = e
        .strip_prefix("cycle ")
        .and_then(|s| s.split(':').next())
        .and_then(|s| s.parse().ok())
        .unwrap();
    assert_eq!(at, first, "{e}");
}

/// A producer that changes its word while it is refused breaks the handshake: the RTL's SVA
/// (`a_fg_stable`) stops the run within a cycle of the violation.
#[test]
fn queues_handshake_violation_trips_the_sva() {
    let mut cfg = QueuesStimCfg::new(seed() ^ 0x44);
    cfg.pattern = HitPattern::OneCell;
    cfg.fg_rate = 256;
    cfg.violate_from = Some(20_000);
    // Where the stimulus makes the violation (model alone).
    let mut m = PgQueues::new();
    let p = m.p.clone();
    let mut stim = QueuesStim::new(&p, cfg.clone());
    let (mut inp, mut out, mut prev) = (
        vec![0; p.map.in_words()],
        vec![0; p.map.out_words()],
        vec![0; p.map.out_words()],
    );
    for c in 0..200_000 {
        stim.drive(c, &prev, &mut inp);
        m.eval(&inp, &mut out);
        m.tick(&inp);
        std::mem::swap(&mut prev, &mut out);
        if stim.violated_at.is_some() {
            break;
        }
    }
    let at = stim
        .violated_at
        .expect("the stimulus must reach a refused word");
    let o = lockstep(Block::Chapter, cfg, 200_000, None);
    let mm = o.mismatch.expect("the SVA must stop the run");
    assert!(mm.sva, "{mm}");
    assert!(
        mm.cycle >= at && mm.cycle <= at + 1,
        "violation at {at}: {mm}"
    );
}
