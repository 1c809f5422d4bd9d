//! FST enum tables, the one part of the FST hierarchy `fst-writer` 0.3 does not write (it has no
//! attribute API): each state register's values shown by the RTL's literal names in GTKWave,
//! Surfer or any reader of GTKWave's format, on both sides' files (`--fst`, docs/waves.md).
//!
//! Written by hand because no writer crate offers it, after `fst-writer` has finished the file:
//! its LZ4 hierarchy block is decompressed, an enum table attribute is inserted before the
//! first signal of each type and an enum-table reference before each such signal, and the block
//! is written back in place of the old one (the blocks after it are copied; an FST's blocks
//! hold no file offsets). The records are GTKWave's (`fstapi.h`): an attribute begins with 252,
//! then the attribute type (`FST_AT_MISC` = 0) and subtype (`FST_MT_ENUMTABLE` = 7), a
//! NUL-terminated string and a LEB128 argument. A table's string is
//! `name count lit_1 .. lit_n val_1 .. val_n` with the values as binary strings of the signal's
//! width (as Verilator's `--trace-fst` writes them) and its argument a handle; a reference has
//! an empty string and the handle, and names the signal that follows it
//! (`fstWriterCreateEnumTable` / `fstWriterEmitEnumTableRef`). Partners: `harness/fst.rs` (the
//! conversion that calls this), `gtkw.rs` (which signal holds which type), the test
//! `tests/cosim_repro.rs` (the tables read back with `wellen`).

use crate::enums::EnumType;
use crate::error::Error;
use std::fs::File;
use std::io::{BufReader, BufWriter, Read, Seek, SeekFrom, Write};
use std::path::Path;

const BLOCK_HIERARCHY_LZ4: u8 = 6;
const SCOPE: u8 = 254;
const UP_SCOPE: u8 = 255;
const ATTR_BEGIN: u8 = 252;
const ATTR_END: u8 = 253;
const ATTR_MISC: u8 = 0;
const MISC_ENUM_TABLE: u8 = 7;
/// Variable records carry their type, 0 (`FST_VT_VCD_EVENT`) to 29 (`FST_VT_SV_SHORTREAL`).
const VAR_TYPES: std::ops::RangeInclusive<u8> = 0..=29;

fn bad(path: &Path, what: impl std::fmt::Display) -> Error {
    Error::Wave {
        path: path.to_path_buf(),
        msg: format!("adding the FST's enum tables: {what}"),
    }
}

fn leb128(out: &mut Vec<u8>, mut v: u64) {
    loop {
        let byte = (v & 0x7f) as u8;
        v >>= 7;
        if v == 0 {
            out.push(byte);
            return;
        }
        out.push(byte | 0x80);
    }
}

/// The record of an enum table: `name count literals... values...`, values in binary.
fn table_record(out: &mut Vec<u8>, e: &EnumType, handle: u64) {
    let width = e.width.max(1) as usize;
    let mut s = format!("{}::{} {}", e.scope, e.name, e.literals.len());
    for l in &e.literals {
        s.push(' ');
        s.push_str(&l.name);
    }
    for l in &e.literals {
        s.push_str(&format!(" {:0width$b}", l.value));
    }
    out.extend([ATTR_BEGIN, ATTR_MISC, MISC_ENUM_TABLE]);
    out.extend(s.bytes());
    out.push(0);
    leb128(out, handle);
}

fn ref_record(out: &mut Vec<u8>, handle: u64) {
    out.extend([ATTR_BEGIN, ATTR_MISC, MISC_ENUM_TABLE, 0]);
    leb128(out, handle);
}

/// Bytes of one hierarchy record starting at `h[i]`, or `None` if it is cut short.
fn record_len(h: &[u8], i: usize) -> Option<usize> {
    let cstr =
        |from: usize| -> Option<usize> { Some(h.get(from..)?.iter().position(|&b| b == 0)? + 1) };
    let varint = |from: usize| -> Option<usize> {
        Some(h.get(from..)?.iter().position(|&b| b & 0x80 == 0)? + 1)
    };
    let tag = *h.get(i)?;
    match tag {
        SCOPE => {
            let a = cstr(i + 2)?;
            Some(2 + a + cstr(i + 2 + a)?)
        }
        UP_SCOPE | ATTR_END => Some(1),
        ATTR_BEGIN => {
            let n = cstr(i + 3)?;
            Some(3 + n + varint(i + 3 + n)?)
        }
        t if VAR_TYPES.contains(&t) => {
            let n = cstr(i + 2)?;
            let a = varint(i + 2 + n)?;
            Some(2 + n + a + varint(i + 2 + n + a)?)
        }
        _ => None,
    }
}

/// `hier` (uncompressed hierarchy records) with the tables and references added: `types[k]` is
/// the enum type of the k-th variable record, if it has one.
fn with_tables(hier: &[u8], types: &[Option<&EnumType>]) -> Option<Vec<u8>> {
    let mut out = Vec::with_capacity(hier.len() + 64 * types.len());
    let mut handles: Vec<(&EnumType, u64)> = Vec::new();
    let (mut i, mut var) = (0, 0);
    while i < hier.len() {
        let n = record_len(hier, i)?;
        if VAR_TYPES.contains(&hier[i]) {
            if let Some(e) = types.get(var).copied().flatten() {
                let handle = match handles.iter().find(|(t, _)| std::ptr::eq(*t, e)) {
                    Some(&(_, h)) => h,
                    None => {
                        let h = handles.len() as u64 + 1;
                        handles.push((e, h));
                        table_record(&mut out, e, h);
                        h
                    }
                };
                ref_record(&mut out, handle);
            }
            var += 1;
        }
        out.extend_from_slice(&hier[i..i + n]);
        i += n;
    }
    (var == types.len()).then_some(out)
}

