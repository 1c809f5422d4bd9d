//! Cycle model of the generated `rtl/pm_packet_loopback.sv`: every packet of the catalogue is
//! registered with each leaf field transformed by [`crate::svgen::loopback_leaf`]. The model
//! works from the Rust layouts' bit offsets; the RTL from struct member names, so lockstep proves
//! both sides agree on every bit of every packet. Its ports are generated from the catalogue
//! (one `<packet>_i`/`<packet>_o` pair per packet, [`lane_ports`]). Parent: `pm_selftest_top`.
//! Stimulus `testbench/src/stim/packet_loopback.rs`, test `testbench/tests/packet_loopback.rs`.

use crate::catalog;
use crate::packet::{LeafLayout, PacketLayout};
use crate::params::Params;
use crate::sim::{get_bits, set_bits, CycleModel, Port, PortHandle, PortKind, PortMap};
use crate::svgen::loopback_leaf;

/// The `<packet>_i`/`<packet>_o` port pairs of the catalogue's packets, in the RTL's order.
pub fn lane_ports(params: &Params) -> Vec<Port> {
    catalog::packets(params)
        .iter()
        .flat_map(|l| {
            [
                Port::input(&format!("{}_i", l.name), l.bits).kind(PortKind::Packet(l.name)),
                Port::output(&format!("{}_o", l.name), l.bits).kind(PortKind::Packet(l.name)),
            ]
        })
        .collect()
}

crate::ports! {
    /// Ports of `pm_packet_loopback`: the reset, then one pair per packet ([`lane_ports`]).
    pub struct PacketLoopbackPorts(params: &Params) {
        rst_ni: input(1),
    } extend(lane_ports(params))
}

/// (input, output) handles of each packet lane, in catalogue order, from `map`.
pub fn lane_handles(map: &PortMap, params: &Params) -> Vec<(PortHandle, PortHandle)> {
    catalog::packets(params)
        .iter()
        .map(|l| {
            (
                map.handle(&format!("{}_i", l.name)),
                map.handle(&format!("{}_o", l.name)),
            )
        })
        .collect()
}

/// One packet lane of the loopback.
#[derive(Clone, Debug)]
pub struct LoopbackLane {
    pub layout: PacketLayout,
    leaves: Vec<LeafLayout>,
    /// The register, as words (`ceil(bits / 32)`).
    q: Vec<u32>,
    /// The input `q` was computed from: the transform is a pure function of it, so an
    /// unchanged input needs no recomputation.
    last_in: Option<Vec<u32>>,
}

/// The loopback block.
#[derive(Clone, Debug)]
pub struct PacketLoopback {
    pub p: PacketLoopbackPorts,
    /// Handles of each lane's ports.
    pub lane_p: Vec<(PortHandle, PortHandle)>,
    pub lanes: Vec<LoopbackLane>,
}

impl PacketLoopback {
    pub fn new(params: &Params) -> Self {
        let p = PacketLoopbackPorts::new(params);
        let lane_p = lane_handles(&p.map, params);
        let lanes = catalog::packets(params)
            .into_iter()
            .map(|layout| LoopbackLane {
                leaves: layout.leaves(),
                q: vec![0; layout.bits.div_ceil(32)],
                last_in: None,
                layout,
            })
            .collect();
        PacketLoopback { p, lane_p, lanes }
    }

    fn reset(&mut self) {
        for l in &mut self.lanes {
            l.q.fill(0);
            l.last_in = None;
        }
    }
}

impl CycleModel for PacketLoopback {
    fn top(&self) -> &str {
        "pm_packet_loopback"
    }
    fn ports(&self) -> &PortMap {
        &self.p.map
    }
    fn eval(&mut self, inp: &[u32], out: &mut [u32]) {
        if !self.p.rst_ni.bit(inp) {
            self.reset();
        }
        for (lane, (_, o)) in self.lanes.iter().zip(&self.lane_p) {
            o.words_mut(out).copy_from_slice(&lane.q);
        }
    }
    /// Clock edge: each lane captures the transform of its input packet.
    fn tick(&mut self, inp: &[u32]) {
        if !self.p.rst_ni.bit(inp) {
            self.reset();
            return;
        }
        for (lane, (ih, _)) in self.lanes.iter_mut().zip(&self.lane_p) {
            let input = ih.words(inp);
            if lane.last_in.as_deref() == Some(input) {
                continue;
            }
            for (k, leaf) in lane.leaves.iter().enumerate() {
                let v = get_bits(input, leaf.offset, leaf.width);
                let y = loopback_leaf(k, leaf.width, v);
                set_bits(&mut lane.q, leaf.offset, leaf.width, y);
            }
            match &mut lane.last_in {
                Some(v) => v.copy_from_slice(input),
                None => lane.last_in = Some(input.to_vec()),
            }
        }
    }
}
