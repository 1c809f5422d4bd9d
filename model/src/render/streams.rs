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
use std::path::{Path, PathBuf};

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

/// The recording's description (`manifest.json`; docs/streams.md "Manifest").
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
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
    /// Photon-map images.
    pub maps: Vec<MapFile>,
}

/// One photon-map image of a recording, with its length and checksum.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MapFile {
    /// `global` or `caustic`.
    pub map: String,
    /// File name inside the recording (no directories).
    pub file: String,
    pub bytes: u64,
    /// FNV-1a (64 bits) of the file's bytes, 16 hex digits.
    pub fnv1a64: String,
}

/// The manifest's `format`.
pub const FORMAT: &str = "pmsim-streams-2";
/// Longest line of a stream file (bytes, without the newline): the widest word (the 539-bit
/// `pg_res` bus, 135 digits) and its fields fit in a quarter of it.
pub const MAX_LINE: usize = 1024;
/// Most tiles a manifest may declare: a 16384 x 16384 image (the largest `--size`) in
/// 16 x 16 tiles. (Smaller tiles of such an image are more, and are refused when recording.)
pub const MAX_TILES: u32 = 1 << 20;
/// Largest photon-map image a manifest may declare (bytes).
pub const MAX_MAP_BYTES: u64 = 1 << 32;
/// Largest `max_radius` (scene units) a manifest may declare: the position format's range
/// (docs/formats.md) is far smaller, so anything above is corruption.
pub const MAX_RADIUS_LIMIT: f64 = 1e9;
/// Largest manifest (bytes).
const MAX_MANIFEST: u64 = 1 << 20;

/// FNV-1a, 64 bits: the checksum of a map image in the manifest.
pub fn fnv1a64(bytes: &[u8]) -> u64 {
    bytes.iter().fold(0xcbf2_9ce4_8422_2325, |h, &b| {
        (h ^ u64::from(b)).wrapping_mul(0x0000_0100_0000_01b3)
    })
}

