//! The photon gatherer's queue policy, untimed (seed section 7.3.4, Figure 7.3): the 17 hashed
//! final-gather queues, the caustic and the IS/Ravg queue, and the selector, as plain queues of
//! request ids ([`HashedQueues`]). It is the policy's reference, written from the chapter's
//! sentences and not from the RTL, and serves two users:
//!
//! - event by event: `testbench/tests/pg_queues.rs` tells it each cycle's handshakes of the
//!   cycle model `crate::hw::pg_queues::PgQueues` (`rtl/pm_pg_queues.sv`) and checks every job
//!   the model offers against [`HashedQueues::serve`], request by request;
//! - lazily: the bandwidth study (`crate::bandwidth::order`) pushes a frame's final gathers and
//!   serves only when a push finds its queue full ([`HashedQueues::push`]), the largest
//!   reordering window the queues allow.
//!
//! docs/gatherer.md ("Selector") and docs/bandwidth.md ("Hashed queues") state the rules.

use crate::params::{CIS_QUEUE_SLOTS, FG_QUEUES};
use serde::Serialize;
use std::collections::VecDeque;

/// Index of the caustic queue (after the hashed ones).
pub const CAUSTIC_QUEUE: usize = FG_QUEUES;
/// Index of the importance-sampling/Ravg queue.
pub const IS_RAVG_QUEUE: usize = FG_QUEUES + 1;

/// The selector and tile-end policy (the RTL parameters `CisPreempt`, `TileFlush`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize)]
pub struct QueuePolicy {
    /// Re-select after every caustic or IS/Ravg job while a hash queue holds a request (the
    /// block's policy before issue 10; the chapter drains every selected queue until empty).
    pub cis_preempt: bool,
    /// A tile-end marker closes the final-gather input until every hash queue is empty (before
    /// issue 10); the chapter keeps two tiles in flight, so the marker does nothing.
    pub tile_flush: bool,
}

impl QueuePolicy {
    /// The chapter's: drain until empty, final gathers first at each selection, tile ends
    /// leave the queues alone (`pm_pg_queues`).
    pub const CHAPTER: QueuePolicy = QueuePolicy {
        cis_preempt: false,
        tile_flush: false,
    };
    /// The policy before issue 10, kept for comparison (`pm_pg_queues_legacy`).
    pub const LEGACY: QueuePolicy = QueuePolicy {
        cis_preempt: true,
        tile_flush: true,
    };
}

/// What the queues did.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize)]
pub struct QueueStats {
    /// Requests pushed.
    pub requests: u64,
    /// Times the selector chose a queue to drain.
    pub selections: u64,
    /// Selections at which two or more queues shared the largest fill (the tie-break decided).
    pub tied_selections: u64,
    /// Arrivals that found their queue full (refused, or in the lazy use, served first).
    pub full_arrivals: u64,
    /// Largest number of requests held in all queues at once.
    pub max_held: u64,
}

/// The queues and the selector, untimed. Request ids are opaque.
///
/// The policy (seed section 7.3.4):
/// 1. a final gather goes to the tail of its hash queue, a caustic or IS/Ravg request to the
///    tail of its own queue; a full queue takes nothing;
/// 2. "a single queue is drained until empty before another queue is selected": a served
///    request is always the head of the selected queue;
/// 3. "when there are no more entries in the currently selected queue, the sizes of all queues
///    are compared and the one that has the most requests is selected", where "the queues
///    holding final gather requests are given priority ... regardless of how full the queues
///    are": the fullest hash queue (ties to the lowest index), and only when every hash queue
///    is empty the fuller of caustic and IS/Ravg (ties to caustic).
///
/// Time enters only through the order of calls: [`HashedQueues::settle`] is the selector's
/// step after each batch of events (in the event use, once per cycle after that cycle's
/// handshakes): a selected queue that is empty, or no selection, is replaced by a new pick from
/// the fills at that moment. A pick takes the selector one cycle to register in the RTL, so a
/// queue selected by `settle` is offered one step later ([`HashedQueues::offers`]).
#[derive(Clone, Debug)]
pub struct HashedQueues {
    policy: QueuePolicy,
    fg_slots: usize,
    cis_slots: usize,
    queues: Vec<VecDeque<usize>>,
    selected: Option<usize>,
    /// `selected` was chosen by the last `settle` (not yet offered).
    fresh: bool,
    held: usize,
    served: Vec<usize>,
    stats: QueueStats,
}

impl HashedQueues {
    /// The chapter's policy with `slots` (at least 1) slots per hash queue and
    /// `CIS_QUEUE_SLOTS` per caustic and IS/Ravg queue.
    pub fn new(slots: usize) -> Self {
        Self::with_policy(slots, CIS_QUEUE_SLOTS, QueuePolicy::CHAPTER)
    }

