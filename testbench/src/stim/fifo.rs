//! Stimulus of `rtl/pm_fifo.sv` with its default parameters (cycle model `pm_model::hw::fifo`,
//! test `tests/fifo.rs`): a producer that holds an offer until it is taken and a consumer with
//! free / slow / stalled phases long enough to fill and drain the FIFO, plus offers during reset
//! (the storage has no reset).

use super::common::{Producer, ReadyPattern, RESET_CYCLES};
use crate::harness::lockstep::Stimulus;
use pm_model::hw::fifo::{Fifo, FifoPorts};
use rand::{Rng, SeedableRng};
use rand_pcg::Pcg64;

/// Random traffic for `pm_fifo`.
pub struct FifoStim {
    rng: Pcg64,
    p: FifoPorts,
    producer: Producer,
    drain: ReadyPattern,
}

impl FifoStim {
    /// Traffic for the FIFO of `width` bits, `depth` slots; `max_stall` bounds the consumer's
    /// stalls.
    pub fn new(width: usize, depth: usize, seed: u64, max_stall: u64) -> Self {
        let p = FifoPorts::new(width, depth);
        let producer = Producer::on(p.valid_i, p.ready_o, Some(p.data_i));
        FifoStim {
            rng: Pcg64::seed_from_u64(seed),
            producer,
            drain: ReadyPattern::new(max_stall, 3),
            p,
        }
    }

    /// The defaults of `pm_fifo`, as Verilated alone.
    pub fn with_defaults(seed: u64) -> Self {
        Self::new(Fifo::DEFAULT_WIDTH, Fifo::DEFAULT_DEPTH, seed, 400)
    }
}

impl Stimulus for FifoStim {
    fn drive(&mut self, cycle: u64, prev_out: &[u32], inp: &mut [u32]) {
        let in_reset = cycle < RESET_CYCLES;
        self.p.rst_ni.set(inp, !in_reset as u64);
        if in_reset {
            // An offer during reset writes slot 0 in the RTL; both sides must agree.
            self.p.valid_i.set(inp, self.rng.random_bool(0.5) as u64);
            let w: Vec<u32> = (0..self.p.data_i.width.div_ceil(32))
                .map(|_| self.rng.random())
                .collect();
            self.p.data_i.words_mut(inp).copy_from_slice(&w);
            self.p.ready_i.set(inp, 0);
            return;
        }
        self.producer.observe(prev_out);
        if self.producer.idle() && self.rng.random_bool(0.7) {
            let w = (0..self.p.data_i.width.div_ceil(32))
                .map(|_| self.rng.random())
                .collect();
            self.producer.offer(w);
        }
        self.producer.drive(inp);
        let rng = &mut self.rng;
        let r = self.drain.next(rng);
        self.p.ready_i.set(inp, r as u64);
    }
}
