//! Cycle model of `rtl/pm_fifo.sv`: a FIFO with valid/ready on both sides, no fall-through,
//! the head slot always visible on `data_o` (see the RTL's header for the timing rules). Parents
//! (`pm_selftest_top`, `pm_pg_queues`) instantiate it as an [`Instance`](crate::sim::Instance).
//! Stimulus `testbench/src/stim/fifo.rs`, test `testbench/tests/fifo.rs`.

use crate::sim::{CycleModel, PortMap, TraceSignal};

/// Width of `count_o` for `depth` slots (`$clog2(Depth + 1)`).
pub fn count_width(depth: usize) -> usize {
    (usize::BITS - depth.leading_zeros()) as usize
}

/// Width of the pointers (`$clog2(Depth)`, at least 1).
pub fn ptr_width(depth: usize) -> usize {
    if depth > 1 {
        (usize::BITS - (depth - 1).leading_zeros()) as usize
    } else {
        1
    }
}

crate::ports! {
    /// Ports of `pm_fifo` with `Width = width`, `Depth = depth`.
    pub struct FifoPorts(width: usize, depth: usize) {
        rst_ni: input(1),
        valid_i: input(1),
        ready_o: output(1),
        data_i: input(width).handshake("valid_i", Some("ready_o")),
        valid_o: output(1),
        ready_i: input(1),
        data_o: output(width).handshake("valid_o", Some("ready_i")),
        count_o: output(count_width(depth)),
    }
}

/// The FIFO's registers (`mem_q`, `wptr_q`, `rptr_q`, `count_q`).
#[derive(Clone, Debug)]
pub struct Fifo {
    /// The port handles (public so that parents and stimuli share them).
    pub p: FifoPorts,
    mem: Vec<u32>,
    words: usize,
    depth: usize,
    wptr: usize,
    rptr: usize,
    count: usize,
}

impl Fifo {
    /// The default parameters of `pm_fifo` (`Width = 32`, `Depth = 128`), as Verilated alone.
    pub const DEFAULT_WIDTH: usize = 32;
    pub const DEFAULT_DEPTH: usize = 128;

    /// A FIFO of `depth` slots of `width` bits; storage starts zeroed as in the RTL simulation.
    pub fn new(width: usize, depth: usize) -> Self {
        assert!(depth > 0, "a FIFO needs at least one slot");
        let words = width.div_ceil(32);
        Fifo {
            p: FifoPorts::new(width, depth),
            mem: vec![0; depth * words],
            words,
            depth,
            wptr: 0,
            rptr: 0,
            count: 0,
        }
    }

    /// `pm_fifo` with its default parameters.
    pub fn with_defaults() -> Self {
        Self::new(Self::DEFAULT_WIDTH, Self::DEFAULT_DEPTH)
    }

    pub fn depth(&self) -> usize {
        self.depth
    }

    /// Requests held (`count_q`).
    pub fn count(&self) -> usize {
        self.count
    }

    /// Asynchronous reset: pointers and count, not the storage.
    fn reset(&mut self) {
        self.wptr = 0;
        self.rptr = 0;
        self.count = 0;
    }

    /// Register values for waveforms and reports: (wptr, rptr, count).
    pub fn regs(&self) -> (usize, usize, usize) {
        (self.wptr, self.rptr, self.count)
    }
}