fn read_u64(r: &mut impl Read) -> std::io::Result<u64> {
    let mut b = [0; 8];
    r.read_exact(&mut b)?;
    Ok(u64::from_be_bytes(b))
}

/// Add the enum tables of `types` (one entry per variable record, in the order they were
/// declared) to the finished FST `fst`. Nothing is written when no signal has a type.
pub fn add_enum_tables(fst: &Path, types: &[Option<&EnumType>]) -> Result<(), Error> {
    if types.iter().all(Option::is_none) {
        return Ok(());
    }
    let io = |e: std::io::Error| bad(fst, e);
    let mut f = BufReader::new(File::open(fst).map_err(io)?);
    let size = f.get_ref().metadata().map_err(io)?.len();
    // Blocks: a type byte, then a big-endian section length that counts itself.
    let mut pos = 0u64;
    let (start, len) = loop {
        if pos >= size {
            return Err(bad(fst, "no LZ4 hierarchy block"));
        }
        f.seek(SeekFrom::Start(pos)).map_err(io)?;
        let mut tag = [0u8];
        f.read_exact(&mut tag).map_err(io)?;
        let len = read_u64(&mut f).map_err(io)?;
        if len < 8 || pos + 1 + len > size {
            return Err(bad(fst, format!("a block at byte {pos} runs past the end")));
        }
        if tag[0] == BLOCK_HIERARCHY_LZ4 {
            break (pos, len);
        }
        pos += 1 + len;
    };
    let raw_len = read_u64(&mut f).map_err(io)? as usize;
    let mut packed = vec![0; len as usize - 16];
    f.read_exact(&mut packed).map_err(io)?;
    let hier = lz4_flex::block::decompress(&packed, raw_len).map_err(|e| bad(fst, e))?;
    let new = with_tables(&hier, types)
        .ok_or_else(|| bad(fst, "a hierarchy record this writer does not know"))?;
    let packed = lz4_flex::block::compress(&new);

    let tmp = fst.with_extension("fst.tmp");
    let mut out = BufWriter::new(File::create(&tmp).map_err(io)?);
    f.seek(SeekFrom::Start(0)).map_err(io)?;
    std::io::copy(&mut (&mut f).take(start), &mut out).map_err(io)?;
    out.write_all(&[BLOCK_HIERARCHY_LZ4]).map_err(io)?;
    out.write_all(&(16 + packed.len() as u64).to_be_bytes())
        .map_err(io)?;
    out.write_all(&(new.len() as u64).to_be_bytes())
        .map_err(io)?;
    out.write_all(&packed).map_err(io)?;
    f.seek(SeekFrom::Start(start + 1 + len)).map_err(io)?;
    std::io::copy(&mut f, &mut out).map_err(io)?;
    out.into_inner()
        .map_err(|e| io(e.into_error()))?
        .sync_all()
        .map_err(io)?;
    std::fs::rename(&tmp, fst).map_err(io)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::enums::Literal;

    fn state_e() -> EnumType {
        EnumType {
            scope: "pm_x".into(),
            name: "state_e".into(),
            width: 3,
            literals: ["Idle", "Run", "Done"]
                .iter()
                .zip([0, 1, 4])
                .map(|(n, v)| Literal {
                    name: n.to_string(),
                    value: v,
                })
                .collect(),
            signals: vec!["pm_x.state_q".into()],
        }
    }

    #[test]
    fn a_table_precedes_its_first_signal_and_a_reference_each() {
        // scope "m", two 3-bit vars, an up-scope.
        let mut h = vec![SCOPE, 0];
        h.extend(b"m\0\0");
        for name in [&b"a\0"[..], &b"b\0"[..]] {
            h.extend([16, 0]); // FST_VT_VCD_WIRE, implicit direction
            h.extend(name);
            h.extend([3, 0]);
        }
        h.push(UP_SCOPE);
        let e = state_e();
        let out = with_tables(&h, &[Some(&e), Some(&e)]).unwrap();
        let text = String::from_utf8_lossy(&out);
        assert!(
            text.contains("pm_x::state_e 3 Idle Run Done 000 001 100"),
            "{text}"
        );
        assert_eq!(text.matches("pm_x::state_e").count(), 1);
        // One table and two references, each before its variable.
        let refs: Vec<usize> = out
            .windows(5)
            .enumerate()
            .filter(|(_, w)| *w == [ATTR_BEGIN, ATTR_MISC, MISC_ENUM_TABLE, 0, 1])
            .map(|(i, _)| i)
            .collect();
        assert_eq!(refs.len(), 2, "{out:?}");
        for r in refs {
            assert_eq!(out[r + 5], 16);
        }
        // A variable count that does not match is refused, not mislabelled.
        assert!(with_tables(&h, &[Some(&e)]).is_none());
        assert!(with_tables(&[7, 0, b'x'], &[None]).is_none());
    }

    #[test]
    fn leb128_is_seven_bits_a_byte_low_first() {
        let mut v = Vec::new();
        leb128(&mut v, 300);
        assert_eq!(v, [0xac, 0x02]);
    }
}
