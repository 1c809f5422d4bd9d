//! Stimulus of `rtl/pm_packet_loopback.sv` (cycle model `pm_model::hw::packet_loopback`, test
//! `tests/packet_loopback.rs`): random packets on every `<packet>_i` port, half of them shaped
//! like valid packets (type codes right, reserved bits zero, binary16 fields non-negative and not
//! NaN), half raw bits. [`PacketDriver`] is shared with `pm_selftest_top`'s stimulus.

use super::selftest_top::RESET_CYCLES;
use crate::harness::lockstep::Stimulus;
use pm_model::catalog;
use pm_model::hw::packet_loopback::{lane_handles, PacketLoopbackPorts};
use pm_model::packet::LeafLayout;
use pm_model::params::Params;
use pm_model::sim::{set_bits, PortHandle, PortMap};
use rand::{Rng, SeedableRng};
use rand_pcg::Pcg64;

/// Drives the `<packet>_i` ports of any top that carries the loopback's ports.
pub struct PacketDriver {
    /// Per packet: its input port, its leaf fields, and each leaf's fixed value (type codes).
    lanes: Vec<(PortHandle, Vec<LeafLayout>, Vec<Option<u64>>)>,
}

impl PacketDriver {
    /// The packet ports of `map` (which must carry [`lane_handles`]' ports).
    pub fn new(map: &PortMap, params: &Params) -> Self {
        let handles = lane_handles(map, params);
        let lanes = catalog::packets(params)
            .into_iter()
            .zip(handles)
            .map(|(l, (i, _))| {
                let leaves = l.leaves();
                // Type codes are fixed per variant; keep them right in the valid-shaped half.
                let fixed = leaves
                    .iter()
                    .map(|leaf| {
                        let top = leaf.path.split('.').next().unwrap_or("");
                        l.field(top).and_then(|f| f.value)
                    })
                    .collect();
                (i, leaves, fixed)
            })
            .collect();
        PacketDriver { lanes }
    }

    fn packet(&self, rng: &mut Pcg64, lane: usize, inp: &mut [u32]) {
        let (h, leaves, fixed) = &self.lanes[lane];
        let words = h.words_mut(inp);
        words.fill(0);
        let shaped = rng.random_bool(0.5);
        for (leaf, fixed) in leaves.iter().zip(fixed) {
            let mut v: u64 = rng.random();
            if leaf.width < 64 {
                v &= (1u64 << leaf.width) - 1;
            }
            if shaped {
                if let Some(c) = fixed {
                    v = *c;
                } else if leaf.path.ends_with("reserved") {
                    v = 0;
                } else if leaf.fp16 {
                    v &= 0x7fff;
                    if v & 0x7c00 == 0x7c00 {
                        v = 0x7c00; // +inf, not a NaN
                    }
                }
            }
            set_bits(words, leaf.offset, leaf.width, v);
        }
    }

    /// Each packet port takes a new packet now and then (and every port in the first cycles),
    /// like a bus that is idle most of the time.
    pub fn drive(&self, rng: &mut Pcg64, cycle: u64, inp: &mut [u32]) {
        for lane in 0..self.lanes.len() {
            if cycle < 2 || rng.random_range(0..8) == 0 {
                self.packet(rng, lane, inp);
            }
        }
    }
}

/// Random packets for `pm_packet_loopback`.
pub struct PacketLoopbackStim {
    rng: Pcg64,
    p: PacketLoopbackPorts,
    packets: PacketDriver,
}

impl PacketLoopbackStim {
    pub fn new(params: &Params, seed: u64) -> Self {
        let p = PacketLoopbackPorts::new(params);
        let packets = PacketDriver::new(&p.map, params);
        PacketLoopbackStim {
            rng: Pcg64::seed_from_u64(seed),
            p,
            packets,
        }
    }
}

impl Stimulus for PacketLoopbackStim {
    fn drive(&mut self, cycle: u64, _prev_out: &[u32], inp: &mut [u32]) {
        self.p.rst_ni.set(inp, (cycle >= RESET_CYCLES) as u64);
        self.packets.drive(&mut self.rng, cycle, inp);
    }
}
