//! Cycle model of `rtl/pm_ctrl_accum.sv`, the controller's result accumulation (seed section
//! 7.3.3; docs/controller.md, tile flow steps 6-7 and "Frame buffer"): per pixel of the two
//! tiles in flight, the frame buffer and the irradiance as exact sums in units of 2^-24 (48
//! bits per channel, saturating) in two [`Sram1r1w`]; commands to initialise a pixel, add a
//! caustic or final-gather result, apply one link of a record's list (`mul(weight, E_j)`), and
//! read the finished pixel out; a two-stage pipeline with the last write forwarded. The
//! arithmetic is the golden model's (`render/accum.rs`, `controller::datapath::rgb_mul`).
//! Stimulus `testbench/src/stim/ctrl_accum.rs`, test `testbench/tests/ctrl_accum.rs`.

use super::sram_1r1w::Sram1r1w;
use crate::controller::datapath::{fp16_from_fixed, rgb_mul};
use crate::num::Fp16;
use crate::packet::Rgb16;
use crate::render::accum::units;
use crate::sim::{get_bits, set_bits, CycleModel, PortMap, TraceSignal};

/// Bits of one channel's exact sum.
pub const ACC_W: usize = 48;
/// Pixels: two tiles of 256.
pub const DEPTH: usize = 512;

/// Command codes (`cmd_op_i`).
pub mod op {
    pub const INIT: u64 = 0;
    pub const CAUSTIC: u64 = 1;
    pub const FG: u64 = 2;
    pub const LINK: u64 = 3;
    pub const READ: u64 = 4;
}

crate::ports! {
    /// Ports of `pm_ctrl_accum`.
    pub struct AccumPorts {
        rst_ni: input(1),
        cmd_valid_i: input(1),
        cmd_ready_o: output(1),
        cmd_op_i: input(3).handshake("cmd_valid_i", Some("cmd_ready_o")),
        cmd_tag_i: input(1).handshake("cmd_valid_i", Some("cmd_ready_o")),
        cmd_pixel_i: input(8).handshake("cmd_valid_i", Some("cmd_ready_o")),
        cmd_rec_i: input(8).handshake("cmd_valid_i", Some("cmd_ready_o")),
        cmd_a_i: input(48).handshake("cmd_valid_i", Some("cmd_ready_o")),
        cmd_b_i: input(48).handshake("cmd_valid_i", Some("cmd_ready_o")),
        out_valid_o: output(1),
        out_ready_i: input(1),
        out_tag_o: output(1).handshake("out_valid_o", Some("out_ready_i")),
        out_pixel_o: output(8).handshake("out_valid_o", Some("out_ready_i")),
        out_rgb_o: output(48).handshake("out_valid_o", Some("out_ready_i")),
    }
}

/// `units(65504)`: a sum at or above it rounds to 65504.
pub const UNITS_MAX: u64 = 2047 << 29;

/// The RTL's rounding of an exact sum: [`crate::render::accum::from_units`] for 48-bit sums.
pub fn from_units48(u: u64) -> Fp16 {
    if u >= UNITS_MAX {
        Fp16::MAX
    } else {
        fp16_from_fixed(u, 24)
    }
}

fn units48(x: Fp16) -> u64 {
    units(x) as u64
}

fn sat_add(a: u64, b: u64) -> u64 {
    (a + b).min((1 << ACC_W) - 1)
}

fn rgb_of(v: u64) -> Rgb16 {
    Rgb16 {
        r: Fp16::from_bits(v as u16),
        g: Fp16::from_bits((v >> 16) as u16),
        b: Fp16::from_bits((v >> 32) as u16),
    }
}

fn bits_of(c: Rgb16) -> u64 {
    u64::from(c.r.to_bits()) | u64::from(c.g.to_bits()) << 16 | u64::from(c.b.to_bits()) << 32
}

/// A deliberate model fault, for proving that the lockstep catches it where it first shows.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum AccumMutation {
    /// The first link whose red product is neither 0 nor 65504 adds nothing.
    DropLink,
    /// Bit `b` of that link's weight is flipped.
    FlipWeightBit(u32),
}

/// A word of three sums as the memory holds it.
fn get3(w: &[u32]) -> [u64; 3] {
    [0, 1, 2].map(|c| get_bits(w, c * ACC_W, ACC_W))
}

