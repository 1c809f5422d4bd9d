//! The photon gatherer's queue policy, written from docs/gatherer.md "Queues" and "Selector"
//! (seed section 7.3.4), as a monitor of a queue block's ports (`pm_pg_queues`': `fg_*`,
//! `req_*`, `tile_end_*`, `job_valid_o/job_ready_i/job_kind_o/job_bits_o`, `cfg_reorder_i`).
//!
//! The monitor keeps its own copy of every queue, filled from the input handshakes (its own hash
//! of the hit point, from the documented formula), and checks every served job, request by
//! request: it is the head of its queue, and its queue is one the policy allows given the
//! fills the selector could have seen since the previous job. The policy:
//!
//! 1. a selected queue is drained until empty (a hash queue is never left while it holds
//!    requests);
//! 2. when the selector is free (its queue is empty), it picks the hash queue with the most
//!    requests, ties to the lowest index; if all are empty, the fuller of caustic and IS/Ravg,
//!    ties to caustic;
//! 3. with `preempt_cis` (`pm_pg_queues_legacy`), a caustic or IS/Ravg queue is left right
//!    after one of its jobs if some hash queue held a request at that job.
//!
//! Timing is left open on purpose, so the monitor also fits a re-timed block: a pick may have
//! been made from the fills at any cycle from the one after the previous job to this job's
//! cycle, as long as the selector was free then. Capacity (`fg_slots`, `cis_slots`) is exact:
//! an offer into a queue with room is taken unless a tile end is being flushed, one into a full
//! queue never is. Tile ends: with `tile_end_flushes`, the marker is accepted only once every
//! hash queue is empty, and then at the first such cycle, and every final gather that entered
//! before the marker was offered has been served when it is accepted; without, it is accepted
//! in the cycle it is offered and leaves the queues alone (docs/gatherer.md, "Tile end").

use pm_model::catalog;
use pm_model::params::Params;
use pm_model::sim::{get_bits, PortHandle, PortMap};
use std::collections::VecDeque;

/// Hashed final-gather queues (docs/gatherer.md).
pub const FG: usize = 17;
const QC: usize = FG;
const QI: usize = FG + 1;

/// What the monitor holds the block to.
#[derive(Clone, Copy, Debug)]
pub struct Policy {
    pub fg_slots: usize,
    pub cis_slots: usize,
    pub preempt_cis: bool,
    pub tile_end_flushes: bool,
    /// Deliberate reference bugs, to show that the monitor catches a policy that differs.
    pub ties_to_highest: bool,
}

impl Policy {
    /// The chapter's policy, `pm_pg_queues`: every queue drained until empty, tile ends leave
    /// the queues alone.
    pub const CHAPTER: Policy = Policy {
        fg_slots: 128,
        cis_slots: 32,
        preempt_cis: false,
        tile_end_flushes: false,
        ties_to_highest: false,
    };
    /// The policy before issue 10, `pm_pg_queues_legacy`: caustic/IS pre-emption and a flush at
    /// every tile end.
    pub const LEGACY: Policy = Policy {
        preempt_cis: true,
        tile_end_flushes: true,
        ..Policy::CHAPTER
    };
}

/// The queue a hit point goes to: cells of 4096 steps per axis, `c = y >> 12`, queue
/// `(cx + 3 cy + 9 cz) mod 17`.
pub fn hash(y: [u16; 3]) -> usize {
    let c = y.map(|v| usize::from(v >> 12));
    (c[0] + 3 * c[1] + 9 * c[2]) % FG
}

/// The policy's pick from the fills `f` (17 hash queues, caustic, IS/Ravg), and whether hash
/// queues tied for it: the fullest hash queue, ties to the lowest index; else the fuller of
/// caustic and IS/Ravg, ties to caustic; `None` when all are empty.
pub fn pick(f: &[usize], ties_to_highest: bool) -> (Option<usize>, bool) {
    let best = *f[..FG].iter().max().unwrap();
    if best > 0 {
        let tied: Vec<usize> = (0..FG).filter(|&i| f[i] == best).collect();
        let q = if ties_to_highest {
            *tied.last().unwrap()
        } else {
            tied[0]
        };
        return (Some(q), tied.len() > 1);
    }
    match f.get(QC..=QI) {
        None | Some([0, 0]) => (None, false),
        Some([c, s]) if c >= s => (Some(QC), false),
        _ => (Some(QI), false),
    }
}

/// What the run covered.
#[derive(Clone, Debug, Default)]
pub struct Coverage {
    pub jobs: [u64; 3],
    /// Picks made while two or more hash queues tied for the most requests.
    pub tied_picks: u64,
    /// Switches from one queue to another.
    pub switches: u64,
    /// Caustic/IS queues left for a hash queue while they still held requests.
    pub preemptions: u64,
    /// Final-gather offers refused because their queue was full.
    pub full_refusals: u64,
    pub tile_ends: u64,
    pub max_fill: usize,
}