/// Why a recording does not load (docs/streams.md says what is checked). Every message names
/// the file, and for a stream line its line number and field.
#[derive(Debug, thiserror::Error)]
pub enum StreamsError {
    /// A file that cannot be opened or read.
    #[error("reading {}", path.display())]
    Io {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    /// The manifest is not the documented format, or a value is out of its range.
    #[error("{}: {msg}", path.display())]
    Manifest { path: PathBuf, msg: String },
    /// A stream line breaks a rule.
    #[error("{}:{line}: {field}: {msg}", path.display())]
    Line {
        path: PathBuf,
        line: usize,
        field: &'static str,
        msg: String,
    },
    /// A stream that disagrees with another (counts, tags) or a whole file's rule.
    #[error("{}: {msg}", path.display())]
    Stream { path: PathBuf, msg: String },
    /// A photon-map image that does not match the manifest or does not parse.
    #[error("{}: {msg}", path.display())]
    Map { path: PathBuf, msg: String },
}

/// A text file's lines, each at most `max` bytes (without the newline), numbered from 1. A
/// longer line is an error naming the file and line, read no further than `max + 1` bytes,
/// so a file without newlines costs no more memory than one line.
pub fn bounded_lines<R: std::io::BufRead>(
    mut r: R,
    path: &Path,
    max: usize,
) -> impl Iterator<Item = Result<(usize, String), StreamsError>> {
    use std::io::BufRead as _;
    let mut n = 0usize;
    let mut done = false;
    let path = path.to_path_buf();
    std::iter::from_fn(move || {
        if done {
            return None;
        }
        n += 1;
        let mut buf = Vec::new();
        let io = |source| StreamsError::Io {
            path: path.clone(),
            source,
        };
        let got = match std::io::Read::take(&mut r, max as u64 + 2).read_until(b'\n', &mut buf) {
            Ok(g) => g,
            Err(e) => {
                done = true;
                return Some(Err(io(e)));
            }
        };
        if got == 0 {
            done = true;
            return None;
        }
        if buf.last() == Some(&b'\n') {
            buf.pop();
            if buf.last() == Some(&b'\r') {
                buf.pop();
            }
        } else if buf.len() > max {
            done = true;
        }
        if buf.len() > max {
            done = true;
            return Some(Err(StreamsError::Line {
                path: path.clone(),
                line: n,
                field: "line",
                msg: format!("longer than {max} bytes"),
            }));
        }
        match String::from_utf8(buf) {
            Ok(s) => Some(Ok((n, s))),
            Err(_) => {
                done = true;
                Some(Err(StreamsError::Line {
                    path: path.clone(),
                    line: n,
                    field: "line",
                    msg: "not UTF-8 text".into(),
                }))
            }
        }
    })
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

/// Write `bytes` to `path` atomically: into a temporary file beside it, then renamed, so an
/// interrupted run leaves the old file or the new one, never half of one.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> std::io::Result<()> {
    let tmp = tmp_path(path);
    std::fs::write(&tmp, bytes)?;
    std::fs::rename(&tmp, path)
}

/// The temporary name of `path` for [`write_atomic`].
/// (A hidden prefix keeps the extension, which image writers go by.)
pub fn tmp_path(path: &Path) -> PathBuf {
    let mut name = std::ffi::OsString::from(format!(".pmsim-tmp-{}-", std::process::id()));
    name.push(path.file_name().unwrap_or_default());
    path.with_file_name(name)
}

/// Write the streams of `logs` (one per tile) and the map images into `dir`; every file
/// atomically, the manifest last (a recording without a manifest does not load).
pub fn write(
    dir: &Path,
    scene: &Scene,
    logs: &[Vec<Recorded>],
    global: &[u8],
    caustic: Option<&[u8]>,
) -> std::io::Result<()> {
    if logs.len() > MAX_TILES as usize {
        return Err(std::io::Error::new(
            std::io::ErrorKind::InvalidInput,
            format!(
                "{} tiles: a recording holds at most {MAX_TILES} (use larger tiles or a \
                 smaller --size)",
                logs.len()
            ),
        ));
    }
    std::fs::create_dir_all(dir)?;
    let manifest_path = dir.join("manifest.json");
    match std::fs::remove_file(&manifest_path) {
        Err(e) if e.kind() != std::io::ErrorKind::NotFound => return Err(e),
        _ => {}
    }
    let params = scene.run().energy_table;
    for stream in Stream::ALL {
        let w = width(stream, &params);
        let path = dir.join(format!("{}.jsonl", stream.name()));
        let tmp = tmp_path(&path);
        let f = std::fs::File::create(&tmp)?;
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
        drop(out);
        std::fs::rename(&tmp, &path)?;
    }
    let mut maps = Vec::new();
    for (name, img) in [("global", Some(global)), ("caustic", caustic)] {
        let Some(img) = img else { continue };
        let file = format!("{name}.pmkd");
        write_atomic(&dir.join(&file), img)?;
        maps.push(MapFile {
            map: name.into(),
            file,
            bytes: img.len() as u64,
            fnv1a64: format!("{:016x}", fnv1a64(img)),
        });
    }
    if caustic.is_none() {
        // A caustic image of an earlier recording into the same folder is not this run's.
        match std::fs::remove_file(dir.join("caustic.pmkd")) {
            Err(e) if e.kind() != std::io::ErrorKind::NotFound => return Err(e),
            _ => {}
        }
    }
    let manifest = Manifest {
        format: FORMAT.into(),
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
    write_atomic(
        &manifest_path,
        serde_json::to_string_pretty(&manifest)?.as_bytes(),
    )
}

/// A recording as read and checked by [`read`].
#[derive(Clone, Debug)]
pub struct Recording {
    pub dir: PathBuf,
    pub manifest: Manifest,
    /// The energy-table configuration the words are laid out for (from the manifest).
    pub params: crate::params::Params,
    /// Per stream, every word in file order with its tile.
    pub words: std::collections::BTreeMap<Stream, Vec<(u32, PacketBits)>>,
    /// The photon-map images, by map name (`global` always, `caustic` if recorded).
    pub maps: std::collections::BTreeMap<String, Vec<u8>>,
}

impl Recording {
    /// The words of `stream` per tile, `manifest.tiles` entries.
    pub fn per_tile(&self, stream: Stream) -> Vec<Vec<&PacketBits>> {
        let mut t: Vec<Vec<&PacketBits>> = vec![Vec::new(); self.manifest.tiles as usize];
        for (tile, bits) in &self.words[&stream] {
            t[*tile as usize].push(bits);
        }
        t
    }
}

fn manifest_err(path: &Path, msg: impl Into<String>) -> StreamsError {
    StreamsError::Manifest {
        path: path.to_path_buf(),
        msg: msg.into(),
    }
}

/// Read a file of at most `max` bytes (its length is checked before it is read).
fn read_limited(path: &Path, max: u64) -> Result<Vec<u8>, StreamsError> {
    let io = |source| StreamsError::Io {
        path: path.to_path_buf(),
        source,
    };
    let f = std::fs::File::open(path).map_err(io)?;
    let len = f.metadata().map_err(io)?.len();
    if len > max {
        return Err(StreamsError::Map {
            path: path.to_path_buf(),
            msg: format!("{len} bytes, more than the limit of {max}"),
        });
    }
    let mut v = Vec::with_capacity(len as usize);
    std::io::Read::read_to_end(&mut std::io::Read::take(f, max + 1), &mut v).map_err(io)?;
    Ok(v)
}

/// Check the manifest's values (docs/streams.md "Manifest").
fn check_manifest(path: &Path, m: &Manifest) -> Result<crate::params::Params, StreamsError> {
    let bad = |msg: String| Err(manifest_err(path, msg));
    if m.format != FORMAT {
        return bad(format!(
            "format: `{}` is not `{FORMAT}` (re-record with this pmsim: `pmsim render SCENE \
             --record DIR`)",
            m.format
        ));
    }
    if m.tiles == 0 || m.tiles > MAX_TILES {
        return bad(format!("tiles: {} is not 1..={MAX_TILES}", m.tiles));
    }
    let params = crate::params::Params {
        c_j_theta: m.c_j_theta,
        c_j_phi: m.c_j_phi,
    };
    if m.c_j_theta == 0 || m.c_j_phi == 0 {
        return bad(format!(
            "c_j_theta, c_j_phi: {} x {} has no energy-table cell",
            m.c_j_theta, m.c_j_phi
        ));
    }
    if let Err(e) = params.validate() {
        return bad(format!("c_j_theta, c_j_phi: {e}"));
    }
    let k_max = crate::gatherer::config::K_MAX as u32;
    if m.k == 0 || m.k > k_max {
        return bad(format!(
            "k: {} is not 1..={k_max} (the gatherer's kNN limit)",
            m.k
        ));
    }
    if !(m.max_radius.is_finite() && m.max_radius > 0.0 && m.max_radius <= MAX_RADIUS_LIMIT) {
        return bad(format!(
            "max_radius: {} is not a positive number up to {MAX_RADIUS_LIMIT:e}",
            m.max_radius
        ));
    }
    let want: Vec<(String, String, usize)> = Stream::ALL
        .iter()
        .map(|&s| (s.name().into(), table(s).into(), width(s, &params)))
        .collect();
    if m.streams != want {
        return bad(format!(
            "streams: {:?} is not the documented list {:?} for a {} x {} energy table",
            m.streams, want, m.c_j_theta, m.c_j_phi
        ));
    }
    let mut names: Vec<&str> = m.maps.iter().map(|f| f.map.as_str()).collect();
    names.sort_unstable();
    if names != ["global"] && names != ["caustic", "global"] {
        return bad(format!(
            "maps: {names:?} must be `global` and optionally `caustic`, each once"
        ));
    }
    for f in &m.maps {
        let want = format!("{}.pmkd", f.map);
        if f.file != want {
            return bad(format!(
                "maps: map `{}` is in `{}`, not `{want}`",
                f.map, f.file
            ));
        }
        if f.bytes > MAX_MAP_BYTES {
            return bad(format!(
                "maps: `{}` declares {} bytes, more than {MAX_MAP_BYTES}",
                f.file, f.bytes
            ));
        }
        if f.fnv1a64.len() != 16 || !f.fnv1a64.bytes().all(|c| c.is_ascii_hexdigit()) {
            return bad(format!(
                "maps: `{}`: fnv1a64 `{}` is not 16 hex digits",
                f.file, f.fnv1a64
            ));
        }
    }
    Ok(params)
}

/// Read the manifest of `dir`, checked.
pub fn read_manifest(dir: &Path) -> Result<(Manifest, crate::params::Params), StreamsError> {
    let path = dir.join("manifest.json");
    let text = read_limited(&path, MAX_MANIFEST).map_err(|e| match e {
        StreamsError::Map { path, msg } => StreamsError::Manifest { path, msg },
        e => e,
    })?;
    let m: Manifest = serde_json::from_slice(&text)
        .map_err(|e| manifest_err(&path, format!("not a pmsim-streams manifest: {e}")))?;
    let p = check_manifest(&path, &m)?;
    Ok((m, p))
}

/// A JSON object's fields, checked one by one (each error names its field).
struct Fields<'a> {
    path: &'a Path,
    line: usize,
    obj: serde_json::Map<String, serde_json::Value>,
}

impl Fields<'_> {
    fn err(&self, field: &'static str, msg: impl Into<String>) -> StreamsError {
        StreamsError::Line {
            path: self.path.to_path_buf(),
            line: self.line,
            field,
            msg: msg.into(),
        }
    }
    fn uint(&self, field: &'static str, max: u64) -> Result<u64, StreamsError> {
        match self.obj.get(field) {
            None => Err(self.err(field, "missing")),
            Some(v) => match v.as_u64() {
                Some(n) if n <= max => Ok(n),
                _ => Err(self.err(field, format!("{v} is not an integer in 0..={max}"))),
            },
        }
    }
    fn string(&self, field: &'static str) -> Result<&str, StreamsError> {
        match self.obj.get(field) {
            None => Err(self.err(field, "missing")),
            Some(serde_json::Value::String(s)) => Ok(s),
            Some(v) => Err(self.err(field, format!("{v} is not a string"))),
        }
    }
}

