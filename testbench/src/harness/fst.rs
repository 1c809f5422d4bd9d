//! FST waveforms (`--fst DIR`, docs/waves.md): a finished VCD of either side, the Verilated
//! RTL's (`rtl.vcd`) or the model's (`model.vcd`, [`crate::harness::vcd::ModelVcd`]), rewritten as
//! FST with the `fst-writer` crate: the same scopes, names, widths, times and values, so the two
//! FST files of a run line up signal for signal as the VCDs do.
//!
//! Why a conversion and not Verilator's `--trace-fst`: Verilator builds a model for one trace
//! format, so FST on the RTL side would be a second Verilated build of every top (the longest
//! step of the build). The conversion reads the VCD once, streaming, and removes it.
//! Partners: `harness/vcd.rs` (the VCD writers and [`crate::harness::vcd::WaveArgs`]), the test
//! `testbench/tests/cosim_repro.rs` (FST files read back by an independent reader, `wellen`).

use crate::enums::EnumType;
use crate::error::Error;
use crate::gtkw::{self, StateNames};
use crate::harness::fst_attr;
use fst_writer::{
    FstFileType, FstInfo, FstScopeType, FstSignalId, FstSignalType, FstVarDirection, FstVarType,
};
use std::collections::{BTreeSet, HashMap};
use std::fs::File;
use std::io::BufReader;
use std::path::{Path, PathBuf};
use vcd::{Command, IdCode, ScopeItem, Value};

/// Bytes of value changes held in memory before a block is written.
const FLUSH_AT: usize = 16 << 20;

/// A VCD that cannot be rewritten: the file and the reason (line of the VCD where known).
fn bad(path: &Path, what: impl std::fmt::Display) -> Error {
    Error::Wave {
        path: path.to_path_buf(),
        msg: what.to_string(),
    }
}

/// `10^exponent` seconds per VCD tick: `$timescale 10ps` is 10 x 10^-12 = 10^-11.
fn exponent(ts: Option<(u32, vcd::TimescaleUnit)>) -> Option<i8> {
    use vcd::TimescaleUnit::*;
    let (mut factor, unit) = ts.unwrap_or((1, PS));
    let mut e: i8 = match unit {
        S => 0,
        MS => -3,
        US => -6,
        NS => -9,
        PS => -12,
        FS => -15,
    };
    while factor > 1 && factor % 10 == 0 {
        factor /= 10;
        e += 1;
    }
    (factor == 1).then_some(e)
}

fn var_type(t: vcd::VarType) -> FstVarType {
    use vcd::VarType as V;
    match t {
        V::Event => FstVarType::Event,
        V::Integer => FstVarType::Integer,
        V::Parameter => FstVarType::Parameter,
        V::Real => FstVarType::Real,
        V::Reg => FstVarType::Reg,
        V::Time => FstVarType::Time,
        V::String => FstVarType::GenericString,
        _ => FstVarType::Wire,
    }
}

fn scope_type(t: vcd::ScopeType) -> FstScopeType {
    use vcd::ScopeType as S;
    match t {
        S::Task => FstScopeType::Task,
        S::Function => FstScopeType::Function,
        S::Begin => FstScopeType::Begin,
        S::Fork => FstScopeType::Fork,
        _ => FstScopeType::Module,
    }
}

/// One signal of the FST: its id and width (VCD vectors omit leading zeros; FST wants all bits).
#[derive(Clone, Copy)]
struct Sig {
    id: FstSignalId,
    width: usize,
}

type Header = fst_writer::FstHeaderWriter<std::io::BufWriter<File>>;

/// Where a declaration is: the modules its scope may be, for the enum types of its signals.
struct Declare<'w, 'n> {
    out: &'w mut Header,
    sigs: &'w mut HashMap<IdCode, Sig>,
    names: Option<&'n StateNames>,
    /// The enum type of each variable record, in the order declared ([`fst_attr`]).
    types: Vec<Option<&'n EnumType>>,
}

impl Declare<'_, '_> {
    fn items(&mut self, items: &[ScopeItem], here: &BTreeSet<String>) -> fst_writer::Result<()> {
        for item in items {
            match item {
                ScopeItem::Scope(s) => {
                    self.out
                        .scope(&s.identifier, "", scope_type(s.scope_type))?;
                    let inner = match self.names {
                        Some(n) => gtkw::scope_modules(here, &s.identifier, &n.inst),
                        None => BTreeSet::new(),
                    };
                    self.items(&s.items, &inner)?;
                    self.out.up_scope()?;
                }
                ScopeItem::Var(v) => {
                    // A VCD code shared by several names (a port seen at two levels) is one FST
                    // signal with aliases.
                    let alias = self.sigs.get(&v.code).map(|s| s.id);
                    let name = match &v.index {
                        Some(i) => format!("{} {i}", v.reference),
                        None => v.reference.clone(),
                    };
                    let id = self.out.var(
                        name,
                        FstSignalType::bit_vec(v.size),
                        var_type(v.var_type),
                        FstVarDirection::Implicit,
                        alias,
                    )?;
                    self.sigs.entry(v.code).or_insert(Sig {
                        id,
                        width: v.size as usize,
                    });
                    let names = self.names;
                    self.types.push(
                        names.and_then(|n| gtkw::enum_of(&v.reference, v.size, here, &n.enums)),
                    );
                }
                _ => {}
            }
        }
        Ok(())
    }
}

fn char_of(v: Value) -> u8 {
    match v {
        Value::V0 => b'0',
        Value::V1 => b'1',
        Value::X => b'x',
        Value::Z => b'z',
    }
}

