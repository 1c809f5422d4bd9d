//! Independent references for the photon gatherer's blocks, written from the policies of
//! docs/gatherer.md and not from the models: a tree-PLRU cache ([`plru`]) and the queue
//! selector ([`selector`], a monitor of a block's ports, so it checks the cycle model
//! (`pm_model::hw::*`) and the Verilated RTL alike and can be pointed at a replacement block
//! with the same ports). Shared by `pg_cache_oracle.rs` and
//! `pg_queues_oracle.rs`.
#![allow(dead_code)] // each test crate uses part of it

pub mod plru;
pub mod selector;

use pm_model::sim::{CycleModel, PortMap};
use pm_testbench::harness::lockstep::Stimulus;
use pm_testbench::verilated::{Rtl, TopFns};

/// A block driven one clock cycle at a time through its port buffers: inputs applied with the
/// clock low, outputs sampled, then the rising edge.
pub trait Dut {
    fn name(&self) -> String;
    fn cycle(&mut self, inp: &[u32], out: &mut [u32]);
    /// An assertion (SVA) fired in the block.
    fn failed(&self) -> bool {
        false
    }
}

/// A cycle model as a [`Dut`].
pub struct ModelDut<M: CycleModel>(pub M);

impl<M: CycleModel> Dut for ModelDut<M> {
    fn name(&self) -> String {
        format!("model {}", self.0.top())
    }
    fn cycle(&mut self, inp: &[u32], out: &mut [u32]) {
        self.0.eval(inp, out);
        self.0.tick(inp);
    }
}

/// The Verilated RTL as a [`Dut`], its buffers laid out as the model's `ports` (checked).
pub struct RtlDut(pub Rtl);

impl RtlDut {
    pub fn new(fns: &'static TopFns, ports: &PortMap) -> Self {
        Rtl::check_ports(fns, ports).expect("RTL and model ports agree");
        RtlDut(Rtl::new(fns, false))
    }
}

impl Dut for RtlDut {
    fn name(&self) -> String {
        format!("RTL {}", self.0.name())
    }
    fn cycle(&mut self, inp: &[u32], out: &mut [u32]) {
        self.0.cycle(inp, out);
    }
    fn failed(&self) -> bool {
        self.0.got_error()
    }
}

/// Runs `dut` for `cycles` cycles under `stim`, handing every cycle's inputs and outputs to
/// `watch` (which returns false to stop early). Returns the cycles run.
pub fn run(
    dut: &mut dyn Dut,
    ports: &PortMap,
    stim: &mut dyn Stimulus,
    cycles: u64,
    mut watch: impl FnMut(u64, &[u32], &[u32]) -> bool,
) -> u64 {
    let (mut inp, mut out, mut prev) = (
        vec![0; ports.in_words()],
        vec![0; ports.out_words()],
        vec![0; ports.out_words()],
    );
    for c in 0..cycles {
        stim.drive(c, &prev, &mut inp);
        dut.cycle(&inp, &mut out);
        assert!(
            !dut.failed(),
            "{}: an assertion fired at cycle {c}",
            dut.name()
        );
        if !watch(c, &inp, &out) {
            return c + 1;
        }
        std::mem::swap(&mut prev, &mut out);
    }
    cycles
}