    /// Queues of the given sizes (at least 1) under `policy`.
    pub fn with_policy(fg_slots: usize, cis_slots: usize, policy: QueuePolicy) -> Self {
        HashedQueues {
            policy,
            fg_slots: fg_slots.max(1),
            cis_slots: cis_slots.max(1),
            queues: vec![VecDeque::new(); FG_QUEUES + 2],
            selected: None,
            fresh: false,
            held: 0,
            served: Vec::new(),
            stats: QueueStats::default(),
        }
    }

    pub fn policy(&self) -> QueuePolicy {
        self.policy
    }

    fn slots(&self, queue: usize) -> usize {
        if queue < FG_QUEUES {
            self.fg_slots
        } else {
            self.cis_slots
        }
    }

    /// Requests held in queue `queue`.
    pub fn len(&self, queue: usize) -> usize {
        self.queues[queue].len()
    }

    /// The head of queue `queue` (the next request it serves).
    pub fn front(&self, queue: usize) -> Option<usize> {
        self.queues[queue].front().copied()
    }

    /// Queue `queue` can take a request.
    pub fn has_room(&self, queue: usize) -> bool {
        self.queues[queue].len() < self.slots(queue)
    }

    /// Some hash queue holds a request.
    pub fn fg_held(&self) -> bool {
        self.queues[..FG_QUEUES].iter().any(|q| !q.is_empty())
    }

    /// Append `request` to queue `queue` if it has room; false (and nothing changes but the
    /// `full_arrivals` count) if it is full.
    pub fn try_push(&mut self, request: usize, queue: usize) -> bool {
        if !self.has_room(queue) {
            self.stats.full_arrivals += 1;
            return false;
        }
        self.queues[queue].push_back(request);
        self.held += 1;
        self.stats.requests += 1;
        self.stats.max_held = self.stats.max_held.max(self.held as u64);
        true
    }

    /// The queue a selection made now would choose (rule 3), without making it.
    pub fn pick(&self) -> Option<usize> {
        let mut best: Option<usize> = None;
        for q in 0..FG_QUEUES {
            let n = self.queues[q].len();
            if n > 0 && best.is_none_or(|b| n > self.queues[b].len()) {
                best = Some(q);
            }
        }
        if best.is_some() {
            return best;
        }
        let (c, s) = (
            self.queues[CAUSTIC_QUEUE].len(),
            self.queues[IS_RAVG_QUEUE].len(),
        );
        if c > 0 && c >= s {
            Some(CAUSTIC_QUEUE)
        } else if s > 0 {
            Some(IS_RAVG_QUEUE)
        } else {
            None
        }
    }

    fn select_now(&mut self) {
        self.selected = self.pick();
        if let Some(q) = self.selected {
            self.stats.selections += 1;
            let n = self.queues[q].len();
            let range = if q < FG_QUEUES {
                0..FG_QUEUES
            } else {
                CAUSTIC_QUEUE..IS_RAVG_QUEUE + 1
            };
            if self.queues[range].iter().filter(|x| x.len() == n).count() > 1 {
                self.stats.tied_selections += 1;
            }
        }
    }

    /// The selector's step after a batch of events: if nothing is selected or the selected
    /// queue is empty, select anew from the current fills (rule 3).
    pub fn settle(&mut self) {
        match self.selected {
            Some(q) if !self.queues[q].is_empty() => self.fresh = false,
            _ => {
                self.select_now();
                self.fresh = self.selected.is_some();
            }
        }
    }

    /// The selected queue, if any.
    pub fn selected(&self) -> Option<usize> {
        self.selected
    }

    /// A job is on offer after the last `settle`: a non-empty queue is selected and was not
    /// selected by that very step.
    pub fn offers(&self) -> bool {
        !self.fresh && self.selected.is_some_and(|q| !self.queues[q].is_empty())
    }

    /// A processor takes a job: the head of the selected queue (rule 2), as `(queue, id)`;
    /// `None` if the selected queue is empty or nothing is selected. With
    /// [`QueuePolicy::cis_preempt`], a caustic or IS/Ravg job hands the selection straight to
    /// the fullest hash queue if one holds a request.
    pub fn serve(&mut self) -> Option<(usize, usize)> {
        let q = self.selected?;
        let r = self.queues[q].pop_front()?;
        self.held -= 1;
        self.served.push(r);
        if self.policy.cis_preempt && q >= FG_QUEUES && self.fg_held() {
            self.select_now();
        }
        Some((q, r))
    }

    /// Lazy use: settle, serve one request, settle. False if every queue is empty.
    fn serve_next(&mut self) -> bool {
        self.settle();
        let ok = self.serve().is_some();
        self.settle();
        ok
    }

