//! Cycle model of `rtl/pm_rr_arbiter.sv`: round robin from a priority pointer, with lock-in of
//! an unacknowledged grant (see the RTL's header).

/// The arbiter's registers.
#[derive(Clone, Debug)]
pub struct RrArbiter {
    n: usize,
    ptr: usize,
    lock: bool,
    lock_idx: usize,
}

impl RrArbiter {
    pub fn new(n: usize) -> Self {
        assert!((1..=32).contains(&n));
        RrArbiter {
            n,
            ptr: 0,
            lock: false,
            lock_idx: 0,
        }
    }

    pub fn reset(&mut self) {
        self.ptr = 0;
        self.lock = false;
        self.lock_idx = 0;
    }

    /// The winner among the requesters in bit mask `req` (`valid_o`, `idx_o`).
    #[inline]
    pub fn grant(&self, req: u32) -> Option<usize> {
        if self.lock && req >> self.lock_idx & 1 == 1 {
            return Some(self.lock_idx);
        }
        (0..self.n)
            .map(|k| (self.ptr + k) % self.n)
            .find(|&j| req >> j & 1 == 1)
    }

    /// The clock edge: `ack` says the winner's transfer completed.
    #[inline]
    pub fn tick(&mut self, req: u32, ack: bool) {
        let g = self.grant(req);
        self.lock = false;
        if let Some(i) = g {
            if ack {
                self.ptr = if i == self.n - 1 { 0 } else { i + 1 };
            } else {
                self.lock = true;
                self.lock_idx = i;
            }
        }
    }

    /// (ptr, lock, lock_idx), for waveforms and stuck-state reports.
    pub fn regs(&self) -> (usize, bool, usize) {
        (self.ptr, self.lock, self.lock_idx)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rotates_and_locks() {
        let mut a = RrArbiter::new(4);
        assert_eq!(a.grant(0b1010), Some(1));
        a.tick(0b1010, true);
        assert_eq!(a.grant(0b1011), Some(3));
        // Not acknowledged: a new, higher-priority requester does not steal the grant.
        a.tick(0b1011, false);
        assert_eq!(a.grant(0b1111), Some(3));
        a.tick(0b1111, true);
        assert_eq!(a.grant(0b1111), Some(0));
        assert_eq!(a.grant(0), None);
    }
}
