//! Recorded packet streams (docs/streams.md): the five unit boundaries of the architecture whose
//! packets (seed Tables 7.2-7.6) can be recorded, and their files: every packet that crossed a
//! unit boundary in a `--numerics packet` render, per tile and in the order the untimed flow
//! produced it, as JSON lines, beside the photon-map memory images. The RTL co-simulation
//! (`testbench/src/cosim/`) replays them; `link.rs` records them.

use crate::catalog;
use crate::packet::{load, PacketBits};
use crate::scene::Scene;
use serde::{Deserialize, Serialize};
use std::fmt::Write as _;
use std::io::Write as _;
use std::path::Path;

/// A unit boundary whose packets can be recorded (docs/streams.md).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Stream {
    /// Ray caster -> controller, Table 7.2.
    RcCtrl,
    /// Controller -> photon gatherer, Table 7.4 (the `pg_req` bus).
    CtrlPg,
    /// Controller -> ray caster, Table 7.5.
    CtrlRc,
    /// Ray caster -> photon gatherer, Table 7.3.
    RcPg,
    /// Photon gatherer -> controller, Table 7.6 (the `pg_res` bus).
    PgCtrl,
}

impl Stream {
    pub const ALL: [Stream; 5] = [
        Stream::RcCtrl,
        Stream::CtrlPg,
        Stream::CtrlRc,
        Stream::RcPg,
        Stream::PgCtrl,
    ];

    /// File stem of the stream's recording.
    pub fn name(self) -> &'static str {
        match self {
            Stream::RcCtrl => "rc_to_ctrl",
            Stream::CtrlPg => "ctrl_to_pg",
            Stream::CtrlRc => "ctrl_to_rc",
            Stream::RcPg => "rc_to_pg",
            Stream::PgCtrl => "pg_to_ctrl",
        }
    }
}

/// One recorded packet: its stream and its bits (the variant's own length; a bus stream is
/// zero-extended to the bus width when written).
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Recorded {
    pub stream: Stream,
    pub bits: crate::packet::PacketBits,
}

/// The packets of one tile in the order the untimed flow produced them, when recording.
pub type Log = Option<Vec<Recorded>>;

/// One line of a stream file.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct Line {
    /// Tile index, row-major over the image.
    pub tile: u32,
    /// Position of the packet in its tile's stream.
    pub seq: u64,
    /// The packet's name in the catalogue (for a bus, the variant its type code selects).
    pub packet: String,
    /// Width of the recorded word: the packet's, or the bus's for `ctrl_to_pg`/`pg_to_ctrl`.
    pub width: usize,
    /// The word in hex, most significant digit first, `ceil(width / 4)` digits.
    pub hex: String,
}

/// The recording's description.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Manifest {
    pub format: String,
    pub scene: String,
    pub tiles: u32,
    pub c_j_theta: usize,
    pub c_j_phi: usize,
    /// The run's kNN size and maximum gather radius (scene units): what the photon gatherer
    /// must be configured with to answer these requests as the render did.
    pub k: u32,
    pub max_radius: f64,
    /// (stream file stem, table, word width)
    pub streams: Vec<(String, String, usize)>,
    /// Photon-map images: (map, file).
    pub maps: Vec<(String, String)>,
}

fn width(stream: Stream, p: &crate::params::Params) -> usize {
    let find = |n: &str| catalog::find(p, n).map_or(0, |l| l.bits);
    let bus = |n: &str| {
        catalog::buses(p)
            .into_iter()
            .find(|b| b.name == n)
            .map_or(0, |b| b.bits)
    };
    match stream {
        Stream::RcCtrl => find("rc_eye_result"),
        Stream::CtrlPg => bus("pg_req"),
        Stream::CtrlRc => find("ctrl_fg_ray"),
        Stream::RcPg => find("rc_fg_hit"),
        Stream::PgCtrl => bus("pg_res"),
    }
}