/// The `width` characters of a VCD vector: left-extended with 0, or with x/z when the
/// leftmost given bit is x/z (IEEE 1364 §18.2.1); `None` if it is wider than the signal.
fn widen(v: &[u8], width: usize, buf: &mut Vec<u8>) -> Option<()> {
    if v.len() > width {
        return None;
    }
    buf.clear();
    let fill = match v.first() {
        Some(b'x') => b'x',
        Some(b'z') => b'z',
        _ => b'0',
    };
    buf.resize(width - v.len(), fill);
    buf.extend_from_slice(v);
    Some(())
}

/// Rewrite `vcd` as the FST `fst` (same folder and stem, `.fst`), removing the VCD once the FST
/// is complete; with `names`, every state register holding an RTL enum type carries its type's
/// table ([`fst_attr`]). Returns the FST's path.
pub fn convert(vcd: &Path, names: Option<&StateNames>) -> Result<PathBuf, Error> {
    let fst = vcd.with_extension("fst");
    let f = File::open(vcd).map_err(Error::path("reading", vcd.to_path_buf()))?;
    let mut p = vcd::Parser::new(BufReader::new(f));
    let h = p
        .parse_header()
        .map_err(|e| bad(vcd, format!("line {}: {e}", p.line())))?;
    let e = exponent(h.timescale)
        .ok_or_else(|| bad(vcd, "a timescale factor other than 1, 10 or 100"))?;
    let werr = |e: fst_writer::FstWriteError| bad(&fst, format!("writing the FST: {e}"));
    let verr = |e: std::io::Error| bad(vcd, e);
    let mut sigs = HashMap::new();
    let mut out = fst_writer::open_fst(
        &fst,
        &FstInfo {
            start_time: 0,
            timescale_exponent: e,
            version: h.version.clone().unwrap_or_default(),
            date: h.date.clone().unwrap_or_default(),
            file_type: FstFileType::Verilog,
        },
    )
    .map_err(werr)?;
    let mut d = Declare {
        out: &mut out,
        sigs: &mut sigs,
        names,
        types: Vec::new(),
    };
    d.items(&h.items, &BTreeSet::new()).map_err(werr)?;
    let types = d.types;
    let mut body = out.finish().map_err(werr)?;
    let mut buf = Vec::new();
    // An FST's first block starts at time 0 (fst-writer): a VCD that starts later (a span)
    // has every signal x before its first time, as a viewer shows the VCD.
    let mut now = 0;
    let rest = p.map(|c| c.map_err(verr));
    for cmd in rest {
        let (code, text): (IdCode, Vec<u8>) = match cmd? {
            Command::Timestamp(t) => {
                if t < now {
                    return Err(bad(vcd, format!("time {t} after the later time {now}")));
                }
                if t > now {
                    if body.size() >= FLUSH_AT {
                        body.flush().map_err(werr)?;
                    }
                    body.time_change(t).map_err(werr)?;
                    now = t;
                }
                continue;
            }
            Command::ChangeScalar(c, v) => (c, vec![char_of(v)]),
            Command::ChangeVector(c, v) => (c, v.iter().map(char_of).collect()),
            Command::ChangeReal(..) | Command::ChangeString(..) => {
                return Err(bad(vcd, "real and string signals are not written here"));
            }
            _ => continue,
        };
        let s = *sigs
            .get(&code)
            .ok_or_else(|| bad(vcd, format!("a change of the undeclared code {code}")))?;
        widen(&text, s.width, &mut buf).ok_or_else(|| {
            bad(
                vcd,
                format!("a value wider than the {}-bit code {code}", s.width),
            )
        })?;
        body.signal_change(s.id, &buf).map_err(werr)?;
    }
    body.finish().map_err(werr)?;
    fst_attr::add_enum_tables(&fst, &types)?;
    std::fs::remove_file(vcd).map_err(Error::path("removing", vcd.to_path_buf()))?;
    Ok(fst)
}

/// The files of a run as the user asked for them: with `fst`, each VCD rewritten as FST (a
/// file that was never opened, e.g. a span past the run's end, is left out), its state
/// registers named by the enum types of this checkout's RTL ([`crate::enums::default_rtl`]; if
/// that cannot be read, the FST is written without them and a warning says why).
pub fn as_asked(files: Vec<PathBuf>, fst: bool) -> Result<Vec<PathBuf>, Error> {
    if !fst {
        return Ok(files);
    }
    let names = match StateNames::of_rtl(&crate::enums::default_rtl()) {
        Ok(n) => Some(n),
        Err(e) => {
            eprintln!("warning: FST files written without state names: {e}");
            None
        }
    };
    files
        .into_iter()
        .filter(|f| f.exists())
        .map(|f| match f.extension() {
            Some(e) if e == "vcd" => convert(&f, names.as_ref()),
            _ => Ok(f),
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn vectors_are_widened_as_the_vcd_standard_says() {
        let mut b = Vec::new();
        widen(b"101", 6, &mut b).unwrap();
        assert_eq!(b, b"000101");
        widen(b"x1", 4, &mut b).unwrap();
        assert_eq!(b, b"xxx1");
        assert!(widen(b"10101", 4, &mut b).is_none());
    }

    #[test]
    fn timescales_map_to_exponents() {
        use vcd::TimescaleUnit::*;
        assert_eq!(exponent(Some((1, PS))), Some(-12));
        assert_eq!(exponent(Some((100, NS))), Some(-7));
        assert_eq!(exponent(Some((3, NS))), None);
        assert_eq!(exponent(None), Some(-12));
    }
}