/// Check one line of `stream` and return its tile, seq and word.
fn check_line(
    path: &Path,
    n: usize,
    text: &str,
    stream: Stream,
    m: &Manifest,
    params: &crate::params::Params,
    w: usize,
) -> Result<(u32, u64, PacketBits), StreamsError> {
    let obj = match serde_json::from_str::<serde_json::Value>(text) {
        Ok(serde_json::Value::Object(o)) => o,
        Ok(_) => {
            return Err(StreamsError::Line {
                path: path.to_path_buf(),
                line: n,
                field: "line",
                msg: "not a JSON object".into(),
            })
        }
        Err(e) => {
            return Err(StreamsError::Line {
                path: path.to_path_buf(),
                line: n,
                field: "line",
                msg: format!("not JSON: {e}"),
            })
        }
    };
    let f = Fields { path, line: n, obj };
    if let Some(k) = f
        .obj
        .keys()
        .find(|k| !["tile", "seq", "packet", "width", "hex"].contains(&k.as_str()))
    {
        let k = k.clone();
        return Err(f.err("line", format!("unknown field `{k}`")));
    }
    let tile = f.uint("tile", u64::from(m.tiles) - 1)? as u32;
    let seq = f.uint("seq", u64::MAX)?;
    let width = f.uint("width", u64::MAX)?;
    if width != w as u64 {
        return Err(f.err(
            "width",
            format!("{width}: the {} stream's words are {w} bits", stream.name()),
        ));
    }
    let hex = f.string("hex")?;
    let digits = w.div_ceil(4);
    if hex.len() != digits {
        return Err(f.err(
            "hex",
            format!("{} digits, a {w}-bit word has exactly {digits}", hex.len()),
        ));
    }
    if !hex
        .bytes()
        .all(|c| c.is_ascii_digit() || (b'a'..=b'f').contains(&c))
    {
        return Err(f.err("hex", "not lowercase hex digits"));
    }
    let bits =
        from_hex(hex, w).ok_or_else(|| f.err("hex", format!("sets bits above the word's {w}")))?;
    let packet = f.string("packet")?;
    let want = packet_name(stream, &bits);
    if packet != want {
        return Err(f.err(
            "packet",
            format!("`{packet}`, but the word is a `{want}` (its type code)"),
        ));
    }
    let checked = match stream {
        Stream::CtrlPg => crate::catalog::validate(params, "pg_req", &bits),
        Stream::PgCtrl => crate::catalog::validate(params, "pg_res", &bits),
        _ => crate::catalog::validate(params, want, &bits),
    };
    checked.map_err(|e| f.err("hex", format!("not a valid `{want}`: {e}")))?;
    Ok((tile, seq, bits))
}