impl CycleModel for Fifo {
    fn top(&self) -> &str {
        "pm_fifo"
    }
    fn ports(&self) -> &PortMap {
        &self.p.map
    }
    #[inline]
    fn eval(&mut self, inp: &[u32], out: &mut [u32]) {
        if !self.p.rst_ni.bit(inp) {
            self.reset();
        }
        let p = &self.p;
        p.ready_o.set(out, (self.count != self.depth) as u64);
        p.valid_o.set(out, (self.count != 0) as u64);
        let w = self.words;
        p.data_o
            .words_mut(out)
            .copy_from_slice(&self.mem[self.rptr * w..(self.rptr + 1) * w]);
        p.count_o.set(out, self.count as u64);
    }
    /// The clock edge. The storage has no reset: while the reset is held the FIFO looks empty,
    /// so an offered word is still written to the slot the write pointer names (slot 0).
    #[inline]
    fn tick(&mut self, inp: &[u32]) {
        let in_reset = !self.p.rst_ni.bit(inp);
        if in_reset {
            self.reset();
        }
        let push = self.p.valid_i.bit(inp) && self.count != self.depth;
        let pop = !in_reset && self.p.ready_i.bit(inp) && self.count != 0;
        let last = self.depth - 1;
        if push {
            let w = self.words;
            self.mem[self.wptr * w..(self.wptr + 1) * w].copy_from_slice(self.p.data_i.words(inp));
        }
        if in_reset {
            return;
        }
        if push {
            self.wptr = if self.wptr == last { 0 } else { self.wptr + 1 };
        }
        if pop {
            self.rptr = if self.rptr == last { 0 } else { self.rptr + 1 };
        }
        match (push, pop) {
            (true, false) => self.count += 1,
            (false, true) => self.count -= 1,
            _ => {}
        }
    }
    fn trace_signals(&self) -> Vec<TraceSignal> {
        let pw = ptr_width(self.depth);
        let s = |p: &str, width| TraceSignal {
            path: p.to_string(),
            width,
        };
        vec![
            s("wptr_q", pw),
            s("rptr_q", pw),
            s("count_q", count_width(self.depth)),
        ]
    }
    fn trace_values(&self, values: &mut Vec<u64>) {
        values.clear();
        values.extend([self.wptr as u64, self.rptr as u64, self.count as u64]);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sim::Instance;

    /// One cycle: drive the inputs, evaluate, then clock.
    fn step(f: &mut Instance<Fifo>, valid: bool, data: &[u32], ready: bool) {
        let p = f.model.p.clone();
        p.rst_ni.set(&mut f.inp, 1);
        p.valid_i.set(&mut f.inp, valid as u64);
        p.data_i.words_mut(&mut f.inp).copy_from_slice(data);
        p.ready_i.set(&mut f.inp, ready as u64);
        f.eval();
        f.tick();
        f.eval();
    }

    #[test]
    fn widths_follow_the_rtl_localparams() {
        assert_eq!(count_width(128), 8);
        assert_eq!(count_width(2), 2);
        assert_eq!(count_width(1), 1);
        assert_eq!(ptr_width(128), 7);
        assert_eq!(ptr_width(3), 2);
        assert_eq!(ptr_width(1), 1);
    }

    #[test]
    fn no_fall_through_and_full_blocks_push() {
        let mut f = Instance::new(Fifo::new(32, 2));
        let p = f.model.p.clone();
        f.eval();
        assert!(!p.valid_o.bit(&f.out));
        step(&mut f, true, &[7], true);
        assert_eq!(p.data_o.get(&f.out), 7);
        assert!(p.valid_o.bit(&f.out));
        step(&mut f, true, &[8], false);
        assert!(!p.ready_o.bit(&f.out));
        // Full: the push is refused even though a pop happens in the same cycle.
        step(&mut f, true, &[9], true);
        assert_eq!(p.count_o.get(&f.out), 1);
        assert_eq!(p.data_o.get(&f.out), 8);
        step(&mut f, false, &[0], true);
        assert!(!p.valid_o.bit(&f.out));
    }

    #[test]
    fn wide_fifo_wraps_and_refuses_when_full() {
        let mut f = Instance::new(Fifo::new(70, 3));
        let p = f.model.p.clone();
        for i in 0..3u32 {
            step(&mut f, true, &[i, i + 10, 1], false);
        }
        assert!(!p.ready_o.bit(&f.out));
        step(&mut f, true, &[99, 99, 0], true);
        assert_eq!(p.count_o.get(&f.out), 2);
        assert_eq!(p.data_o.words(&f.out), &[1, 11, 1]);
        step(&mut f, true, &[3, 13, 0], true);
        step(&mut f, false, &[0; 3], true);
        assert_eq!(p.data_o.words(&f.out), &[3, 13, 0]);
        step(&mut f, false, &[0; 3], true);
        assert!(!p.valid_o.bit(&f.out));
    }
}
