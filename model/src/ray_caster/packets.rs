//! Packets produced by the ray caster: eye-ray results to the controller (Table 7.2) and
//! final-gather hits to the photon gatherer (Table 7.3, reconstructed: docs/packets.md).

use crate::num::{QDir, QPos};
use crate::packet::{
    brdf, dir, flag, offset, pos, rgb, uint, Domain, Packet, PartialBrdf, PixelOffset, Rgb16,
    Visitor,
};
use crate::params::{Params, S_B};

/// Table 7.2: the result of one eye ray (its first diffuse hit after any specular chain, with
/// direct illumination), sent to the controller's central table.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct EyeResult {
    /// Which of the two tiles in flight.
    pub tag: bool,
    pub ofs: PixelOffset,
    /// The eye path reached a diffuse surface; if clear, only `l_direct` is meaningful (the
    /// radiance seen directly, e.g. an emitter or the background) and no gathers follow.
    pub hit: bool,
    /// Intersection location.
    pub x: QPos,
    /// Surface normal at `x`, for irradiance caching and the final-gather hemisphere.
    pub n: QDir,
    /// Direction of the viewing ray arriving at `x`.
    pub omega_o: QDir,
    /// Accumulated reflectance along the eye path (specular bounces, Wacc).
    pub w_acc: Rgb16,
    /// Direct illumination reaching the eye through this pixel, weighted by `w_acc`.
    pub l_direct: Rgb16,
    /// Partially evaluated BRDF at `x`.
    pub f_p: PartialBrdf,
}

impl Packet for EyeResult {
    const NAME: &'static str = "rc_eye_result";
    const TABLE: &'static str = "7.2";
    const TITLE: &'static str = "ray caster -> controller: eye-ray result";

    fn visit(&mut self, v: &mut dyn Visitor, _params: &Params) {
        flag(v, "tag", &mut self.tag);
        offset(v, &mut self.ofs);
        visit_flags(v, &mut self.hit);
        pos(v, "x", &mut self.x);
        dir(v, "n", &mut self.n);
        dir(v, "omega_o", &mut self.omega_o);
        rgb(v, "w_acc", &mut self.w_acc, Domain::Fp16NonNeg);
        rgb(v, "l_direct", &mut self.l_direct, Domain::Fp16NonNeg);
        brdf(v, "f_p", &mut self.f_p);
    }
}

/// The chapter states no total for Table 7.2, only its central-table record: the packet less
/// `l_direct`, `tag` and `xo_yo`, (21 + S_B) bytes (section 7.3.3.2).
pub const fn eye_record_stated_bytes() -> usize {
    21 + S_B
}

fn visit_flags(v: &mut dyn Visitor, hit: &mut bool) {
    v.begin("flags", crate::packet::GroupKind::Struct("eye_flags_t"));
    flag(v, "hit", hit);
    let mut reserved = 0;
    uint(v, "reserved", 7, &mut reserved, Domain::Zero);
    v.end();
}

/// Table 7.3 (reconstructed): a final-gather ray's diffuse hit y_i, sent from the ray caster
/// to the photon gatherer with the two weights of the Table 7.5 ray it answers.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct FgHit {
    pub tag: bool,
    pub ofs: PixelOffset,
    /// The ray hit a diffuse surface; if clear (it escaped or hit an emitter's back), the
    /// gatherer answers with zero contributions without a kNN search.
    pub hit: bool,
    /// The hit point y_i.
    pub y: QPos,
    /// Weight of the result on the pixel's frame buffer (from Table 7.5).
    pub w_acc: Rgb16,
    /// Weight of the result on the pixel's irradiance (from Table 7.5).
    pub w_ic: crate::num::Fp16,
    /// Partially evaluated BRDF at y_i (normal for the photon normal check, rho/pi).
    pub f_p: PartialBrdf,
}

impl Packet for FgHit {
    const NAME: &'static str = "rc_fg_hit";
    const TABLE: &'static str = "7.3";
    const TITLE: &'static str = "ray caster -> photon gatherer: final-gather hit";

    fn visit(&mut self, v: &mut dyn Visitor, _params: &Params) {
        flag(v, "tag", &mut self.tag);
        offset(v, &mut self.ofs);
        flag(v, "hit", &mut self.hit);
        pos(v, "y", &mut self.y);
        rgb(v, "w_acc", &mut self.w_acc, Domain::Fp16NonNeg);
        crate::packet::fp16(v, "w_ic", &mut self.w_ic, Domain::Fp16NonNeg);
        brdf(v, "f_p", &mut self.f_p);
    }
}
