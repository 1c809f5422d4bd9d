//! The controller top's packet words: the field offsets of the central table's Table 7.2 word
//! and of the Table 7.5 ray, the RTL's send-time assembly of a ray and the link weights the
//! same multipliers give. Partners: `hw/controller.rs` (the top), `settle.rs` and `cycle.rs` (their
//! users), `controller::datapath` (the arithmetic).

use crate::controller::datapath as cdp;
use crate::controller::packets::FgRay;
use crate::num::{Fp16, QDir, QPos};
use crate::packet::{layout, Rgb16};
use crate::params::Params;
use crate::sim::{get_bits, set_bits};

/// Width of a Table 7.5 packet (`CTRL_FG_RAY_W`).
pub fn ray_w() -> usize {
    static W: std::sync::OnceLock<usize> = std::sync::OnceLock::new();
    *W.get_or_init(|| layout::<FgRay>(&Params::HARDWARE).bits)
}

/// Fields of the central table's Table 7.2 word (`rc_eye_result_t`).
pub(super) mod eye {
    pub const TAG: usize = 0;
    pub const OFS: usize = 1;
    pub const HIT: usize = 9;
    pub const X: usize = 17;
    pub const N: usize = 65;
    pub const W_ACC: usize = 129;
    pub const L_DIRECT: usize = 177;
    pub const F_D: usize = 257;
}

/// Fields of the Table 7.5 word (`ctrl_fg_ray_t`).
pub(super) mod ray {
    pub const TAG: usize = 0;
    pub const OFS: usize = 1;
    pub const X: usize = 9;
    pub const OMEGA_I: usize = 57;
    pub const W_ACC: usize = 89;
    pub const W_IC: usize = 137;
}

pub(super) fn rgb_at(w: &[u32], at: usize) -> Rgb16 {
    let v = get_bits(w, at, 48);
    Rgb16 {
        r: Fp16::from_bits(v as u16),
        g: Fp16::from_bits((v >> 16) as u16),
        b: Fp16::from_bits((v >> 32) as u16),
    }
}

pub(super) fn rgb_bits(c: Rgb16) -> u64 {
    u64::from(c.r.to_bits()) | u64::from(c.g.to_bits()) << 16 | u64::from(c.b.to_bits()) << 32
}

/// The binary16 as the golden model's saturating encoder gives it back (`link::fp16_sat`):
/// +inf and every NaN become 65504.
pub fn sat16(x: Fp16) -> Fp16 {
    let b = x.to_bits();
    if b >> 10 & 0x1f == 0x1f && !(b & 0x8000 != 0 && b & 0x3ff == 0) {
        Fp16::MAX
    } else {
        x
    }
}

/// The Table 7.5 word of a ray of the pixel whose Table 7.2 word is `px`, with direction code
/// `dir` (`{phi, theta}`) and `W_IC` `w_ic`: the RTL's send-time assembly.
pub fn assemble_ray(px: &[u32], dir: u32, w_ic: u16, out: &mut [u32]) {
    let x = QPos {
        x: get_bits(px, eye::X, 16) as u16,
        y: get_bits(px, eye::X + 16, 16) as u16,
        z: get_bits(px, eye::X + 32, 16) as u16,
    };
    let n = QDir {
        theta: get_bits(px, eye::N, 16) as u16,
        phi: get_bits(px, eye::N + 16, 16) as u16,
    };
    let w = rgb_at(px, eye::W_ACC);
    let w = Rgb16 {
        r: sat16(w.r),
        g: sat16(w.g),
        b: sat16(w.b),
    };
    let wacc = cdp::rgb_scale(
        cdp::pixel_weight(w, rgb_at(px, eye::F_D)),
        Fp16::from_bits(w_ic),
    );
    let o = cdp::fg_origin(x, n);
    out.iter_mut().for_each(|v| *v = 0);
    set_bits(out, ray::TAG, 1, get_bits(px, eye::TAG, 1));
    set_bits(out, ray::OFS, 8, get_bits(px, eye::OFS, 8));
    set_bits(out, ray::X, 16, o.x.into());
    set_bits(out, ray::X + 16, 16, o.y.into());
    set_bits(out, ray::X + 32, 16, o.z.into());
    set_bits(out, ray::OMEGA_I, 32, dir.into());
    set_bits(out, ray::W_ACC, 48, rgb_bits(wacc));
    set_bits(out, ray::W_IC, 16, w_ic.into());
}

