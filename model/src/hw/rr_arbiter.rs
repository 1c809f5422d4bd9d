//! Cycle model of `rtl/pm_rr_arbiter.sv`: round robin from a priority pointer, with lock-in of
//! an unacknowledged grant (see the RTL's header). Parents (`pm_pg_cache`,
//! `pm_photon_gatherer`) instantiate it as an [`Instance`](crate::sim::Instance); `gnt_o`,
//! `valid_o` and `idx_o` are combinational in `req_i`, `ack_i` only moves the registers.
//! Stimulus `testbench/src/stim/rr_arbiter.rs`, test `testbench/tests/rr_arbiter.rs`.

use crate::sim::{CycleModel, Instance, PortMap, TraceSignal};

/// Round robin by masks: the lowest set bit of `mask` at or after `ptr`, else the lowest set
/// bit, `None` if `mask` is empty. The search of `pm_rr_arbiter` and of the processor's
/// `rr_pick` (a scan with a modulo per candidate was a hot spot of the models, run several
/// times per gatherer cycle). `ptr < 64`.
#[inline]
pub fn rr_first(mask: u64, ptr: usize) -> Option<usize> {
    let at_or_after = mask & (u64::MAX << ptr);
    let pick = if at_or_after != 0 { at_or_after } else { mask };
    (pick != 0).then(|| pick.trailing_zeros() as usize)
}

/// Width of `idx_o` for `n` requesters.
pub fn idx_width(n: usize) -> usize {
    super::fifo::ptr_width(n)
}

crate::ports! {
    /// Ports of `pm_rr_arbiter` with `N = n`.
    pub struct RrArbiterPorts(n: usize) {
        rst_ni: input(1),
        req_i: input(n),
        ack_i: input(1),
        gnt_o: output(n),
        valid_o: output(1),
        idx_o: output(idx_width(n)),
    }
}

/// The arbiter's registers (`ptr_q`, `lock_q`, `lock_idx_q`).
#[derive(Clone, Debug)]
pub struct RrArbiter {
    pub p: RrArbiterPorts,
    n: usize,
    ptr: usize,
    lock: bool,
    lock_idx: usize,
}

impl RrArbiter {
    /// The default parameter of `pm_rr_arbiter` (`N = 4`), as Verilated alone.
    pub const DEFAULT_N: usize = 4;

    pub fn new(n: usize) -> Self {
        assert!((1..=32).contains(&n));
        RrArbiter {
            p: RrArbiterPorts::new(n),
            n,
            ptr: 0,
            lock: false,
            lock_idx: 0,
        }
    }

    fn reset(&mut self) {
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
        // Bits above `n` are not requesters; `ptr < n` always.
        rr_first(u64::from(req & (u32::MAX >> (32 - self.n))), self.ptr)
    }

    /// (ptr, lock, lock_idx), for waveforms and stuck-state reports.
    pub fn regs(&self) -> (usize, bool, usize) {
        (self.ptr, self.lock, self.lock_idx)
    }
}

/// A parent's view of its arbiter instance: `gnt_o`/`valid_o`/`idx_o` are combinational in
/// `req_i`, so a parent's output functions (which take `&self`) ask the arbiter's output
/// function [`RrArbiter::grant`]; its registers move only through its ports.
impl Instance<RrArbiter> {
    /// The winner for requests `req` (as `valid_o`/`idx_o` would show).
    #[inline]
    pub fn grant(&self, req: u32) -> Option<usize> {
        self.model.grant(req)
    }
    /// Assert and release the asynchronous reset.
    pub fn reset(&mut self) {
        let p = &self.model.p;
        p.rst_ni.set(&mut self.inp, 0);
        self.eval();
        self.model.p.rst_ni.set(&mut self.inp, 1);
    }
    /// The clock edge with `req_i = req` and `ack_i = ack`.
    #[inline]
    pub fn clock(&mut self, req: u32, ack: bool) {
        let p = &self.model.p;
        p.rst_ni.set(&mut self.inp, 1);
        p.req_i.set(&mut self.inp, req as u64);
        p.ack_i.set(&mut self.inp, ack as u64);
        self.tick();
    }
}