pub struct SelectorMonitor {
    pub policy: Policy,
    q: Vec<VecDeque<Vec<u32>>>,
    /// The queue of the previous job.
    last: Option<usize>,
    /// Fills at the start of the previous job's cycle.
    at_last: Vec<usize>,
    /// Fills at the start of each cycle since the previous job (through the current one).
    window: Vec<Vec<usize>>,
    /// The cycle a tile-end marker was first offered, while it is pending.
    te_since: Option<u64>,
    /// Final gathers entered and served so far, and those entered before the pending marker.
    fg_serial_in: u64,
    fg_serial_out: u64,
    te_serial: u64,
    h: H,
    y_off: usize,
    pub cov: Coverage,
    pub errors: Vec<String>,
}

struct H {
    rst: PortHandle,
    reorder: PortHandle,
    fg_v: PortHandle,
    fg_r: PortHandle,
    fg: PortHandle,
    rq_v: PortHandle,
    rq_r: PortHandle,
    rq: PortHandle,
    te_v: PortHandle,
    te_r: PortHandle,
    job_v: PortHandle,
    job_r: PortHandle,
    job_k: PortHandle,
    job: PortHandle,
}

fn masked(w: &[u32], width: usize) -> Vec<u32> {
    let mut v: Vec<u32> = w.to_vec();
    for (k, x) in v.iter_mut().enumerate() {
        let lo = k * 32;
        if lo >= width {
            *x = 0;
        } else if width - lo < 32 {
            *x &= (1u32 << (width - lo)) - 1;
        }
    }
    v
}

impl SelectorMonitor {
    pub fn new(ports: &PortMap, policy: Policy) -> Self {
        let g = |s: &str| ports.handle(s);
        let p = Params::HARDWARE;
        let hit = catalog::find(&p, "rc_fg_hit").expect("rc_fg_hit in the catalogue");
        SelectorMonitor {
            policy,
            q: vec![VecDeque::new(); FG + 2],
            last: None,
            at_last: vec![0; FG + 2],
            window: Vec::new(),
            te_since: None,
            fg_serial_in: 0,
            fg_serial_out: 0,
            te_serial: 0,
            h: H {
                rst: g("rst_ni"),
                reorder: g("cfg_reorder_i"),
                fg_v: g("fg_valid_i"),
                fg_r: g("fg_ready_o"),
                fg: g("fg_i"),
                rq_v: g("req_valid_i"),
                rq_r: g("req_ready_o"),
                rq: g("req_i"),
                te_v: g("tile_end_valid_i"),
                te_r: g("tile_end_ready_o"),
                job_v: g("job_valid_o"),
                job_r: g("job_ready_i"),
                job_k: g("job_kind_o"),
                job: g("job_bits_o"),
            },
            y_off: hit.field("y").expect("rc_fg_hit.y").offset,
            cov: Coverage::default(),
            errors: Vec::new(),
        }
    }

    fn err(&mut self, e: String) {
        if self.errors.len() < 20 {
            self.errors.push(e);
        }
    }

    fn fills(&self) -> Vec<usize> {
        self.q.iter().map(VecDeque::len).collect()
    }

    fn pick(&self, f: &[usize]) -> (Option<usize>, bool) {
        pick(f, self.policy.ties_to_highest)
    }

    fn fg_queue(&self, reorder: bool, w: &[u32]) -> usize {
        if !reorder {
            return 0;
        }
        let y = [0, 1, 2].map(|k| get_bits(w, self.y_off + 16 * k, 16) as u16);
        hash(y)
    }