fn put3(v: [u64; 3]) -> Vec<u32> {
    let mut w = vec![0u32; (3 * ACC_W).div_ceil(32)];
    for (c, x) in v.into_iter().enumerate() {
        set_bits(&mut w, c * ACC_W, ACC_W, x);
    }
    w
}

/// The block's registers and memories.
#[derive(Clone, Debug)]
pub struct CtrlAccum {
    pub p: AccumPorts,
    pub fb: Sram1r1w,
    pub irr: Sram1r1w,
    s1: Option<(u64, usize, usize, u64, u64)>,
    s1_regs: (u64, usize, usize, u64, u64),
    wbf: Option<(usize, [u64; 3])>,
    wbi: Option<(usize, [u64; 3])>,
    wbf_regs: (usize, [u64; 3]),
    wbi_regs: (usize, [u64; 3]),
    pub out_valid: bool,
    out_tag: bool,
    out_pixel: u8,
    out_rgb: u64,
    pub mutation: Option<AccumMutation>,
    mutated: bool,
}

impl Default for CtrlAccum {
    fn default() -> Self {
        Self::new()
    }
}

impl CtrlAccum {
    pub fn new() -> Self {
        CtrlAccum {
            p: AccumPorts::new(),
            fb: Sram1r1w::new(3 * ACC_W, DEPTH),
            irr: Sram1r1w::new(3 * ACC_W, DEPTH),
            s1: None,
            s1_regs: (0, 0, 0, 0, 0),
            wbf: None,
            wbi: None,
            wbf_regs: (0, [0; 3]),
            wbi_regs: (0, [0; 3]),
            out_valid: false,
            out_tag: false,
            out_pixel: 0,
            out_rgb: 0,
            mutation: None,
            mutated: false,
        }
    }

    fn reset(&mut self) {
        self.s1 = None;
        self.s1_regs = (0, 0, 0, 0, 0);
        self.wbf = None;
        self.wbi = None;
        self.wbf_regs = (0, [0; 3]);
        self.wbi_regs = (0, [0; 3]);
        self.out_valid = false;
        self.out_tag = false;
        self.out_pixel = 0;
        self.out_rgb = 0;
    }

    fn cmd_ready(&self) -> bool {
        !self.out_valid && !matches!(self.s1, Some((op::READ, ..)))
    }
}

