//! The photon processor's field decoding (the RTL's `decode_job` and the `pg_cfg_t` map
//! configurations): bit offsets of the job and result fields from the packet layouts.
//! Partners: `hw/pg_processor.rs` (the outputs, the configuration register), `pipeline.rs` and
//! `finish.rs` (the job fields).

use crate::gatherer::config::{job_kind, PgMapConfig, MAP_CFG_FIELDS};
use crate::gatherer::datapath::FinishScale;
use crate::num::{Fp16, QDir};
use crate::packet::{layout, PacketLayout};
use crate::params::Params;
use crate::sim::get_bits;

/// The job fields the RTL's `decode_job` gives.
#[derive(Clone, Copy, Debug, Default)]
pub(super) struct JobFields {
    pub(super) hit: bool,
    pub(super) tag: bool,
    pub(super) ofs: u64,
    pub(super) x: [u16; 3],
    pub(super) dir: QDir,
    pub(super) w_acc: [Fp16; 3],
    pub(super) f_d: [Fp16; 3],
    pub(super) w_ic: Fp16,
}

/// Bit offsets of the job and result fields (from the packet layouts).
#[derive(Clone, Debug)]
pub(super) struct Offsets {
    pub(super) fg_tag: usize,
    pub(super) fg_ofs: usize,
    pub(super) fg_hit: usize,
    pub(super) fg_y: usize,
    pub(super) fg_wacc: usize,
    pub(super) fg_wic: usize,
    pub(super) fg_n: usize,
    pub(super) fg_fd: usize,
    pub(super) ca_tag: usize,
    pub(super) ca_ofs: usize,
    pub(super) ca_x: usize,
    pub(super) ca_wacc: usize,
    pub(super) ca_n: usize,
    pub(super) ca_fd: usize,
    pub(super) is_tag: usize,
    pub(super) is_ofs: usize,
    pub(super) is_x: usize,
    pub(super) is_n: usize,
    pub(super) res_ofs: usize,
    pub(super) res_fp: usize,
    pub(super) res_ep: usize,
    pub(super) res_ravg: usize,
    pub(super) res_pli: usize,
}

fn top_offset(l: &PacketLayout, name: &str) -> usize {
    l.field(name)
        .unwrap_or_else(|| panic!("{} has no field {name}", l.name))
        .offset
}

fn leaf_offset(l: &PacketLayout, path: &str) -> usize {
    l.leaves()
        .into_iter()
        .find(|f| f.path == path)
        .unwrap_or_else(|| panic!("{} has no leaf {path}", l.name))
        .offset
}

impl Offsets {
    pub(super) fn new(params: &Params) -> Offsets {
        let fg = layout::<crate::ray_caster::packets::FgHit>(params);
        let ca = layout::<crate::controller::packets::CausticRequest>(params);
        let is = layout::<crate::controller::packets::IsRavgRequest>(params);
        let rf = layout::<crate::gatherer::packets::FgResult>(params);
        let ri = layout::<crate::gatherer::packets::IsRavgResult>(params);
        Offsets {
            fg_tag: top_offset(&fg, "tag"),
            fg_ofs: top_offset(&fg, "xo_yo"),
            fg_hit: top_offset(&fg, "hit"),
            fg_y: top_offset(&fg, "y"),
            fg_wacc: top_offset(&fg, "w_acc"),
            fg_wic: top_offset(&fg, "w_ic"),
            fg_n: leaf_offset(&fg, "f_p.n.theta"),
            fg_fd: leaf_offset(&fg, "f_p.f_d.r"),
            ca_tag: top_offset(&ca, "tag"),
            ca_ofs: top_offset(&ca, "xo_yo"),
            ca_x: top_offset(&ca, "x"),
            ca_wacc: top_offset(&ca, "w_acc"),
            ca_n: leaf_offset(&ca, "f_p.n.theta"),
            ca_fd: leaf_offset(&ca, "f_p.f_d.r"),
            is_tag: top_offset(&is, "tag"),
            is_ofs: top_offset(&is, "xo_yo"),
            is_x: top_offset(&is, "x"),
            is_n: top_offset(&is, "n"),
            res_ofs: top_offset(&rf, "xo_yo"),
            res_fp: top_offset(&rf, "fp_part"),
            res_ep: top_offset(&rf, "e_part"),
            res_ravg: top_offset(&ri, "r_avg"),
            res_pli: leaf_offset(&ri, "p_li[0]"),
        }
    }