/// `rgb_scale(pixel_weight(sat(W_acc), f_d), w)` of the pixel whose Table 7.2 word is `px`:
/// a link's RGB weight for normalised weight `w` (the ray's `W_acc` for `w = W_IC`).
pub fn link_weight_rgb(px: &[u32], w: u16) -> Rgb16 {
    let a = rgb_at(px, eye::W_ACC);
    let a = Rgb16 {
        r: sat16(a.r),
        g: sat16(a.g),
        b: sat16(a.b),
    };
    cdp::rgb_scale(
        cdp::pixel_weight(a, rgb_at(px, eye::F_D)),
        Fp16::from_bits(w),
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::packet::{encode, PixelOffset};

    /// The golden tile loop's `rgb16` of the decoded `W_acc` (tile.rs step 3).
    fn pm_model_rgb16(c: Rgb16) -> Rgb16 {
        crate::render::rgb16(glam::DVec3::new(c.r.to_f64(), c.g.to_f64(), c.b.to_f64()))
    }

    /// The hand-placed fields of the assembled ray are the catalogue's Table 7.5 layout.
    #[test]
    fn assembled_ray_is_the_table_7_5_packet() {
        let s = std::cell::Cell::new(11u64);
        let mut checked = 0;
        let next = |m: u64| {
            s.set(crate::sampling::mix64(s.get()));
            s.get() % m
        };
        for _ in 0..500 {
            let f16 = || match next(8) {
                0 => Fp16::from_bits(0x7c00),
                1 => Fp16::from_bits(next(0x400) as u16),
                _ => Fp16::from_bits(next(0x7c00) as u16),
            };
            let rgb = || Rgb16 {
                r: f16(),
                g: f16(),
                b: f16(),
            };
            let e = crate::ray_caster::packets::EyeResult {
                tag: next(2) == 1,
                ofs: PixelOffset {
                    xo: next(16) as u8,
                    yo: next(16) as u8,
                },
                hit: true,
                x: QPos {
                    x: next(65536) as u16,
                    y: next(65536) as u16,
                    z: next(65536) as u16,
                },
                n: QDir {
                    theta: next(65536) as u16,
                    phi: next(65536) as u16,
                },
                w_acc: rgb(),
                f_p: crate::packet::PartialBrdf {
                    n: QDir::default(),
                    f_d: rgb(),
                },
                ..Default::default()
            };
            let px = encode(&e, &Params::HARDWARE)
                .unwrap()
                .as_raw_slice()
                .to_vec();
            let w_ic = Fp16::from_bits(next(0x7c00) as u16);
            let mut out = vec![0u32; ray_w().div_ceil(32)];
            assemble_ray(&px, 0x1234_5678, w_ic.to_bits(), &mut out);
            let want = FgRay {
                tag: e.tag,
                ofs: e.ofs,
                x: cdp::fg_origin(e.x, e.n),
                omega_i: QDir {
                    theta: 0x5678,
                    phi: 0x1234,
                },
                w_acc: cdp::rgb_scale(
                    cdp::pixel_weight(
                        Rgb16 {
                            r: sat16(e.w_acc.r),
                            g: sat16(e.w_acc.g),
                            b: sat16(e.w_acc.b),
                        },
                        e.f_p.f_d,
                    ),
                    w_ic,
                ),
                w_ic,
            };
            let bits = encode(&want, &Params::HARDWARE).unwrap();
            assert_eq!(&out[..], bits.as_raw_slice());
            // A link's weight comes from the same multipliers: for w = W_IC it is the ray's
            // W_acc, and for any w the golden loop's rgb_scale(pixel_weight(W_acc, f_d), w).
            assert_eq!(link_weight_rgb(&px, w_ic.to_bits()), want.w_acc);
            let w = Fp16::from_bits(next(0x3c01) as u16);
            let golden_w = pm_model_rgb16(e.w_acc);
            assert_eq!(
                link_weight_rgb(&px, w.to_bits()),
                cdp::rgb_scale(cdp::pixel_weight(golden_w, e.f_p.f_d), w)
            );
            checked += 1;
        }
        assert_eq!(checked, 500);
    }
}