fn table(stream: Stream) -> &'static str {
    match stream {
        Stream::RcCtrl => "7.2",
        Stream::CtrlPg => "7.4",
        Stream::CtrlRc => "7.5",
        Stream::RcPg => "7.3",
        Stream::PgCtrl => "7.6",
    }
}

fn packet_name(stream: Stream, bits: &PacketBits) -> &'static str {
    match stream {
        Stream::RcCtrl => "rc_eye_result",
        Stream::CtrlRc => "ctrl_fg_ray",
        Stream::RcPg => "rc_fg_hit",
        Stream::CtrlPg => match load(bits, 1, 1) {
            0 => "ctrl_pg_caustic",
            _ => "ctrl_pg_is_ravg",
        },
        Stream::PgCtrl => match load(bits, 1, 2) {
            0 => "pg_res_fg",
            1 => "pg_res_caustic",
            _ => "pg_res_is_ravg",
        },
    }
}

/// Hex of `bits` zero-extended to `width`, most significant digit first.
pub fn to_hex(bits: &PacketBits, width: usize) -> String {
    let digits = width.div_ceil(4).max(1);
    let mut s = String::with_capacity(digits);
    for d in (0..digits).rev() {
        let lo = d * 4;
        let n = (lo..(lo + 4).min(width))
            .map(|b| (bits.get(b).is_some_and(|x| *x) as u32) << (b - lo))
            .sum::<u32>();
        let _ = write!(s, "{n:x}");
    }
    s
}

/// Parse a line's hex back into `width` bits.
pub fn from_hex(hex: &str, width: usize) -> Option<PacketBits> {
    let mut bits = PacketBits::repeat(false, width);
    for (i, c) in hex.chars().rev().enumerate() {
        let v = c.to_digit(16)?;
        for k in 0..4 {
            let b = i * 4 + k;
            if v >> k & 1 == 1 {
                if b >= width {
                    return None;
                }
                bits.set(b, true);
            }
        }
    }
    Some(bits)
}

/// Write the streams of `logs` (one per tile) and the map images into `dir`.
pub fn write(
    dir: &Path,
    scene: &Scene,
    logs: &[Vec<Recorded>],
    global: &[u8],
    caustic: Option<&[u8]>,
) -> std::io::Result<()> {
    std::fs::create_dir_all(dir)?;
    let params = scene.run().energy_table;
    for stream in Stream::ALL {
        let w = width(stream, &params);
        let f = std::fs::File::create(dir.join(format!("{}.jsonl", stream.name())))?;
        let mut out = std::io::BufWriter::new(f);
        for (tile, log) in logs.iter().enumerate() {
            for (seq, r) in log.iter().filter(|r| r.stream == stream).enumerate() {
                let line = Line {
                    tile: tile as u32,
                    seq: seq as u64,
                    packet: packet_name(stream, &r.bits).to_string(),
                    width: w,
                    hex: to_hex(&r.bits, w),
                };
                serde_json::to_writer(&mut out, &line)?;
                out.write_all(b"\n")?;
            }
        }
        out.flush()?;
    }
    std::fs::write(dir.join("global.pmkd"), global)?;
    let mut maps = vec![("global".to_string(), "global.pmkd".to_string())];
    if let Some(c) = caustic {
        std::fs::write(dir.join("caustic.pmkd"), c)?;
        maps.push(("caustic".into(), "caustic.pmkd".into()));
    }
    let manifest = Manifest {
        format: "pmsim-streams-1".into(),
        scene: scene.file().to_string(),
        tiles: logs.len() as u32,
        c_j_theta: params.c_j_theta,
        c_j_phi: params.c_j_phi,
        k: scene.run().k,
        max_radius: scene.run().max_radius,
        streams: Stream::ALL
            .iter()
            .map(|&s| {
                (
                    s.name().to_string(),
                    table(s).to_string(),
                    width(s, &params),
                )
            })
            .collect(),
        maps,
    };
    std::fs::write(
        dir.join("manifest.json"),
        serde_json::to_string_pretty(&manifest)?,
    )
}
