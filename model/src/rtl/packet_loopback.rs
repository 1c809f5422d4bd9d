//! Cycle model of the generated `rtl/pm_packet_loopback.sv`: every packet of the catalogue is
//! registered with each leaf field transformed by [`crate::svgen::loopback_leaf`]. The model
//! works from the Rust layouts' bit offsets; the RTL from struct member names.

use crate::catalog;
use crate::packet::{load, LeafLayout, PacketBits, PacketLayout};
use crate::params::Params;
use crate::svgen::loopback_leaf;
use bitvec::prelude::*;

/// One packet lane of the loopback.
#[derive(Clone, Debug)]
pub struct LoopbackLane {
    pub layout: PacketLayout,
    leaves: Vec<LeafLayout>,
    q: PacketBits,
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
                q: bitvec![u32, Lsb0; 0; layout.bits],
                layout,
            })
            .collect();
        PacketLoopback { lanes }
    }

    pub fn reset(&mut self) {
        for l in &mut self.lanes {
            l.q.fill(false);
        }
    }

    /// Registered output of lane `i`.
    pub fn out(&self, i: usize) -> &PacketBits {
        &self.lanes[i].q
    }

    /// Clock edge: lane `i` captures the transform of `inputs[i]`.
    pub fn tick(&mut self, i: usize, input: &BitSlice<u32, Lsb0>) {
        let lane = &mut self.lanes[i];
        for (k, leaf) in lane.leaves.iter().enumerate() {
            let v = load(input, leaf.offset, leaf.width);
            let y = loopback_leaf(k, leaf.width, v);
            lane.q[leaf.offset..leaf.offset + leaf.width].store_le::<u64>(y);
        }
    }
}