/// Read a stream file: every line checked, tiles non-decreasing, `seq` counting from 0 in
/// each tile.
fn read_stream(
    dir: &Path,
    stream: Stream,
    m: &Manifest,
    params: &crate::params::Params,
) -> Result<Vec<(u32, PacketBits)>, StreamsError> {
    let path = dir.join(format!("{}.jsonl", stream.name()));
    let f = std::fs::File::open(&path).map_err(|source| StreamsError::Io {
        path: path.clone(),
        source,
    })?;
    let mut out = Vec::new();
    let mut at: Option<(u32, u64)> = None;
    // The word width of the stream, once (a layout is built from the catalogue).
    let w = width(stream, params);
    for l in bounded_lines(std::io::BufReader::new(f), &path, MAX_LINE) {
        let (n, text) = l?;
        let (tile, seq, bits) = check_line(&path, n, &text, stream, m, params, w)?;
        let want_seq = match at {
            Some((t, s)) if t == tile => s + 1,
            Some((t, _)) if t > tile => {
                return Err(StreamsError::Line {
                    path,
                    line: n,
                    field: "tile",
                    msg: format!("{tile} after tile {t}: lines are sorted by tile"),
                })
            }
            _ => 0,
        };
        if seq != want_seq {
            return Err(StreamsError::Line {
                path,
                line: n,
                field: "seq",
                msg: format!("{seq}, expected {want_seq} (position in tile {tile})"),
            });
        }
        at = Some((tile, seq));
        out.push((tile, bits));
    }
    Ok(out)
}