    /// `decode_job(..).dir` alone: the setup stage registers the offered word's direction
    /// every cycle, and the whole decode there was a needless cost of each edge.
    pub(super) fn decode_dir(&self, w: &[u32], kind: u8) -> QDir {
        let at = match kind & 3 {
            job_kind::FINAL_GATHER => self.fg_n,
            job_kind::CAUSTIC => self.ca_n,
            _ => self.is_n,
        };
        QDir {
            theta: get_bits(w, at, 16) as u16,
            phi: get_bits(w, at + 16, 16) as u16,
        }
    }

    /// The RTL's `decode_job`.
    pub(super) fn decode(&self, w: &[u32], kind: u8) -> JobFields {
        let pos = |at: usize| {
            [
                get_bits(w, at, 16) as u16,
                get_bits(w, at + 16, 16) as u16,
                get_bits(w, at + 32, 16) as u16,
            ]
        };
        let rgb = |at: usize| {
            [
                fp(get_bits(w, at, 16)),
                fp(get_bits(w, at + 16, 16)),
                fp(get_bits(w, at + 32, 16)),
            ]
        };
        let dir = |at: usize| QDir {
            theta: get_bits(w, at, 16) as u16,
            phi: get_bits(w, at + 16, 16) as u16,
        };
        match kind & 3 {
            job_kind::FINAL_GATHER => JobFields {
                hit: get_bits(w, self.fg_hit, 1) != 0,
                tag: get_bits(w, self.fg_tag, 1) != 0,
                ofs: get_bits(w, self.fg_ofs, 8),
                x: pos(self.fg_y),
                dir: dir(self.fg_n),
                w_acc: rgb(self.fg_wacc),
                f_d: rgb(self.fg_fd),
                w_ic: fp(get_bits(w, self.fg_wic, 16)),
            },
            job_kind::CAUSTIC => JobFields {
                hit: true,
                tag: get_bits(w, self.ca_tag, 1) != 0,
                ofs: get_bits(w, self.ca_ofs, 8),
                x: pos(self.ca_x),
                dir: dir(self.ca_n),
                w_acc: rgb(self.ca_wacc),
                f_d: rgb(self.ca_fd),
                w_ic: Fp16::ZERO,
            },
            _ => JobFields {
                hit: true,
                tag: get_bits(w, self.is_tag, 1) != 0,
                ofs: get_bits(w, self.is_ofs, 8),
                x: pos(self.is_x),
                dir: dir(self.is_n),
                ..JobFields::default()
            },
        }
    }
}

pub(super) fn fp(v: u64) -> Fp16 {
    Fp16::from_bits(v as u16)
}

pub(super) fn map_cfg(words: &[u32], base: usize) -> PgMapConfig {
    let mut at = base;
    let mut v = [0u64; 8];
    for (i, (_, w)) in MAP_CFG_FIELDS.iter().enumerate() {
        v[i] = get_bits(words, at, *w);
        at += w;
    }
    PgMapConfig {
        nodes: v[0] as u32,
        base: v[1] as u32,
        k: v[2] as u8,
        max_radius2: v[3],
        disc_lim: v[4],
        ff_en: v[5] != 0,
        scale: FinishScale {
            mant: fp(v[6]),
            exp: v[7] as u8 as i8,
        },
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::gatherer::config::job_width;

    /// The direction alone is the whole decode's direction, for every kind and varied words.
    #[test]
    fn decode_dir_is_the_decoded_dir() {
        let params = Params::HARDWARE;
        let off = Offsets::new(&params);
        let words = job_width(&params).div_ceil(32);
        let mut x = 0x9e37_79b9u32;
        for _ in 0..200 {
            let w: Vec<u32> = (0..words)
                .map(|_| {
                    x ^= x << 13;
                    x ^= x >> 17;
                    x ^= x << 5;
                    x
                })
                .collect();
            for kind in 0..4u8 {
                assert_eq!(
                    off.decode_dir(&w, kind),
                    off.decode(&w, kind).dir,
                    "kind {kind}"
                );
            }
        }
    }
}
