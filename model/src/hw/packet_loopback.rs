//! Cycle model of the generated `rtl/pm_packet_loopback.sv`: every packet of the catalogue is
//! registered with each leaf field transformed by [`crate::svgen::loopback_leaf`]. The model
//! works from the Rust layouts' bit offsets; the RTL from struct member names.

use crate::catalog;
use crate::packet::{LeafLayout, PacketLayout};
use crate::params::Params;
use crate::sim::{get_bits, set_bits};
use crate::svgen::loopback_leaf;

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
    pub lanes: Vec<LoopbackLane>,
}

impl PacketLoopback {
    pub fn new(params: &Params) -> Self {
        let lanes = catalog::packets(params)
            .into_iter()
            .map(|layout| LoopbackLane {
                leaves: layout.leaves(),
                q: vec![0; layout.bits.div_ceil(32)],
                last_in: None,
                layout,
            })
            .collect();
        PacketLoopback { lanes }
    }

    pub fn reset(&mut self) {
        for l in &mut self.lanes {
            l.q.fill(0);
            l.last_in = None;
        }
    }

    /// Registered output of lane `i`.
    pub fn out(&self, i: usize) -> &[u32] {
        &self.lanes[i].q
    }

    /// Clock edge: lane `i` captures the transform of `input` (the packet's words).
    pub fn tick(&mut self, i: usize, input: &[u32]) {
        let lane = &mut self.lanes[i];
        if lane.last_in.as_deref() == Some(input) {
            return;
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
