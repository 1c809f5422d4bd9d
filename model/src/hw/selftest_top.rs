//! Cycle model of `rtl/pm_selftest_top.sv`: a [`Fifo`] of operand pairs feeding the fp16 adder
//! and multiplier, beside the [`PacketLoopback`] of every packet.

use super::fifo::Fifo;
use super::packet_loopback::PacketLoopback;
use crate::num::Fp16;
use crate::params::{Params, QUEUE_SLOTS};
use crate::sim::{CycleModel, Port, PortHandle, PortKind, PortMap, TraceSignal};

/// Fault injection for proving the checker: flip `bit` of output `port` at `cycle`.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct FlipBit {
    pub cycle: u64,
    pub port: String,
    pub bit: usize,
}

pub struct SelftestTop {
    ports: PortMap,
    fifo: Fifo,
    loopback: PacketLoopback,
    h: Handles,
    /// (input handle, output handle) per loopback lane.
    lb: Vec<(PortHandle, PortHandle)>,
}

struct Handles {
    rst_ni: PortHandle,
    in_valid: PortHandle,
    in_ready: PortHandle,
    in_data: PortHandle,
    out_valid: PortHandle,
    out_ready: PortHandle,
    out_sum: PortHandle,
    out_prod: PortHandle,
    fifo_count: PortHandle,
}

impl SelftestTop {
    pub fn new(params: &Params) -> Self {
        let loopback = PacketLoopback::new(params);
        let mut ports = vec![
            Port::input("rst_ni", 1),
            Port::input("in_valid_i", 1),
            Port::output("in_ready_o", 1),
            Port::input("in_data_i", 32)
                .kind(PortKind::Fp16)
                .handshake("in_valid_i", Some("in_ready_o")),
            Port::output("out_valid_o", 1),
            Port::input("out_ready_i", 1),
            Port::output("out_sum_o", 16)
                .kind(PortKind::Fp16)
                .handshake("out_valid_o", Some("out_ready_i")),
            Port::output("out_prod_o", 16)
                .kind(PortKind::Fp16)
                .handshake("out_valid_o", Some("out_ready_i")),
            Port::output("fifo_count_o", 8),
        ];
        for lane in &loopback.lanes {
            let n = lane.layout.name;
            let w = lane.layout.bits;
            ports.push(Port::input(&format!("{n}_i"), w).kind(PortKind::Packet(n)));
            ports.push(Port::output(&format!("{n}_o"), w).kind(PortKind::Packet(n)));
        }
        let ports = PortMap::new(ports);
        let h = Handles {
            rst_ni: ports.handle("rst_ni"),
            in_valid: ports.handle("in_valid_i"),
            in_ready: ports.handle("in_ready_o"),
            in_data: ports.handle("in_data_i"),
            out_valid: ports.handle("out_valid_o"),
            out_ready: ports.handle("out_ready_i"),
            out_sum: ports.handle("out_sum_o"),
            out_prod: ports.handle("out_prod_o"),
            fifo_count: ports.handle("fifo_count_o"),
        };
        let lb = loopback
            .lanes
            .iter()
            .map(|l| {
                let n = l.layout.name;
                (
                    ports.handle(&format!("{n}_i")),
                    ports.handle(&format!("{n}_o")),
                )
            })
            .collect();
        SelftestTop {
            ports,
            fifo: Fifo::new(QUEUE_SLOTS),
            loopback,
            h,
            lb,
        }
    }

    fn reset(&mut self) {
        self.fifo.reset();
        self.loopback.reset();
    }
}

impl CycleModel for SelftestTop {
    fn top(&self) -> &str {
        "pm_selftest_top"
    }

    fn ports(&self) -> &PortMap {
        &self.ports
    }

    fn eval(&mut self, inp: &[u32], out: &mut [u32]) {
        if self.h.rst_ni.get(inp) == 0 {
            self.reset();
        }
        let f = self.fifo.out();
        self.h.in_ready.set(out, f.ready as u64);
        self.h.out_valid.set(out, f.valid as u64);
        let a = Fp16::from_bits(f.data as u16);
        let b = Fp16::from_bits((f.data >> 16) as u16);
        self.h.out_sum.set(out, a.add(b).to_bits() as u64);
        self.h.out_prod.set(out, a.mul(b).to_bits() as u64);
        self.h.fifo_count.set(out, f.count as u64);
        for (i, (_, o)) in self.lb.iter().enumerate() {
            let words = o.words_mut(out);
            words.copy_from_slice(self.loopback.out(i));
        }
    }

    fn tick(&mut self, inp: &[u32]) {
        if self.h.rst_ni.get(inp) == 0 {
            self.fifo
                .tick_in_reset(self.h.in_valid.get(inp) != 0, self.h.in_data.get(inp));
            self.loopback.reset();
            return;
        }
        self.fifo.tick(
            self.h.in_valid.get(inp) != 0,
            self.h.in_data.get(inp),
            self.h.out_ready.get(inp) != 0,
        );
        for (i, (ih, _)) in self.lb.iter().enumerate() {
            self.loopback.tick(i, ih.words(inp));
        }
    }

    fn trace_signals(&self) -> Vec<TraceSignal> {
        let s = |p: &str, w| TraceSignal {
            path: p.to_string(),
            width: w,
        };
        vec![
            s("u_fifo.wptr_q", 7),
            s("u_fifo.rptr_q", 7),
            s("u_fifo.count_q", 8),
        ]
    }

    fn trace_values(&self, values: &mut Vec<u64>) {
        let (w, r, c) = self.fifo.regs();
        values.clear();
        values.extend([w as u64, r as u64, c as u64]);
    }
}