impl CycleModel for RrArbiter {
    fn top(&self) -> &str {
        "pm_rr_arbiter"
    }
    fn ports(&self) -> &PortMap {
        &self.p.map
    }
    #[inline]
    fn eval(&mut self, inp: &[u32], out: &mut [u32]) {
        if !self.p.rst_ni.bit(inp) {
            self.reset();
        }
        let g = self.grant(self.p.req_i.get(inp) as u32);
        self.p.gnt_o.set(out, g.map_or(0, |i| 1u64 << i));
        self.p.valid_o.set(out, g.is_some() as u64);
        self.p.idx_o.set(out, g.unwrap_or(0) as u64);
    }
    /// The clock edge: `ack_i` says the winner's transfer completed.
    #[inline]
    fn tick(&mut self, inp: &[u32]) {
        if !self.p.rst_ni.bit(inp) {
            self.reset();
            return;
        }
        let g = self.grant(self.p.req_i.get(inp) as u32);
        let ack = self.p.ack_i.bit(inp);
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
    fn trace_signals(&self) -> Vec<TraceSignal> {
        let w = idx_width(self.n);
        let s = |p: &str, width| TraceSignal {
            path: p.to_string(),
            width,
        };
        vec![s("ptr_q", w), s("lock_q", 1), s("lock_idx_q", w)]
    }
    fn trace_values(&self, values: &mut Vec<u64>) {
        values.clear();
        values.extend([self.ptr as u64, self.lock as u64, self.lock_idx as u64]);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// One cycle with requests `req` and acknowledge `ack`; the grant before the edge.
    fn step(a: &mut Instance<RrArbiter>, req: u32, ack: bool) -> Option<usize> {
        let p = a.model.p.clone();
        p.rst_ni.set(&mut a.inp, 1);
        p.req_i.set(&mut a.inp, req as u64);
        p.ack_i.set(&mut a.inp, ack as u64);
        a.eval();
        let g = p.valid_o.bit(&a.out).then(|| p.idx_o.get(&a.out) as usize);
        assert_eq!(p.gnt_o.get(&a.out), g.map_or(0, |i| 1 << i));
        a.tick();
        g
    }

    #[test]
    fn rotates_and_locks() {
        let mut a = Instance::new(RrArbiter::new(4));
        assert_eq!(step(&mut a, 0b1010, true), Some(1));
        assert_eq!(step(&mut a, 0b1011, false), Some(3));
        // Not acknowledged: a new, higher-priority requester does not steal the grant.
        assert_eq!(step(&mut a, 0b1111, true), Some(3));
        assert_eq!(step(&mut a, 0b1111, false), Some(0));
        assert_eq!(step(&mut a, 0, false), None);
    }

    /// The mask search grants what the round-robin scan from `ptr` grants, for every width,
    /// pointer and a spread of request sets (bits above `n` ignored).
    #[test]
    fn grant_matches_the_scan() {
        let scan = |req: u32, ptr: usize, n: usize| {
            (0..n).map(|k| (ptr + k) % n).find(|&j| req >> j & 1 == 1)
        };
        let mut x = 0x2545_f491u32;
        for n in 1..=32usize {
            let mut reqs = vec![0, u32::MAX];
            reqs.extend((0..32).map(|b| 1u32 << b));
            for _ in 0..64 {
                x ^= x << 13;
                x ^= x >> 17;
                x ^= x << 5;
                reqs.push(x);
            }
            for ptr in 0..n {
                let a = RrArbiter {
                    ptr,
                    ..RrArbiter::new(n)
                };
                for &r in &reqs {
                    assert_eq!(a.grant(r), scan(r, ptr, n), "n {n} ptr {ptr} req {r:#x}");
                }
            }
        }
    }
}
