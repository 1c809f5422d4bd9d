//! Packets produced by the photon gatherer: results to the controller (Table 7.6, three
//! variants told apart by a 2-bit type code).

use crate::num::Fp16;
use crate::packet::{
    decode, encode_padded, energy_table, flag, fp16, offset, rgb, type_code, Domain, Family,
    Packet, PacketBits, PacketError, PacketLayout, PixelOffset, Rgb16, Visitor,
};
use crate::params::Params;
use bitvec::prelude::*;

/// Type codes of Table 7.6 (2 bits); code 3 is invalid.
pub mod res_type {
    pub const FINAL_GATHER: u64 = 0;
    pub const CAUSTIC: u64 = 1;
    pub const IS_RAVG: u64 = 2;
}

/// Table 7.6, type 0: one final-gather ray's result.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct FgResult {
    pub tag: bool,
    pub ofs: PixelOffset,
    /// Contribution to the pixel's frame buffer (radiance times the request's w_acc).
    pub fp_part: Rgb16,
    /// Contribution to the pixel's irradiance (radiance times the request's w_ic).
    pub e_part: Rgb16,
}

impl Packet for FgResult {
    const NAME: &'static str = "pg_res_fg";
    const TABLE: &'static str = "7.6";
    const TITLE: &'static str = "photon gatherer -> controller: final-gather result";

    fn visit(&mut self, v: &mut dyn Visitor, _params: &Params) {
        flag(v, "tag", &mut self.tag);
        type_code(v, 2, res_type::FINAL_GATHER);
        offset(v, &mut self.ofs);
        rgb(v, "fp_part", &mut self.fp_part, Domain::Fp16NonNeg);
        rgb(v, "e_part", &mut self.e_part, Domain::Fp16NonNeg);
    }

    fn stated_bytes(_params: &Params) -> Option<usize> {
        Some(16)
    }
}

/// Table 7.6, type 1: a caustic gather's result.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct CausticResult {
    pub tag: bool,
    pub ofs: PixelOffset,
    pub fp_part: Rgb16,
}

impl Packet for CausticResult {
    const NAME: &'static str = "pg_res_caustic";
    const TABLE: &'static str = "7.6";
    const TITLE: &'static str = "photon gatherer -> controller: caustic result";

    fn visit(&mut self, v: &mut dyn Visitor, _params: &Params) {
        flag(v, "tag", &mut self.tag);
        type_code(v, 2, res_type::CAUSTIC);
        offset(v, &mut self.ofs);
        rgb(v, "fp_part", &mut self.fp_part, Domain::Fp16NonNeg);
    }

    fn stated_bytes(_params: &Params) -> Option<usize> {
        Some(10)
    }
}

/// Table 7.6, type 2: the energy table (C_J cells) and the nearest photon's Ravg.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct IsRavgResult {
    pub tag: bool,
    pub ofs: PixelOffset,
    /// Ravg of the nearest photon carrying one, divided by the position frame's extent.
    pub r_avg: Fp16,
    /// Incident-energy table, C_J cells, cell `[0]` in the low bits (docs/packets.md).
    pub p_li: Vec<Fp16>,
}

impl Packet for IsRavgResult {
    const NAME: &'static str = "pg_res_is_ravg";
    const TABLE: &'static str = "7.6";
    const TITLE: &'static str = "photon gatherer -> controller: importance-sampling/Ravg result";

    fn visit(&mut self, v: &mut dyn Visitor, params: &Params) {
        flag(v, "tag", &mut self.tag);
        type_code(v, 2, res_type::IS_RAVG);
        offset(v, &mut self.ofs);
        fp16(v, "r_avg", &mut self.r_avg, Domain::Fp16NonNeg);
        energy_table(v, "p_li", &mut self.p_li, params.c_j());
    }

    fn stated_bytes(params: &Params) -> Option<usize> {
        Some(6 + 2 * params.c_j())
    }
}

/// The photon gatherer -> controller bus (Table 7.6).
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum GatherResult {
    FinalGather(FgResult),
    Caustic(CausticResult),
    IsRavg(IsRavgResult),
}

impl Family for GatherResult {
    const NAME: &'static str = "pg_res";
    const TYPE_WIDTH: u32 = 2;
    const TYPE_NAMES: &'static [&'static str] = &["fg", "caustic", "is_ravg"];

    fn variants(params: &Params) -> Vec<PacketLayout> {
        vec![
            crate::packet::layout::<FgResult>(params),
            crate::packet::layout::<CausticResult>(params),
            crate::packet::layout::<IsRavgResult>(params),
        ]
    }

    fn encode(&self, params: &Params) -> Result<PacketBits, PacketError> {
        let w = Self::bus_width(params);
        match self {
            GatherResult::FinalGather(p) => encode_padded(p, params, w),
            GatherResult::Caustic(p) => encode_padded(p, params, w),
            GatherResult::IsRavg(p) => encode_padded(p, params, w),
        }
    }

    fn decode(bits: &BitSlice<u32, Lsb0>, params: &Params) -> Result<Self, PacketError> {
        match Self::type_code(bits, params)? {
            res_type::FINAL_GATHER => decode(bits, params).map(GatherResult::FinalGather),
            res_type::CAUSTIC => decode(bits, params).map(GatherResult::Caustic),
            res_type::IS_RAVG => decode(bits, params).map(GatherResult::IsRavg),
            code => Err(PacketError::TypeCode {
                family: Self::NAME,
                code,
            }),
        }
    }
}
