//! The photon processor's static configuration `pg_cfg_t` (seed section 7.3.4) and the
//! generated package `rtl/pm_pg_pkg.sv` that declares it with the datapath's tables.

use std::fmt::Write;

use crate::gatherer::datapath::{self, FinishScale};
use crate::gatherer::functional::ImageMap;
use crate::params::Params;
use crate::photon_map::kdtree::HEADER_BYTES;
use crate::photon_map::knn::NormalCheck;
use crate::photon_map::record::{Q14_ONE, RECORD_BYTES};

/// Capacity of the processor's k-nearest list (cfg `k <= K_MAX`).
pub const K_MAX: usize = 64;
/// Depth of the traversal stack: a heap of at most 2^31 - 1 nodes is 31 levels high, so at
/// most 30 deferred subtrees are ever held.
pub const STACK_DEPTH: usize = 32;
/// Entries per row of the processor's k-list banks: the list of `K_MAX` entries is kept in
/// `K_MAX / LIST_ROW` bank memories, one row of `LIST_ROW` sorted entries per thread in each
/// (docs/gatherer.md, "Processor").
pub const LIST_ROW: usize = 8;
/// Banks of the k-list (`K_MAX / LIST_ROW`): the insertion pipeline's stages.
pub const LIST_BANKS: usize = K_MAX / LIST_ROW;
/// Width of the processor's memory tags (`mem_req_id_o`, `mem_rsp_id_i`): at most
/// `2^PG_MEM_ID_W` reads outstanding per processor (docs/gatherer.md, "Cache").
pub const PG_MEM_ID_W: usize = 5;
/// Hardware threads (jobs in flight) per processor by default; each has at most one record
/// read outstanding and is its read's tag, so `1 <= threads <= 2^PG_MEM_ID_W`.
pub const PG_THREADS: usize = 32;

/// Byte address of heap node `node`'s 16-byte record (1-based) in a map image at byte `base`
/// of the unified memory: the one definition of the processor's traversal addresses (the
/// layout of `photon_map::kdtree`: a 64-byte header, then the heap in node order). The RTL's
/// `pg_record_addr` in the generated package is written from the same constants
/// ([`sv_record_addr`]).
pub fn record_addr(base: u32, node: u32) -> u32 {
    base.wrapping_add(HEADER_BYTES as u32)
        .wrapping_add(node.wrapping_sub(1).wrapping_mul(RECORD_BYTES as u32))
}

/// The SystemVerilog text of `pg_record_addr` ([`record_addr`]).
fn sv_record_addr() -> String {
    const { assert!(RECORD_BYTES.is_power_of_two()) };
    format!(
        "  // Byte address of heap node `node`'s record in the map image at `base`
  // (gatherer::config::record_addr: a {HEADER_BYTES}-byte header, then {RECORD_BYTES}-byte records in
  // node order). The one place the traversal's addresses are computed.
  function automatic logic [31:0] pg_record_addr(input logic [31:0] base,
                                                 input logic [31:0] node);
    return base + 32'd{HEADER_BYTES} + ((node - 32'd1) << {});
  endfunction

",
        RECORD_BYTES.trailing_zeros()
    )
}

/// Width of the cache's line-fetch tags on the memory port (an MSHR index, bank-major):
/// `log2(CACHE_BANKS * CACHE_MSHRS)`.
pub const PG_MSHR_ID_W: usize =
    (crate::params::CACHE_BANKS * crate::params::CACHE_MSHRS).trailing_zeros() as usize;
/// Width of the job word: `max(RC_FG_HIT_W, PG_REQ_W)`.
pub fn job_width(params: &Params) -> usize {
    use crate::packet::Family;
    crate::packet::layout::<crate::ray_caster::packets::FgHit>(params)
        .bits
        .max(crate::controller::packets::GatherRequest::bus_width(params))
}

/// Job kinds on `job_kind_i`.
pub mod job_kind {
    pub const FINAL_GATHER: u8 = 0;
    pub const CAUSTIC: u8 = 1;
    pub const IS_RAVG: u8 = 2;
}

/// One map's configuration (`pg_map_cfg_t`).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize)]
pub struct PgMapConfig {
    /// Nodes in the heap (0: no map; every search returns an empty list).
    pub nodes: u32,
    /// Byte address of the map's image (its 64-byte header) in the unified memory.
    pub base: u32,
    /// Photons wanted, `<= K_MAX`.
    pub k: u8,
    /// `max_radius^2` in steps^2.
    pub max_radius2: u64,
    /// Disc check limit `disc_q8 * max_radius * 16384` (`u64::MAX` disables the check).
    pub disc_lim: u64,
    /// Front-facing check on.
    pub ff_en: bool,
    /// Finish constant `power_scale / (pi step^2) = mant * 2^exp`.
    pub scale: FinishScale,
}

