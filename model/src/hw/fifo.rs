//! Cycle model of `rtl/pm_fifo.sv`: a FIFO with valid/ready on both sides, no fall-through,
//! the head slot always visible on `data_o` (see the RTL's header for the timing rules).

/// The FIFO's registers. Words are up to 64 bits; wider payloads use [`WideFifo`].
#[derive(Clone, Debug)]
pub struct Fifo {
    mem: Vec<u64>,
    wptr: usize,
    rptr: usize,
    count: usize,
}

/// Combinational outputs of the FIFO.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct FifoOut {
    pub ready: bool,
    pub valid: bool,
    pub data: u64,
    pub count: usize,
}

impl Fifo {
    /// A FIFO of `depth` slots; storage starts zeroed as in the RTL simulation.
    pub fn new(depth: usize) -> Self {
        assert!(depth > 0, "a FIFO needs at least one slot");
        Fifo {
            mem: vec![0; depth],
            wptr: 0,
            rptr: 0,
            count: 0,
        }
    }

    pub fn depth(&self) -> usize {
        self.mem.len()
    }

    /// Asynchronous reset: pointers and count, not the storage.
    pub fn reset(&mut self) {
        self.wptr = 0;
        self.rptr = 0;
        self.count = 0;
    }

    /// Clock edge while the asynchronous reset is held: the storage has no reset and its
    /// write enable sees an empty FIFO, so an offered word is still written to slot 0.
    pub fn tick_in_reset(&mut self, valid_i: bool, data: u64) {
        self.reset();
        if valid_i {
            self.mem[0] = data;
        }
    }

    /// Outputs from the current state.
    #[inline]
    pub fn out(&self) -> FifoOut {
        FifoOut {
            ready: self.count != self.mem.len(),
            valid: self.count != 0,
            data: self.mem[self.rptr],
            count: self.count,
        }
    }

    /// Clock edge with the write side offering `data` if `valid_i`, and the read side taking
    /// the head if `ready_i`.
    #[inline]
    pub fn tick(&mut self, valid_i: bool, data: u64, ready_i: bool) {
        let o = self.out();
        let push = valid_i && o.ready;
        let pop = o.valid && ready_i;
        let last = self.mem.len() - 1;
        if push {
            self.mem[self.wptr] = data;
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

    /// Register values for waveforms: (wptr, rptr, count).
    pub fn regs(&self) -> (usize, usize, usize) {
        (self.wptr, self.rptr, self.count)
    }
}

/// The same FIFO for payloads of any width, stored as `words` little-endian `u32`s per slot
/// (the layout of a Verilated wide port).
#[derive(Clone, Debug)]
pub struct WideFifo {
    mem: Vec<u32>,
    words: usize,
    depth: usize,
    wptr: usize,
    rptr: usize,
    count: usize,
}

impl WideFifo {
    /// A FIFO of `depth` slots of `width` bits; storage starts zeroed.
    pub fn new(depth: usize, width: usize) -> Self {
        assert!(depth > 0, "a FIFO needs at least one slot");
        let words = width.div_ceil(32);
        WideFifo {
            mem: vec![0; depth * words],
            words,
            depth,
            wptr: 0,
            rptr: 0,
            count: 0,
        }
    }

    pub fn depth(&self) -> usize {
        self.depth
    }

    /// Asynchronous reset: pointers and count, not the storage.
    pub fn reset(&mut self) {
        self.wptr = 0;
        self.rptr = 0;
        self.count = 0;
    }

    /// `ready_o`: not full.
    #[inline]
    pub fn ready(&self) -> bool {
        self.count != self.depth
    }
    /// `valid_o`: not empty.
    #[inline]
    pub fn valid(&self) -> bool {
        self.count != 0
    }
    /// `count_o`.
    #[inline]
    pub fn count(&self) -> usize {
        self.count
    }
    /// `data_o`: the head slot.
    #[inline]
    pub fn head(&self) -> &[u32] {
        &self.mem[self.rptr * self.words..(self.rptr + 1) * self.words]
    }

    /// Clock edge: push `data` if `valid_i` and not full, pop if `ready_i` and not empty.
    #[inline]
    pub fn tick(&mut self, valid_i: bool, data: &[u32], ready_i: bool) {
        let push = valid_i && self.ready();
        let pop = ready_i && self.valid();
        let last = self.depth - 1;
        if push {
            let w = self.words;
            self.mem[self.wptr * w..(self.wptr + 1) * w].copy_from_slice(&data[..w]);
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

    /// Register values for waveforms: (wptr, rptr, count).
    pub fn regs(&self) -> (usize, usize, usize) {
        (self.wptr, self.rptr, self.count)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn no_fall_through_and_full_blocks_push() {
        let mut f = Fifo::new(2);
        assert!(!f.out().valid);
        f.tick(true, 7, true);
        assert_eq!(f.out().data, 7);
        assert!(f.out().valid);
        f.tick(true, 8, false);
        assert!(!f.out().ready);
        // Full: the push is refused even though a pop happens in the same cycle.
        f.tick(true, 9, true);
        assert_eq!(f.out().count, 1);
        assert_eq!(f.out().data, 8);
        f.tick(false, 0, true);
        assert!(!f.out().valid);
    }

    #[test]
    fn wide_fifo_wraps_and_refuses_when_full() {
        let mut f = WideFifo::new(3, 70);
        for i in 0..3u32 {
            f.tick(true, &[i, i + 10, 1], false);
        }
        assert!(!f.ready());
        f.tick(true, &[99, 99, 0], true);
        assert_eq!((f.count(), f.head()), (2, &[1, 11, 1][..]));
        f.tick(true, &[3, 13, 0], true);
        f.tick(false, &[0; 3], true);
        assert_eq!(f.head(), &[3, 13, 0]);
        f.tick(false, &[0; 3], true);
        assert!(!f.valid());
    }
}