/// The (tag, offset) of a final-gather hit or result word.
fn fg_key(stream: Stream, bits: &PacketBits, params: &crate::params::Params) -> Option<String> {
    use crate::packet::Family;
    match stream {
        Stream::RcPg => crate::packet::decode::<crate::ray_caster::packets::FgHit>(bits, params)
            .ok()
            .map(|h| format!("tag {} offset ({}, {})", h.tag, h.ofs.xo, h.ofs.yo)),
        _ => match crate::gatherer::packets::GatherResult::decode(bits, params) {
            Ok(crate::gatherer::packets::GatherResult::FinalGather(r)) => {
                Some(format!("tag {} offset ({}, {})", r.tag, r.ofs.xo, r.ofs.yo))
            }
            _ => None,
        },
    }
}

/// Read and check a whole recording (docs/streams.md "What a reader checks"): the manifest,
/// every line of the five streams, the gatherer's results against its requests (one result
/// per request in each tile, final-gather results in request order with the request's tag and
/// pixel), and each map image against its length and checksum and as an image.
pub fn read(dir: &Path) -> Result<Recording, StreamsError> {
    let (manifest, params) = read_manifest(dir)?;
    let mut words = std::collections::BTreeMap::new();
    for s in Stream::ALL {
        words.insert(s, read_stream(dir, s, &manifest, &params)?);
    }
    let rec_path = dir.join("pg_to_ctrl.jsonl");
    let count = |s: Stream| {
        let mut c = vec![0u64; manifest.tiles as usize];
        for (t, _) in &words[&s] {
            c[*t as usize] += 1;
        }
        c
    };
    let (fg, req, res) = (
        count(Stream::RcPg),
        count(Stream::CtrlPg),
        count(Stream::PgCtrl),
    );
    for t in 0..manifest.tiles as usize {
        if res[t] != fg[t] + req[t] {
            return Err(StreamsError::Stream {
                path: rec_path,
                msg: format!(
                    "tile {t}: {} results for {} final gathers (rc_to_pg) and {} requests \
                     (ctrl_to_pg)",
                    res[t], fg[t], req[t]
                ),
            });
        }
    }
    let hits = words[&Stream::RcPg].iter();
    let results = words[&Stream::PgCtrl]
        .iter()
        .filter(|(_, b)| load(b, 1, 2) == 0);
    for (k, ((th, h), (tr, r))) in hits.zip(results).enumerate() {
        let (a, b) = (
            fg_key(Stream::RcPg, h, &params),
            fg_key(Stream::PgCtrl, r, &params),
        );
        if th != tr || a != b {
            return Err(StreamsError::Stream {
                path: rec_path,
                msg: format!(
                    "final-gather result {k} (tile {tr}, {}) does not answer final gather {k} \
                     (tile {th}, {})",
                    b.unwrap_or_default(),
                    a.unwrap_or_default()
                ),
            });
        }
    }
    let mut maps = std::collections::BTreeMap::new();
    for f in &manifest.maps {
        let path = dir.join(&f.file);
        let bytes = read_limited(&path, f.bytes)?;
        let map_err = |msg: String| StreamsError::Map {
            path: path.clone(),
            msg,
        };
        if bytes.len() as u64 != f.bytes {
            return Err(map_err(format!(
                "{} bytes, the manifest says {}",
                bytes.len(),
                f.bytes
            )));
        }
        let sum = format!("{:016x}", fnv1a64(&bytes));
        if !sum.eq_ignore_ascii_case(&f.fnv1a64) {
            return Err(map_err(format!(
                "checksum fnv1a64 {sum}, the manifest says {} (the image changed after \
                 recording)",
                f.fnv1a64
            )));
        }
        crate::photon_map::MapView::parse(&bytes)
            .and_then(|v| v.records().map(|_| ()))
            .map_err(|e| map_err(format!("not a photon-map image: {e}")))?;
        maps.insert(f.map.clone(), bytes);
    }
    Ok(Recording {
        dir: dir.to_path_buf(),
        manifest,
        params,
        words,
        maps,
    })
}