/// Bit fields of `pg_map_cfg_t`, LSB first: (name, width).
pub const MAP_CFG_FIELDS: [(&str, usize); 8] = [
    ("nodes", 32),
    ("base", 32),
    ("k", 8),
    ("max_radius2", 64),
    ("disc_lim", 64),
    ("ff_en", 1),
    ("scale_mant", 16),
    ("scale_exp", 8),
];
/// Width of `pg_map_cfg_t`.
pub const MAP_CFG_W: usize = 225;
/// Width of `pg_cfg_t` (global map in the low half).
pub const CFG_W: usize = 2 * MAP_CFG_W;

/// Errors building a configuration.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum ConfigError {
    #[error("k = {0} exceeds the processor's list capacity K_MAX = {K_MAX}")]
    K(usize),
    #[error("map of {0} nodes does not fit the 32-bit node counter")]
    Nodes(u64),
    #[error("map base {0:#x} is not 16-byte aligned")]
    Align(u32),
}

impl PgMapConfig {
    /// The configuration of one map at byte `base` of the unified memory, with the default
    /// normal checks (front-facing, disc of 64/256 of the radius) that the functional gatherer
    /// uses.
    pub fn from_map(map: &ImageMap<'_>, base: u32) -> Result<PgMapConfig, ConfigError> {
        if map.k > K_MAX {
            return Err(ConfigError::K(map.k));
        }
        if base % 16 != 0 {
            return Err(ConfigError::Align(base));
        }
        let nodes =
            u32::try_from(map.view.len()).map_err(|_| ConfigError::Nodes(map.view.len()))?;
        let check = NormalCheck::default();
        let disc_lim = match check.disc_q8 {
            Some(d) => u64::from(d) * u64::from(map.max_radius) * Q14_ONE as u64,
            None => u64::MAX,
        };
        Ok(PgMapConfig {
            nodes,
            base,
            k: map.k as u8,
            max_radius2: u64::from(map.max_radius) * u64::from(map.max_radius),
            disc_lim,
            ff_en: check.front_facing,
            scale: map.scale,
        })
    }

    fn values(&self) -> [u64; 8] {
        [
            self.nodes.into(),
            self.base.into(),
            self.k.into(),
            self.max_radius2,
            self.disc_lim,
            self.ff_en.into(),
            self.scale.mant.to_bits().into(),
            u64::from(self.scale.exp as u8),
        ]
    }
}

/// The processor's configuration (`pg_cfg_t`): the indirect (global) map for final-gather and
/// IS/Ravg jobs, the caustic map for caustic jobs. The field is `indirect`, not `global`, which
/// is a SystemVerilog keyword.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize)]
pub struct PgConfig {
    pub indirect: PgMapConfig,
    /// `nodes = 0` when the scene has no caustic map (caustic jobs then answer zeros).
    pub caustic: PgMapConfig,
}

impl PgConfig {
    /// From the functional gatherer's maps: the global image at byte 0 of the unified memory,
    /// the caustic image (if any) at `caustic_base`.
    pub fn from_maps(
        global: &ImageMap<'_>,
        caustic: Option<&ImageMap<'_>>,
        caustic_base: u32,
    ) -> Result<PgConfig, ConfigError> {
        Ok(PgConfig {
            indirect: PgMapConfig::from_map(global, 0)?,
            caustic: match caustic {
                Some(m) => PgMapConfig::from_map(m, caustic_base)?,
                None => PgMapConfig {
                    base: caustic_base,
                    ..PgMapConfig::default()
                },
            },
        })
    }

    /// The `pg_cfg_t` bits as 32-bit words, LSB first (global map in bits `224:0`).
    pub fn to_words(&self) -> Vec<u32> {
        let mut w = vec![0u32; CFG_W.div_ceil(32)];
        let mut at = 0;
        for m in [&self.indirect, &self.caustic] {
            for ((_, width), v) in MAP_CFG_FIELDS.iter().zip(m.values()) {
                crate::sim::set_bits(&mut w, at, *width, v);
                at += width;
            }
        }
        w
    }
}