    /// Lazy use: push final gather `request` into hash queue `queue` (mod `FG_QUEUES`); if the
    /// queue is full, serve first, one request at a time, until it has room (a fast producer
    /// blocked on a full queue while the processors take one job at a time).
    pub fn push(&mut self, request: usize, queue: usize) {
        let queue = queue % FG_QUEUES;
        if !self.has_room(queue) {
            self.stats.full_arrivals += 1;
            while !self.has_room(queue) {
                self.serve_next();
            }
        }
        self.queues[queue].push_back(request);
        self.held += 1;
        self.stats.requests += 1;
        self.stats.max_held = self.stats.max_held.max(self.held as u64);
        self.settle();
    }

    /// Lazy use: a tile ends. With [`QueuePolicy::tile_flush`] every hash queue is served
    /// until empty; under the chapter's policy nothing happens.
    pub fn tile_end(&mut self) {
        if self.policy.tile_flush {
            while self.fg_held() {
                self.serve_next();
            }
        }
    }

    /// Lazy use: serve everything held.
    pub fn drain_all(&mut self) {
        while self.serve_next() {}
    }

    /// Requests held now.
    pub fn held(&self) -> usize {
        self.held
    }

    /// The served requests so far, in service order.
    pub fn served(&self) -> &[usize] {
        &self.served
    }

    pub fn stats(&self) -> QueueStats {
        self.stats
    }

    /// Lazy use: drain everything; the served order and the statistics.
    pub fn finish(mut self) -> (Vec<usize>, QueueStats) {
        self.drain_all();
        (self.served, self.stats)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn lazy_queues_serve_one_at_a_time_from_the_selected_queue() {
        let mut h = HashedQueues::new(2);
        h.push(10, 3);
        // Queue 3 was selected when 10 arrived (the only non-empty queue).
        assert_eq!(h.selected(), Some(3));
        h.push(11, 5);
        h.push(12, 5);
        h.push(13, 3);
        assert!(h.served().is_empty());
        // Queue 5 is full: the selected queue 3 is served one request at a time until it is
        // empty, then 5 (the fullest) is selected and serves one, which makes room.
        h.push(14, 5);
        assert_eq!(h.served(), &[10, 13, 11]);
        assert_eq!(h.selected(), Some(5));
        h.push(15, 1);
        let (served, s) = h.finish();
        // 5 is drained until empty (12, 14) before 1 is selected.
        assert_eq!(served, vec![10, 13, 11, 12, 14, 15]);
        assert_eq!(s.requests, 6);
        assert_eq!(s.full_arrivals, 1);
        assert_eq!(s.max_held, 4);
        assert_eq!(s.selections, 3);
    }

    #[test]
    fn final_gathers_first_and_caustic_wins_ties() {
        let mut h = HashedQueues::new(4);
        for r in 0..3 {
            assert!(h.try_push(r, IS_RAVG_QUEUE));
        }
        assert!(h.try_push(3, CAUSTIC_QUEUE));
        assert!(h.try_push(4, 7));
        assert_eq!(h.pick(), Some(7));
        h.settle();
        assert!(!h.offers(), "a fresh selection is offered one step later");
        h.settle();
        assert!(h.offers());
        assert_eq!(h.serve(), Some((7, 4)));
        h.settle();
        assert_eq!(h.selected(), Some(IS_RAVG_QUEUE));
        // Drained until empty even when a final gather arrives (the chapter's policy).
        assert!(h.try_push(5, 2));
        h.settle();
        for r in 0..3 {
            assert_eq!(h.serve(), Some((IS_RAVG_QUEUE, r)));
            h.settle();
        }
        assert_eq!(h.selected(), Some(2));
        // Caustic and IS/Ravg tie at one: caustic.
        assert!(h.try_push(6, IS_RAVG_QUEUE));
        assert_eq!(h.serve(), Some((2, 5)));
        h.settle();
        assert_eq!(h.selected(), Some(CAUSTIC_QUEUE));
        assert_eq!(h.stats().tied_selections, 1);
    }

    #[test]
    fn legacy_policy_pre_empts_caustic_jobs_and_flushes_at_tile_ends() {
        let mut h = HashedQueues::with_policy(4, 4, QueuePolicy::LEGACY);
        for r in 0..3 {
            assert!(h.try_push(r, CAUSTIC_QUEUE));
        }
        h.settle();
        assert!(h.try_push(3, 9));
        assert_eq!(h.serve(), Some((CAUSTIC_QUEUE, 0)));
        assert_eq!(h.selected(), Some(9), "re-selected at the caustic job");
        h.settle();
        assert!(h.offers(), "a pre-emption costs no step");
        let mut l = HashedQueues::with_policy(4, 4, QueuePolicy::LEGACY);
        l.push(1, 0);
        l.push(2, 1);
        l.tile_end();
        assert_eq!(l.served(), &[1, 2]);
        let mut c = HashedQueues::new(4);
        c.push(1, 0);
        c.tile_end();
        assert!(c.served().is_empty());
    }
}
