//! The gatherer's hashed final-gather queues, untimed (seed section 7.3.4): the lazy
//! functional model the bandwidth study serves requests through ([`HashedQueues`]). The cycle
//! model of the RTL queues and selector is [`crate::hw::pg_queues`] (`rtl/pm_pg_queues.sv`);
//! docs/bandwidth.md, "Hashed queues", says how the two differ.

use crate::params::FG_QUEUES;
use serde::Serialize;
use std::collections::VecDeque;

/// What the hashed queues did.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize)]
pub struct QueueStats {
    /// Requests pushed (= served).
    pub requests: u64,
    /// Times the selector chose a queue to drain.
    pub selections: u64,
    /// Arrivals that found their queue full and made the selector serve first.
    pub full_arrivals: u64,
    /// Largest number of requests held in all queues at once.
    pub max_held: u64,
}

/// An untimed functional model of the gatherer's `FG_QUEUES` hashed final-gather queues of
/// `slots` slots each (docs/bandwidth.md, "Hashed queues"). Serving is lazy, the largest
/// reordering window the queues allow:
///
/// 1. a request goes to the tail of its queue ([`queue_of`] of its hit point `y`);
/// 2. if that queue is full, the selector serves first, until the queue has room: it drains the
///    selected queue until empty; when there is none (or it is empty), it selects the fullest
///    queue (ties to the lowest index) and drains that;
/// 3. at the end of a tile every queue is drained the same way (fullest first), so no request
///    waits across tiles.
///
/// The served order is the gather order.
#[derive(Clone, Debug)]
pub struct HashedQueues {
    slots: usize,
    queues: Vec<VecDeque<usize>>,
    selected: Option<usize>,
    held: usize,
    served: Vec<usize>,
    stats: QueueStats,
}

impl HashedQueues {
    /// `FG_QUEUES` empty queues of `slots` slots (at least 1).
    pub fn new(slots: usize) -> Self {
        HashedQueues {
            slots: slots.max(1),
            queues: vec![VecDeque::new(); FG_QUEUES],
            selected: None,
            held: 0,
            served: Vec::new(),
            stats: QueueStats::default(),
        }
    }

    /// Select the fullest queue (ties to the lowest index); `None` if all are empty.
    fn select(&mut self) -> Option<usize> {
        let (best, len) = self
            .queues
            .iter()
            .enumerate()
            .map(|(i, q)| (i, q.len()))
            .fold((0, 0), |b, c| if c.1 > b.1 { c } else { b });
        if len == 0 {
            self.selected = None;
            return None;
        }
        self.stats.selections += 1;
        self.selected = Some(best);
        Some(best)
    }

    /// Drain the selected queue (selecting one if needed) until empty. False if all are empty.
    fn serve(&mut self) -> bool {
        let q = match self.selected {
            Some(q) if !self.queues[q].is_empty() => q,
            _ => match self.select() {
                Some(q) => q,
                None => return false,
            },
        };
        while let Some(r) = self.queues[q].pop_front() {
            self.served.push(r);
            self.held -= 1;
        }
        true
    }

    /// Push request `request` (an opaque id) into queue `queue` (`< FG_QUEUES`).
    pub fn push(&mut self, request: usize, queue: usize) {
        let queue = queue % FG_QUEUES;
        if self.queues[queue].len() >= self.slots {
            self.stats.full_arrivals += 1;
            while self.queues[queue].len() >= self.slots {
                self.serve();
            }
        }
        self.queues[queue].push_back(request);
        self.held += 1;
        self.stats.requests += 1;
        self.stats.max_held = self.stats.max_held.max(self.held as u64);
    }

    /// End of a tile: drain every queue.
    pub fn drain_all(&mut self) {
        while self.serve() {}
        self.selected = None;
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

    /// The served order and the statistics.
    pub fn finish(mut self) -> (Vec<usize>, QueueStats) {
        self.drain_all();
        (self.served, self.stats)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn lazy_queues_drain_the_selected_queue_then_the_fullest() {
        let mut h = HashedQueues::new(2);
        h.push(10, 3);
        h.push(11, 5);
        h.push(12, 5);
        h.push(13, 3);
        assert!(h.served().is_empty());
        // Queue 5 is full: the fullest (3 and 5 tie at 2: lowest index 3) is drained first,
        // which leaves 5 full; then 5 is drained.
        h.push(14, 5);
        assert_eq!(h.served(), &[10, 13, 11, 12]);
        assert_eq!(h.held(), 1);
        h.push(15, 1);
        let (served, s) = h.finish();
        assert_eq!(served, vec![10, 13, 11, 12, 14, 15]);
        assert_eq!(s.requests, 6);
        assert_eq!(s.full_arrivals, 1);
        assert_eq!(s.max_held, 4);
        // Selections: 3, 5; at the end 5 is still selected (holding 14), then 1.
        assert_eq!(s.selections, 3);
    }
}