    /// One cycle's inputs and outputs.
    pub fn observe(&mut self, cycle: u64, inp: &[u32], out: &[u32]) {
        let h = &self.h;
        if h.rst.get(inp) == 0 {
            self.q.iter_mut().for_each(VecDeque::clear);
            self.last = None;
            self.at_last = vec![0; FG + 2];
            self.window.clear();
            self.te_since = None;
            (self.fg_serial_in, self.fg_serial_out, self.te_serial) = (0, 0, 0);
            return;
        }
        let reorder = h.reorder.get(inp) != 0;
        let f = self.fills();
        self.cov.max_fill = self.cov.max_fill.max(*f[..FG].iter().max().unwrap());
        self.window.push(f.clone());
        let (fg_v, fg_r) = (h.fg_v.get(inp) != 0, h.fg_r.get(out) != 0);
        let (rq_v, rq_r) = (h.rq_v.get(inp) != 0, h.rq_r.get(out) != 0);
        let (te_v, te_r) = (h.te_v.get(inp) != 0, h.te_r.get(out) != 0);
        let job_hs = h.job_v.get(out) != 0 && h.job_r.get(inp) != 0;
        let fg_w = masked(h.fg.words(inp), 202);
        let rq_w = masked(h.rq.words(inp), 218);
        let kind = h.job_k.get(out);
        let job_w = h.job.words(out).to_vec();
        // A flush is in progress from the cycle after the marker is first offered.
        let flushing = self.policy.tile_end_flushes && self.te_since.is_some_and(|s| s < cycle);

        // Tile end.
        if te_v && self.te_since.is_none() {
            self.te_since = Some(cycle);
            self.te_serial = self.fg_serial_in;
        }
        let hash_empty = f[..FG].iter().all(|&n| n == 0);
        if te_v && !self.policy.tile_end_flushes && !te_r {
            self.err(format!(
                "cycle {cycle}: tile end refused, the policy accepts it at once"
            ));
        }
        if te_v && self.policy.tile_end_flushes {
            let want = flushing && hash_empty;
            if te_r != want {
                self.err(format!(
                    "cycle {cycle}: tile_end_ready {te_r}, the policy says {want} (flushing \
                     {flushing}, hash queues empty {hash_empty})"
                ));
            }
        }
        if te_v && te_r {
            if self.policy.tile_end_flushes && self.fg_serial_out < self.te_serial {
                self.err(format!(
                    "cycle {cycle}: tile end accepted with {} of its final gathers unserved",
                    self.te_serial - self.fg_serial_out
                ));
            }
            self.te_since = None;
            self.cov.tile_ends += 1;
        }

        // The job.
        if job_hs {
            self.check_job(cycle, reorder, kind, &job_w, &f);
            self.at_last = f.clone();
            self.window.clear();
        }

        // Entries (after the pop: a word pushed now can leave next cycle at the earliest).
        if fg_v {
            let t = self.fg_queue(reorder, &fg_w);
            let room = f[t] < self.policy.fg_slots;
            let want = room && !flushing;
            if fg_r != want {
                self.err(format!(
                    "cycle {cycle}: fg_ready {fg_r} into queue {t} holding {}, the policy says \
                     {want} (flushing {flushing})",
                    f[t]
                ));
            }
            if !room && !fg_r {
                self.cov.full_refusals += 1;
            }
            if fg_r {
                self.q[t].push_back(fg_w);
                self.fg_serial_in += 1;
            }
        }
        if rq_v {
            let t = if rq_w[0] >> 1 & 1 == 1 { QI } else { QC };
            let want = f[t] < self.policy.cis_slots;
            if rq_r != want {
                self.err(format!(
                    "cycle {cycle}: req_ready {rq_r} into queue {t} holding {}, the policy says \
                     {want}",
                    f[t]
                ));
            }
            if rq_r {
                self.q[t].push_back(rq_w);
            }
        }
    }

    fn check_job(&mut self, cycle: u64, reorder: bool, kind: u64, w: &[u32], now: &[usize]) {
        let q = match kind {
            0 => self.fg_queue(reorder, w),
            1 => QC,
            2 => QI,
            k => {
                self.err(format!("cycle {cycle}: job kind {k}"));
                return;
            }
        };
        self.cov.jobs[kind as usize] += 1;
        // The legal queues.
        let p = self.last;
        let preempt = self.policy.preempt_cis
            && p.is_some_and(|p| p >= FG)
            && self.at_last[..FG].iter().any(|&n| n > 0);
        let mut legal = Vec::new();
        let mut tied = false;
        if preempt {
            let (pk, t) = self.pick(&self.at_last);
            legal.extend(pk);
            tied |= t;
        }
        let mut kept = !preempt && p.is_some();
        // Free once its queue was seen empty; still free after a pick that found every queue
        // empty (nothing is selected then, whatever arrives later).
        let mut idle = false;
        for s in &self.window {
            let free = idle
                || match p {
                    None => true,
                    Some(p) => s[p] == 0,
                };
            if free {
                kept = false;
                let (pk, t) = self.pick(s);
                idle = pk.is_none();
                legal.extend(pk);
                tied |= t;
            }
        }
        if kept {
            legal.push(p.unwrap());
        }
        if !legal.contains(&q) {
            legal.sort_unstable();
            legal.dedup();
            let first = self.window.first().cloned().unwrap_or_default();
            self.err(format!(
                "cycle {cycle}: served queue {q} (kind {kind}); previous queue {p:?}; the policy \
                 allows {legal:?}; fills at the previous job {:?}, since then {first:?} .. {now:?}",
                self.at_last
            ));
        }
        if Some(q) != p {
            self.cov.switches += 1;
            if tied && legal.first() == Some(&q) {
                self.cov.tied_picks += 1;
            }
            if preempt && self.at_last[p.unwrap()] > 1 {
                self.cov.preemptions += 1;
            }
        }
        // The head of its queue.
        match self.q[q].pop_front() {
            None => self.err(format!("cycle {cycle}: served queue {q}, which is empty")),
            Some(head) => {
                if head != w {
                    self.err(format!(
                        "cycle {cycle}: queue {q} served {w:08x?}, its head is {head:08x?}"
                    ));
                }
            }
        }
        if q < FG {
            self.fg_serial_out += 1;
        }
        self.last = Some(q);
    }
}
