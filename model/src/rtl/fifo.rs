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
}
