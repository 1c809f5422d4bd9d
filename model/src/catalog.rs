//! The catalogue of every packet of the architecture (seed Tables 7.2-7.6) and the buses that
//! carry several variants: what `pmsim packets` prints, the SystemVerilog generator emits and
//! mismatch reports decode. Partners: the packets in `ray_caster/packets.rs`,
//! `controller/packets.rs` and `gatherer/packets.rs` (machinery in `packet.rs`), the generator
//! `svgen.rs` (`rtl/pm_pkg.sv`), the reports in `testbench/src/harness/report.rs`, the notes in
//! `docs/packets.md`.

use crate::controller::packets::{CausticRequest, FgRay, GatherRequest, IsRavgRequest};
use crate::gatherer::packets::{CausticResult, FgResult, GatherResult, IsRavgResult};
use crate::packet::{decode, layout, Family, PacketError, PacketLayout};
use crate::params::Params;
use crate::ray_caster::packets::{EyeResult, FgHit};
use bitvec::prelude::*;
use serde::Serialize;

/// Every packet type, in table order.
pub fn packets(params: &Params) -> Vec<PacketLayout> {
    vec![
        layout::<EyeResult>(params),
        layout::<FgHit>(params),
        layout::<CausticRequest>(params),
        layout::<IsRavgRequest>(params),
        layout::<FgRay>(params),
        layout::<FgResult>(params),
        layout::<CausticResult>(params),
        layout::<IsRavgResult>(params),
    ]
}

/// The layout of the packet called `name`.
pub fn find(params: &Params, name: &str) -> Option<PacketLayout> {
    packets(params).into_iter().find(|l| l.name == name)
}

/// A bus carrying several variants (Tables 7.4 and 7.6).
#[derive(Clone, Debug, PartialEq, Eq, Serialize)]
pub struct BusLayout {
    pub name: &'static str,
    pub bits: usize,
    pub type_offset: usize,
    pub type_width: u32,
    /// (type code, short name, packet name)
    pub variants: Vec<(u64, &'static str, &'static str)>,
}

fn bus<F: Family>(params: &Params) -> BusLayout {
    BusLayout {
        name: F::NAME,
        bits: F::bus_width(params),
        type_offset: F::TYPE_OFFSET,
        type_width: F::TYPE_WIDTH,
        variants: F::variants(params)
            .iter()
            .zip(F::TYPE_NAMES)
            .enumerate()
            .map(|(code, (l, short))| (code as u64, *short, l.name))
            .collect(),
    }
}

/// The multi-variant buses.
pub fn buses(params: &Params) -> Vec<BusLayout> {
    vec![bus::<GatherRequest>(params), bus::<GatherResult>(params)]
}

/// Why [`validate`] refused a word.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum CatalogError {
    /// No packet or bus of the catalogue has this name.
    #[error("unknown packet `{0}`")]
    UnknownPacket(String),
    /// The word breaks a rule of the packet's layout (the decoder's error, as it is).
    #[error(transparent)]
    Packet(#[from] PacketError),
}

/// Check `bits` as a packet called `name` with the typed decoder (every range rule).
pub fn validate(
    params: &Params,
    name: &str,
    bits: &BitSlice<u32, Lsb0>,
) -> Result<(), CatalogError> {
    fn v<P: crate::packet::Packet>(
        params: &Params,
        bits: &BitSlice<u32, Lsb0>,
    ) -> Result<(), PacketError> {
        decode::<P>(bits, params).map(|_| ())
    }
    let r = match name {
        "rc_eye_result" => v::<EyeResult>(params, bits),
        "rc_fg_hit" => v::<FgHit>(params, bits),
        "ctrl_pg_caustic" => v::<CausticRequest>(params, bits),
        "ctrl_pg_is_ravg" => v::<IsRavgRequest>(params, bits),
        "ctrl_fg_ray" => v::<FgRay>(params, bits),
        "pg_res_fg" => v::<FgResult>(params, bits),
        "pg_res_caustic" => v::<CausticResult>(params, bits),
        "pg_res_is_ravg" => v::<IsRavgResult>(params, bits),
        "pg_req" => GatherRequest::decode(bits, params).map(|_| ()),
        "pg_res" => GatherResult::decode(bits, params).map(|_| ()),
        other => return Err(CatalogError::UnknownPacket(other.to_string())),
    };
    Ok(r?)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_are_unique_and_validate_knows_them_all() {
        let p = Params::HARDWARE;
        let all = packets(&p);
        let mut names: Vec<_> = all.iter().map(|l| l.name).collect();
        names.sort();
        names.dedup();
        assert_eq!(names.len(), all.len());
        for l in &all {
            let zeros = bitvec![u32, Lsb0; 0; l.bits];
            // All-zero is not valid for variants with a non-zero type code, but the name must
            // be known either way.
            let r = validate(&p, l.name, &zeros);
            assert!(r.is_ok() || !r.unwrap_err().to_string().contains("unknown packet"));
        }
    }
}