/// The text of `rtl/pm_pg_pkg.sv`: list and stack sizes, job kinds, `pg_cfg_t`, the sine ROM,
/// the reciprocal LUT, the phi sector boundaries, the luminance weights and the shared helper
/// functions. Self-contained (it does not import `pm_pkg`).
pub fn sv_package(params: &Params) -> String {
    let mut o = String::new();
    o.push_str(
        "// Generated by `pmsim gen-rtl` from model/src/gatherer/processor/config.rs and
// model/src/gatherer/datapath.rs. Do not edit: change the Rust side and regenerate; the test
// `generated_rtl_is_fresh` fails while this file is stale.
//
// The photon processor's parameters, configuration type and datapath tables (seed section
// 7.3.4; docs/gatherer.md, \"Datapath\" and \"Processor\").
/* verilator lint_off UNUSEDPARAM */
package pm_pg_pkg;

",
    );
    let lp = [
        ("K_MAX", K_MAX),
        ("STACK_DEPTH", STACK_DEPTH),
        ("PG_LIST_ROW", LIST_ROW),
        ("PG_LIST_BANKS", LIST_BANKS),
        ("PG_MEM_ID_W", PG_MEM_ID_W),
        ("PG_THREADS", PG_THREADS),
        ("JOB_W", job_width(params)),
        ("PG_CJ_THETA", params.c_j_theta),
        ("PG_CJ_PHI", params.c_j_phi),
        ("PG_CJ", params.c_j()),
        ("RECIP_BITS", datapath::RECIP_BITS as usize),
        ("SIN_ROM_LEN", datapath::SIN_ROM_LEN),
        ("PG_MAP_CFG_W", MAP_CFG_W),
        ("PG_CFG_W", CFG_W),
        ("PG_MSHR_ID_W", PG_MSHR_ID_W),
    ];
    for (n, v) in lp {
        let _ = writeln!(o, "  localparam int unsigned {n:<12} = {v};");
    }
    o.push_str(
        "
  typedef enum logic [1:0] {
    PG_JOB_FG      = 2'd0,
    PG_JOB_CAUSTIC = 2'd1,
    PG_JOB_IS_RAVG = 2'd2
  } pg_job_kind_e;

  // One map's configuration (PgMapConfig).
  typedef struct packed {
",
    );
    let mut off = MAP_CFG_W;
    for (name, width) in MAP_CFG_FIELDS.iter().rev() {
        off -= width;
        let ty = if *width == 1 {
            "logic".to_string()
        } else {
            format!("logic [{}:0]", width - 1)
        };
        let _ = writeln!(
            o,
            "    {ty:<13} {:<12} // [{}:{off}]",
            format!("{name};"),
            off + width - 1
        );
    }
    let _ = writeln!(
        o,
        "  }} pg_map_cfg_t; // {MAP_CFG_W} bits\n\n  typedef struct packed {{\n    pg_map_cfg_t caustic; // [{}:{MAP_CFG_W}]\n    pg_map_cfg_t indirect; // [{}:0]\n  }} pg_cfg_t; // {CFG_W} bits\n",
        CFG_W - 1,
        MAP_CFG_W - 1
    );
    let table = |o: &mut String, decl: &str, vals: &[String]| {
        let _ = writeln!(o, "  {decl} = '{{");
        for chunk in vals.chunks(8) {
            let _ = writeln!(o, "    {},", chunk.join(", "));
        }
        // Remove the last comma.
        o.truncate(o.len() - 2);
        o.push_str("\n  };\n\n");
    };
    o.push_str("  // sin(i pi / 4096) in Q1.14, i = 0..2048 (datapath::sin_rom).\n");
    let rom: Vec<String> = datapath::sin_rom()
        .iter()
        .map(|v| format!("15'd{v}"))
        .collect();
    table(
        &mut o,
        "localparam logic [14:0] SIN_ROM [SIN_ROM_LEN]",
        &rom,
    );
    o.push_str("  // fp16(1 / (1 + (i + 0.5) / 1024)), i = 0..1023 (datapath::recip_lut).\n");
    let lut: Vec<String> = datapath::recip_lut()
        .iter()
        .map(|v| format!("16'h{:04x}", v.to_bits()))
        .collect();
    table(
        &mut o,
        "localparam logic [15:0] RECIP_LUT [2**RECIP_BITS]",
        &lut,
    );
    let b = datapath::phi_boundaries(params.c_j_phi);
    let sv = |v: i32| {
        if v < 0 {
            format!("-16'sd{}", -v)
        } else {
            format!("16'sd{v}")
        }
    };
    o.push_str("  // Phi sector boundary vectors (cos, sin)(2 pi c / C_J_PHI) in Q1.14.\n");
    table(
        &mut o,
        "localparam logic signed [15:0] PHI_BX [PG_CJ_PHI]",
        &b.iter().map(|v| sv(v[0])).collect::<Vec<_>>(),
    );
    table(
        &mut o,
        "localparam logic signed [15:0] PHI_BY [PG_CJ_PHI]",
        &b.iter().map(|v| sv(v[1])).collect::<Vec<_>>(),
    );
    o.push_str(
        "  // A photon record's direction code in Q1.14 (datapath::photon_angles_q14): sin and cos
  // of theta = t pi / 128 and of phi = p 2 pi / 128, t, p = 0..127: the sine ROM at the
  // exact angles 32 t and 64 p.\n",
    );
    let ang: Vec<[i32; 4]> = (0..128u8)
        .map(|c| datapath::photon_angles_q14(c, c))
        .collect();
    for (name, i) in [
        ("PDIR_SIN_T", 0),
        ("PDIR_COS_T", 1),
        ("PDIR_SIN_P", 2),
        ("PDIR_COS_P", 3),
    ] {
        table(
            &mut o,
            &format!("localparam logic signed [15:0] {name} [128]"),
            &ang.iter().map(|a| sv(a[i])).collect::<Vec<_>>(),
        );
    }
    o.push_str(&sv_record_addr());
    let l = datapath::luma16();
    let _ = writeln!(
        o,
        "  // Luminance weights 0.2126, 0.7152, 0.0722 as fp16.\n  localparam logic [15:0] LUMA_R = 16'h{:04x};\n  localparam logic [15:0] LUMA_G = 16'h{:04x};\n  localparam logic [15:0] LUMA_B = 16'h{:04x};\n",
        l[0].to_bits(),
        l[1].to_bits(),
        l[2].to_bits()
    );
    o.push_str(
        "  // NaN and negative values -> +0, +inf -> 65504 (datapath::clamp_nonneg).
  function automatic logic [15:0] clamp_nonneg(input logic [15:0] x);
    if (x[15] || (x[14:10] == 5'h1f && x[9:0] != '0)) begin
      return 16'h0000;
    end else if (x[14:10] == 5'h1f) begin
      return 16'h7bff;
    end
    return x;
  endfunction

  // sin(a pi / 4096) in Q1.14 from the quarter-wave ROM (datapath::sin_q14).
  function automatic logic signed [15:0] sin_q14(input logic [12:0] a);
    logic [11:0] r;
    logic [14:0] v;
    r = {1'b0, a[10:0]};
    v = a[11] ? SIN_ROM[12'd2048 - r] : SIN_ROM[r];
    return a[12] ? -$signed({1'b0, v}) : $signed({1'b0, v});
  endfunction

  function automatic logic signed [15:0] cos_q14(input logic [12:0] a);
    return sin_q14(a + 13'd2048);
  endfunction

  // round_q14(a * b) = (a b + 2^13) >>> 14 (datapath::mul_q14).
  function automatic logic signed [15:0] mul_q14(input logic signed [15:0] a,
                                                 input logic signed [15:0] b);
    /* verilator lint_off UNUSEDSIGNAL */
    logic signed [31:0] p;
    /* verilator lint_on UNUSEDSIGNAL */
    p = (32'(a) * 32'(b) + 32'sd8192) >>> 14;
    return p[15:0];
  endfunction

  // round_q14 of a three-term dot product (datapath::dot_q14).
  function automatic logic signed [31:0] dot_q14(input logic signed [15:0] a0,
                                                 input logic signed [15:0] a1,
                                                 input logic signed [15:0] a2,
                                                 input logic signed [15:0] b0,
                                                 input logic signed [15:0] b1,
                                                 input logic signed [15:0] b2);
    logic signed [35:0] s;
    s = 36'(a0) * 36'(b0) + 36'(a1) * 36'(b1) + 36'(a2) * 36'(b2) + 36'sd8192;
    return 32'(s >>> 14);
  endfunction

endpackage : pm_pg_pkg
/* verilator lint_on UNUSEDPARAM */
",
    );
    o
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn field_widths_add_up() {
        assert_eq!(MAP_CFG_FIELDS.iter().map(|f| f.1).sum::<usize>(), MAP_CFG_W);
        assert_eq!(job_width(&Params::HARDWARE), 218);
    }
}
