//! Cycle model of `rtl/pm_selftest_top.sv`: a [`Fifo`] of operand pairs feeding the fp16 adder
//! and multiplier (combinational leaves, modelled by their functions [`Fp16::add`] and
//! [`Fp16::mul`], as `hw::fp16_add` and `hw::fp16_mul` wrap them), beside the
//! [`PacketLoopback`] of every packet. The children are [`Instance`]s wired as the RTL wires
//! them. Stimulus `testbench/src/stim/selftest_top.rs`, test `testbench/tests/selftest_top.rs`.

use super::fifo::Fifo;
use super::packet_loopback::{lane_handles, lane_ports, PacketLoopback};
use crate::num::Fp16;
use crate::params::{Params, QUEUE_SLOTS};
use crate::sim::{CycleModel, Instance, PortHandle, PortKind, PortMap, TraceSignal};

/// Fault injection for proving the checker: flip `bit` of output `port` at `cycle`.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct FlipBit {
    pub cycle: u64,
    pub port: String,
    pub bit: usize,
}

crate::ports! {
    /// Ports of `pm_selftest_top`: the FIFO and fp16 units, then the loopback's packet pairs.
    pub struct SelftestTopPorts(params: &Params) {
        rst_ni: input(1),
        in_valid_i: input(1),
        in_ready_o: output(1),
        in_data_i: input(32)
            .kind(PortKind::Fp16)
            .handshake("in_valid_i", Some("in_ready_o")),
        out_valid_o: output(1),
        out_ready_i: input(1),
        out_sum_o: output(16)
            .kind(PortKind::Fp16)
            .handshake("out_valid_o", Some("out_ready_i")),
        out_prod_o: output(16)
            .kind(PortKind::Fp16)
            .handshake("out_valid_o", Some("out_ready_i")),
        fifo_count_o: output(8),
    } extend(lane_ports(params))
}

pub struct SelftestTop {
    pub p: SelftestTopPorts,
    /// (input, output) handles of the loopback's packet ports on this top.
    lanes: Vec<(PortHandle, PortHandle)>,
    u_fifo: Instance<Fifo>,
    u_loopback: Instance<PacketLoopback>,
}

impl SelftestTop {
    pub fn new(params: &Params) -> Self {
        let p = SelftestTopPorts::new(params);
        let lanes = lane_handles(&p.map, params);
        SelftestTop {
            p,
            lanes,
            u_fifo: Instance::new(Fifo::new(32, QUEUE_SLOTS)),
            u_loopback: Instance::new(PacketLoopback::new(params)),
        }
    }

    /// Drive the children's inputs from the top's.
    fn wire(&mut self, inp: &[u32]) {
        let (p, f) = (&self.p, &mut self.u_fifo);
        let fp = &f.model.p;
        fp.rst_ni.wire(&mut f.inp, p.rst_ni, inp);
        fp.valid_i.wire(&mut f.inp, p.in_valid_i, inp);
        fp.data_i.wire(&mut f.inp, p.in_data_i, inp);
        fp.ready_i.wire(&mut f.inp, p.out_ready_i, inp);
        let l = &mut self.u_loopback;
        let lp = &l.model.p;
        lp.rst_ni.wire(&mut l.inp, p.rst_ni, inp);
        for ((ti, _), (li, _)) in self.lanes.iter().zip(&l.model.lane_p) {
            li.wire(&mut l.inp, *ti, inp);
        }
    }
}

impl CycleModel for SelftestTop {
    fn top(&self) -> &str {
        "pm_selftest_top"
    }

    fn ports(&self) -> &PortMap {
        &self.p.map
    }

    fn eval(&mut self, inp: &[u32], out: &mut [u32]) {
        self.wire(inp);
        self.u_fifo.eval();
        self.u_loopback.eval();
        let (p, f) = (&self.p, &self.u_fifo);
        let fp = &f.model.p;
        p.in_ready_o.wire(out, fp.ready_o, &f.out);
        p.out_valid_o.wire(out, fp.valid_o, &f.out);
        p.fifo_count_o.wire(out, fp.count_o, &f.out);
        let head = fp.data_o.get(&f.out);
        let a = Fp16::from_bits(head as u16);
        let b = Fp16::from_bits((head >> 16) as u16);
        p.out_sum_o.set(out, a.add(b).to_bits() as u64);
        p.out_prod_o.set(out, a.mul(b).to_bits() as u64);
        let l = &self.u_loopback;
        for ((_, to), (_, lo)) in self.lanes.iter().zip(&l.model.lane_p) {
            to.wire(out, *lo, &l.out);
        }
    }

    fn tick(&mut self, inp: &[u32]) {
        self.wire(inp);
        self.u_fifo.tick();
        self.u_loopback.tick();
    }

    fn trace_signals(&self) -> Vec<TraceSignal> {
        let mut s = self.u_fifo.model.trace_signals();
        for t in &mut s {
            t.path = format!("u_fifo.{}", t.path);
        }
        s
    }

    fn trace_values(&self, values: &mut Vec<u64>) {
        self.u_fifo.model.trace_values(values);
    }
}