impl CycleModel for CtrlAccum {
    fn top(&self) -> &str {
        "pm_ctrl_accum"
    }
    fn ports(&self) -> &PortMap {
        &self.p.map
    }
    fn eval(&mut self, inp: &[u32], out: &mut [u32]) {
        if !self.p.rst_ni.bit(inp) {
            self.reset();
        }
        let p = &self.p;
        p.cmd_ready_o.set(out, u64::from(self.cmd_ready()));
        p.out_valid_o.set(out, u64::from(self.out_valid));
        p.out_tag_o.set(out, u64::from(self.out_tag));
        p.out_pixel_o.set(out, u64::from(self.out_pixel));
        p.out_rgb_o.set(out, self.out_rgb);
    }
    fn tick(&mut self, inp: &[u32]) {
        let in_reset = !self.p.rst_ni.bit(inp);
        if in_reset {
            self.reset();
        }
        let p = self.p.clone();
        let cmd_fire = p.cmd_valid_i.bit(inp) && self.cmd_ready();
        let cop = p.cmd_op_i.get(inp);
        let tag = p.cmd_tag_i.get(inp) as usize;
        let fb_addr = tag << 8 | p.cmd_pixel_i.get(inp) as usize;
        let irr_pix = if cop == op::LINK {
            p.cmd_rec_i.get(inp)
        } else {
            p.cmd_pixel_i.get(inp)
        };
        let irr_addr = tag << 8 | irr_pix as usize;
        let out_ready = p.out_ready_i.bit(inp);
        // Stage 1.
        let mut fb_we = None;
        let mut irr_we = None;
        let mut out_valid = self.out_valid && !out_ready;
        let mut out_rgb = self.out_rgb;
        let mut read_done = None;
        if let Some((sop, sfb, sirr, a, b)) = self.s1 {
            let fb_base = match self.wbf {
                Some((ad, d)) if ad == sfb => d,
                _ => get3(self.fb.rdata()),
            };
            let irr_base = match self.wbi {
                Some((ad, d)) if ad == sirr => d,
                _ => get3(self.irr.rdata()),
            };
            let (ra, rb) = (rgb_of(a), rgb_of(b));
            let ua = [ra.r, ra.g, ra.b].map(units48);
            let ub = [rb.r, rb.g, rb.b].map(units48);
            match sop {
                op::INIT => {
                    fb_we = Some(ua);
                    irr_we = Some([0; 3]);
                }
                op::CAUSTIC => fb_we = Some([0, 1, 2].map(|c| sat_add(fb_base[c], ua[c]))),
                op::FG => {
                    fb_we = Some([0, 1, 2].map(|c| sat_add(fb_base[c], ua[c])));
                    irr_we = Some([0, 1, 2].map(|c| sat_add(irr_base[c], ub[c])));
                }
                op::LINK => {
                    let e = irr_base.map(from_units48);
                    let e = Rgb16 {
                        r: e[0],
                        g: e[1],
                        b: e[2],
                    };
                    let mut pr = rgb_mul(rgb_of(a), e);
                    let mut drop = false;
                    // The mutation hits the first link whose red product is neither 0 nor
                    // saturated, so that it changes the dependent pixel.
                    let visible = pr.r != Fp16::ZERO && pr.r != Fp16::MAX;
                    if !self.mutated && visible {
                        match self.mutation {
                            Some(AccumMutation::DropLink) => drop = true,
                            Some(AccumMutation::FlipWeightBit(k)) => {
                                pr = rgb_mul(rgb_of(a ^ 1 << k), e);
                            }
                            None => {}
                        }
                        self.mutated = self.mutation.is_some();
                    }
                    let up = [pr.r, pr.g, pr.b].map(units48);
                    fb_we = Some(if drop {
                        fb_base
                    } else {
                        [0, 1, 2].map(|c| sat_add(fb_base[c], up[c]))
                    });
                }
                _ => {
                    let f = fb_base.map(from_units48);
                    out_rgb = bits_of(Rgb16 {
                        r: f[0],
                        g: f[1],
                        b: f[2],
                    });
                    out_valid = true;
                    read_done = Some(sfb);
                }
            }
        }
        let (_, sfb, sirr, ..) = self.s1_regs;
        let fbw = fb_we.map(put3);
        let irw = irr_we.map(put3);
        let z = Vec::new();
        self.fb.clock(
            fbw.is_some(),
            sfb,
            fbw.as_ref().unwrap_or(&z),
            cmd_fire,
            fb_addr,
        );
        self.irr.clock(
            irw.is_some(),
            sirr,
            irw.as_ref().unwrap_or(&z),
            cmd_fire,
            irr_addr,
        );
        if in_reset {
            return;
        }
        if cmd_fire {
            self.s1_regs = (
                cop,
                fb_addr,
                irr_addr,
                p.cmd_a_i.get(inp),
                p.cmd_b_i.get(inp),
            );
        }
        self.s1 = cmd_fire.then_some(self.s1_regs);
        if let Some(d) = fb_we {
            self.wbf_regs = (sfb, d);
        }
        if let Some(d) = irr_we {
            self.wbi_regs = (sirr, d);
        }
        self.wbf = fb_we.map(|_| self.wbf_regs);
        self.wbi = irr_we.map(|_| self.wbi_regs);
        self.out_valid = out_valid;
        self.out_rgb = out_rgb;
        if let Some(a) = read_done {
            self.out_tag = a >> 8 == 1;
            self.out_pixel = a as u8;
        }
    }
    fn trace_signals(&self) -> Vec<TraceSignal> {
        let s = |p: &str, width| TraceSignal {
            path: p.to_string(),
            width,
        };
        vec![s("s1_v_q", 1), s("out_valid_q", 1)]
    }
    fn trace_values(&self, values: &mut Vec<u64>) {
        values.clear();
        values.extend([u64::from(self.s1.is_some()), u64::from(self.out_valid)]);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::render::accum::from_units;

    /// The RTL's rounding of a 48-bit sum is the golden accumulator's, around every binade
    /// and at the saturation point.
    #[test]
    fn rounding_is_the_golden_accumulators() {
        let mut s = 5u64;
        for e in 0..48 {
            for _ in 0..3000 {
                s = crate::sampling::mix64(s);
                let u = (1u64 << e) + s % (1u64 << e).max(1);
                assert_eq!(from_units48(u), from_units(u as i64), "{u:#x}");
            }
        }
        for u in [0, 1, UNITS_MAX - 1, UNITS_MAX, UNITS_MAX + 1, (1 << 48) - 1] {
            assert_eq!(from_units48(u), from_units(u as i64), "{u:#x}");
        }
    }
}
