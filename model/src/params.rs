//! The architecture's parameters, defined once (seed section 7.3: tiles of P pixels, the photon
//! gatherer's 17 hashed queues of 128 slots, S_B and C_J of Tables 7.4 and 7.6).
//!
//! Everything else is derived from here: packet layouts take a [`Params`], and the generated
//! SystemVerilog package (`rtl/pm_pkg.sv`) writes these values as `localparam`s.

use serde::{Deserialize, Serialize};

/// Tile width in pixels; the pixel offset `xo` is 4 bits (Table 7.4: 2 x 4 bits).
pub const TILE_W: usize = 16;
/// Tile height in pixels (`yo`, 4 bits).
pub const TILE_H: usize = 16;
/// Pixels per tile, the chapter's P.
pub const TILE_PIXELS: usize = TILE_W * TILE_H;
/// Bits of one pixel-offset coordinate.
pub const OFFSET_BITS: u32 = 4;
/// Number of hashed final-gather queues in the photon gatherer (section 7.3.4).
pub const FG_QUEUES: usize = 17;
/// Slots per photon-gatherer queue (section 7.3.4).
pub const QUEUE_SLOTS: usize = 128;
/// Slots of each of the photon gatherer's two other queues, the caustic queue and the
/// importance-sampling/Ravg queue (section 7.3.4 gives no depth; ours, docs/gatherer.md).
pub const CIS_QUEUE_SLOTS: usize = 32;
/// Final-gather requests are hashed to a queue by the spatial cell of their hit point y: cells
/// of `2^HASH_SHIFT` position steps per axis (docs/gatherer.md, "Hash").
pub const HASH_SHIFT: u32 = 12;
/// Photon processors sharing the gatherer's cache (section 7.3.4: "several").
pub const PG_PROCESSORS: usize = 4;
/// The gatherer's cache in front of the photon-map memory: total bytes, line bytes, ways.
/// The chapter gives no size; these are our defaults (docs/gatherer.md).
pub const CACHE_BYTES: usize = 64 * 1024;
pub const CACHE_LINE_BYTES: usize = 64;
pub const CACHE_WAYS: usize = 4;
/// Banks of the gatherer's cache (interleaved by line address: bank = line index mod banks), so
/// that four processors can look up four lines in one cycle (docs/gatherer.md, "Cache").
pub const CACHE_BANKS: usize = 4;
/// Miss-status holding registers per cache bank: line fetches outstanding at once per bank.
pub const CACHE_MSHRS: usize = 32;

/// Size in bytes of the partially evaluated BRDF `f_p` (the chapter's S_B): a surface normal
/// (2 x 16 bits) and the Lambertian BRDF value rho/pi (RGB, 3 x 16 bits). See docs/packets.md.
pub const S_B: usize = 10;

/// Run-time parameters that change packet layouts. The hardware build uses
/// [`Params::HARDWARE`]; a sweep may instantiate others (the RTL is regenerated for them).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct Params {
    /// Energy-table cells in theta (C_J = c_j_theta * c_j_phi).
    pub c_j_theta: usize,
    /// Energy-table cells in phi.
    pub c_j_phi: usize,
}

impl Params {
    /// The configuration the RTL is generated for: Jensen's 4 x 8 energy table.
    pub const HARDWARE: Params = Params {
        c_j_theta: 4,
        c_j_phi: 8,
    };

    /// Check that a layout can be built: 1 to 256 energy-table cells.
    pub fn validate(&self) -> Result<(), ParamsError> {
        let c = self.c_j_theta.saturating_mul(self.c_j_phi);
        if self.c_j_theta == 0 || self.c_j_phi == 0 || c > crate::packet::MAX_TABLE_CELLS {
            return Err(ParamsError::EnergyTable {
                c_j_theta: self.c_j_theta,
                c_j_phi: self.c_j_phi,
            });
        }
        Ok(())
    }

    /// The chapter's C_J: cells of the importance-sampling energy table (16 bits each).
    pub const fn c_j(&self) -> usize {
        self.c_j_theta * self.c_j_phi
    }
}

/// Parameters no layout can be built for.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum ParamsError {
    /// An energy table of no cells or of more than [`crate::packet::MAX_TABLE_CELLS`].
    #[error(
        "C_J = {c_j_theta} x {c_j_phi} energy-table cells: need 1 to {} cells",
        crate::packet::MAX_TABLE_CELLS
    )]
    EnergyTable { c_j_theta: usize, c_j_phi: usize },
}

impl Default for Params {
    fn default() -> Self {
        Self::HARDWARE
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn offsets_cover_the_tile() {
        assert_eq!(1usize << OFFSET_BITS, TILE_W);
        assert_eq!(1usize << OFFSET_BITS, TILE_H);
        assert_eq!(TILE_PIXELS, 256);
    }

    #[test]
    fn hardware_energy_table_is_jensens() {
        assert_eq!(Params::HARDWARE.c_j(), 32);
        assert!(Params::HARDWARE.validate().is_ok());
    }

    #[test]
    fn impossible_tables_are_refused() {
        for (t, p) in [(0, 8), (4, 0), (17, 16), (usize::MAX, 2)] {
            let e = Params {
                c_j_theta: t,
                c_j_phi: p,
            }
            .validate()
            .unwrap_err()
            .to_string();
            assert!(e.contains("energy-table cells"), "{e}");
        }
    }
}
