//! Packets produced by the controller: gather requests to the photon gatherer (Table 7.4, a
//! caustic and an importance-sampling/Ravg variant) and final-gather rays to the ray caster
//! (Table 7.5).

use crate::num::{Fp16, QDir, QPos};
use crate::packet::{
    brdf, decode, dir, encode_padded, flag, fp16, offset, pos, rgb, type_code, Domain, Family,
    Packet, PacketBits, PacketError, PacketLayout, PartialBrdf, PixelOffset, Rgb16, Visitor,
};
use crate::params::{Params, S_B};
use bitvec::prelude::*;

/// Type codes of Table 7.4 (1 bit).
pub mod req_type {
    pub const CAUSTIC: u64 = 0;
    pub const IS_RAVG: u64 = 1;
}

/// Table 7.4, type 0: a caustic photon gather at the eye ray's hit x.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct CausticRequest {
    pub tag: bool,
    pub ofs: PixelOffset,
    pub x: QPos,
    pub omega_o: QDir,
    pub w_acc: Rgb16,
    pub f_p: PartialBrdf,
}

impl Packet for CausticRequest {
    const NAME: &'static str = "ctrl_pg_caustic";
    const TABLE: &'static str = "7.4";
    const TITLE: &'static str = "controller -> photon gatherer: caustic gather";

    fn visit(&mut self, v: &mut dyn Visitor, _params: &Params) {
        flag(v, "tag", &mut self.tag);
        type_code(v, 1, req_type::CAUSTIC);
        offset(v, &mut self.ofs);
        pos(v, "x", &mut self.x);
        dir(v, "omega_o", &mut self.omega_o);
        rgb(v, "w_acc", &mut self.w_acc, Domain::Fp16NonNeg);
        brdf(v, "f_p", &mut self.f_p);
    }

    fn stated_bytes(_params: &Params) -> Option<usize> {
        Some(18 + S_B)
    }
}

/// Table 7.4, type 1: a kNN search in the indirect map returning the energy table and the
/// nearest photon's Ravg. The chapter lists omega_o for this variant; we carry the surface
/// normal in those 32 bits instead, which the normal check and the hemisphere of the energy
/// table need and omega_o does not provide (docs/packets.md).
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct IsRavgRequest {
    pub tag: bool,
    pub ofs: PixelOffset,
    pub x: QPos,
    /// Surface normal at x.
    pub n: QDir,
}

impl Packet for IsRavgRequest {
    const NAME: &'static str = "ctrl_pg_is_ravg";
    const TABLE: &'static str = "7.4";
    const TITLE: &'static str = "controller -> photon gatherer: importance-sampling/Ravg gather";

    fn visit(&mut self, v: &mut dyn Visitor, _params: &Params) {
        flag(v, "tag", &mut self.tag);
        type_code(v, 1, req_type::IS_RAVG);
        offset(v, &mut self.ofs);
        pos(v, "x", &mut self.x);
        dir(v, "n", &mut self.n);
    }

    fn stated_bytes(_params: &Params) -> Option<usize> {
        Some(12)
    }
}

/// The controller -> photon gatherer bus (Table 7.4).
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum GatherRequest {
    Caustic(CausticRequest),
    IsRavg(IsRavgRequest),
}

impl Family for GatherRequest {
    const NAME: &'static str = "pg_req";
    const TYPE_WIDTH: u32 = 1;
    const TYPE_NAMES: &'static [&'static str] = &["caustic", "is_ravg"];

    fn variants(params: &Params) -> Vec<PacketLayout> {
        vec![
            crate::packet::layout::<CausticRequest>(params),
            crate::packet::layout::<IsRavgRequest>(params),
        ]
    }

    fn encode(&self, params: &Params) -> Result<PacketBits, PacketError> {
        let w = Self::bus_width(params);
        match self {
            GatherRequest::Caustic(p) => encode_padded(p, params, w),
            GatherRequest::IsRavg(p) => encode_padded(p, params, w),
        }
    }

    fn decode(bits: &BitSlice<u32, Lsb0>, params: &Params) -> Result<Self, PacketError> {
        match Self::type_code(bits, params)? {
            req_type::CAUSTIC => decode(bits, params).map(GatherRequest::Caustic),
            req_type::IS_RAVG => decode(bits, params).map(GatherRequest::IsRavg),
            code => Err(PacketError::TypeCode {
                family: Self::NAME,
                code,
            }),
        }
    }
}

/// Table 7.5: a final-gather ray for the ray caster, with the two weights its result carries.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct FgRay {
    pub tag: bool,
    pub ofs: PixelOffset,
    /// Origin of the final-gather ray (the pixel's hit x).
    pub x: QPos,
    /// Direction of the final-gather ray.
    pub omega_i: QDir,
    /// Weight on the pixel's frame buffer: the eye path's Wacc times the Monte Carlo weight.
    pub w_acc: Rgb16,
    /// Weight on the pixel's irradiance value.
    pub w_ic: Fp16,
}

impl Packet for FgRay {
    const NAME: &'static str = "ctrl_fg_ray";
    const TABLE: &'static str = "7.5";
    const TITLE: &'static str = "controller -> ray caster: final-gather ray";

    fn visit(&mut self, v: &mut dyn Visitor, _params: &Params) {
        flag(v, "tag", &mut self.tag);
        offset(v, &mut self.ofs);
        pos(v, "x", &mut self.x);
        dir(v, "omega_i", &mut self.omega_i);
        rgb(v, "w_acc", &mut self.w_acc, Domain::Fp16NonNeg);
        fp16(v, "w_ic", &mut self.w_ic, Domain::Fp16NonNeg);
    }

    fn stated_bytes(_params: &Params) -> Option<usize> {
        Some(20)
    }
}
