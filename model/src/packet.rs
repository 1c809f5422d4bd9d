//! Bit layouts of the packets that cross unit boundaries (seed Tables 7.2-7.6), defined once.
//!
//! Each packet type describes its fields a single time, in [`Packet::visit`]. The same
//! description drives encoding, decoding (with range checks), the printed and JSON layouts of
//! `pmsim packets`, and the generated SystemVerilog package. Bit 0 is the least significant bit
//! of the packet; fields follow each other from bit 0 upwards in the order they are visited.
//! Words are `u32`, least significant first, exactly as Verilator lays out wide ports.
//!
//! The per-unit packet types live beside their producing units:
//! [`crate::ray_caster::packets`] (Tables 7.2, 7.3), [`crate::controller::packets`] (7.4, 7.5)
//! and [`crate::gatherer::packets`] (7.6).

use crate::num::{Fp16, QDir, QPos};
use crate::params::{Params, OFFSET_BITS, TILE_H, TILE_W};
use bitvec::prelude::*;
use serde::Serialize;

/// The bits of one packet or bus word, least significant bit first.
pub type PacketBits = BitVec<u32, Lsb0>;

/// What a decoded field value must satisfy.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Domain {
    /// Any value of the field's width.
    Any,
    /// Must equal this constant (a variant's type code).
    Const(u64),
    /// Reserved bits: must be zero.
    Zero,
    /// binary16, any value except a non-canonical NaN.
    Fp16,
    /// binary16 weight, power or energy: sign bit clear and not NaN (+inf allowed).
    Fp16NonNeg,
}

/// How a group of fields is declared in SystemVerilog.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum GroupKind {
    /// A packed struct typedef of this name.
    Struct(&'static str),
    /// A packed array of `len` elements of this (already declared) element type.
    Array { len: usize, elem: &'static str },
}

/// Walks a packet's fields. Encoders read the values, decoders write them, layout recorders
/// only note names and widths: one description serves all three.
pub trait Visitor {
    /// A leaf field of `width` bits (at most 64).
    fn field(&mut self, name: &'static str, width: u32, value: &mut u64, domain: Domain);
    /// Start a group of fields (a composite such as a position or an RGB triple).
    fn begin(&mut self, name: &'static str, kind: GroupKind);
    /// End the innermost group.
    fn end(&mut self);
    /// A variable-length field list: a decoder resizes `len` to `want`, an encoder reports an
    /// error if they differ.
    fn check_len(&mut self, name: &'static str, len: &mut usize, want: usize);
}

/// A packet type with a fixed bit layout.
pub trait Packet: Default + Clone + PartialEq + std::fmt::Debug {
    /// Snake-case name used in layouts, SystemVerilog (`<name>_t`) and reports.
    const NAME: &'static str;
    /// The seed's table this packet follows.
    const TABLE: &'static str;
    /// One line of explanation.
    const TITLE: &'static str;
    /// Visit every field, least significant first.
    fn visit(&mut self, v: &mut dyn Visitor, params: &Params);
    /// The packet's size in bytes as the chapter states it, where it does.
    fn stated_bytes(_params: &Params) -> Option<usize> {
        None
    }
}

/// Errors from encoding or decoding a packet. Every variant names the packet and, where there
/// is one, the field (as a dotted path such as `f_p.n.theta`).
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum PacketError {
    #[error("{packet}: field `{field}` = {value:#x} is out of range: {reason}")]
    Field {
        packet: &'static str,
        field: String,
        value: u64,
        reason: String,
    },
    #[error("{packet}: field `{field}` does not fit in {width} bits (value {value:#x})")]
    TooWide {
        packet: &'static str,
        field: String,
        width: u32,
        value: u64,
    },
    #[error("{packet}: field `{field}` has {got} entries, the layout has {want}")]
    Length {
        packet: &'static str,
        field: String,
        got: usize,
        want: usize,
    },
    #[error("{packet}: {got} bits given, the packet needs {want}")]
    Short {
        packet: &'static str,
        got: usize,
        want: usize,
    },
    #[error("{packet}: bits {from}..{to} lie beyond the packet and must be zero")]
    Padding {
        packet: &'static str,
        from: usize,
        to: usize,
    },
    #[error("{family}: invalid type code {code} in field `type`")]
    TypeCode { family: &'static str, code: u64 },
}

/// One field of a layout, with its absolute bit offset.
#[derive(Clone, Debug, PartialEq, Eq, Serialize)]
pub struct FieldLayout {
    pub name: String,
    pub offset: usize,
    pub width: usize,
    /// SystemVerilog type of a group (`pos3_t`) or binary16 leaf (`fp16_t`); empty for a
    /// plain bit-vector leaf.
    #[serde(skip_serializing_if = "String::is_empty")]
    pub sv_type: String,
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub fields: Vec<FieldLayout>,
    /// Fixed value of a type-code field.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub value: Option<u64>,
}

impl FieldLayout {
    /// Leaves below this field (itself, if it is one), with dotted names.
    pub fn leaves(&self) -> Vec<LeafLayout> {
        let mut out = Vec::new();
        self.collect_leaves("", &mut out);
        out
    }

    fn collect_leaves(&self, prefix: &str, out: &mut Vec<LeafLayout>) {
        let name = if prefix.is_empty() {
            self.name.clone()
        } else if self.name.starts_with('[') {
            format!("{prefix}{}", self.name)
        } else {
            format!("{prefix}.{}", self.name)
        };
        if self.fields.is_empty() {
            out.push(LeafLayout {
                path: name,
                offset: self.offset,
                width: self.width,
                fp16: self.sv_type == "fp16_t",
            });
        } else {
            for f in &self.fields {
                f.collect_leaves(&name, out);
            }
        }
    }
}

/// A leaf field with its full dotted path.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct LeafLayout {
    pub path: String,
    pub offset: usize,
    pub width: usize,
    /// The leaf holds a binary16 value.
    pub fp16: bool,
}

/// The complete layout of one packet type.
#[derive(Clone, Debug, PartialEq, Eq, Serialize)]
pub struct PacketLayout {
    pub name: &'static str,
    pub table: &'static str,
    pub title: &'static str,
    pub bits: usize,
    /// `bits` rounded up to whole bytes.
    pub bytes: usize,
    /// The chapter's stated size in bytes, where it gives one.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub stated_bytes: Option<usize>,
    pub fields: Vec<FieldLayout>,
}

impl PacketLayout {
    /// Every leaf field of the packet, in offset order.
    pub fn leaves(&self) -> Vec<LeafLayout> {
        self.fields.iter().flat_map(FieldLayout::leaves).collect()
    }

    /// The top-level field called `name`.
    pub fn field(&self, name: &str) -> Option<&FieldLayout> {
        self.fields.iter().find(|f| f.name == name)
    }
}

/// The layout of packet type `P`.
pub fn layout<P: Packet>(params: &Params) -> PacketLayout {
    let mut rec = LayoutRecorder {
        stack: vec![Vec::new()],
        offset: 0,
        starts: Vec::new(),
    };
    let mut p = P::default();
    p.visit(&mut rec, params);
    debug_assert_eq!(rec.stack.len(), 1, "{}: unbalanced groups", P::NAME);
    let fields = rec.stack.pop().unwrap_or_default();
    PacketLayout {
        name: P::NAME,
        table: P::TABLE,
        title: P::TITLE,
        bits: rec.offset,
        bytes: rec.offset.div_ceil(8),
        stated_bytes: P::stated_bytes(params),
        fields,
    }
}

/// Encode `pkt` into exactly its layout's number of bits.
pub fn encode<P: Packet>(pkt: &P, params: &Params) -> Result<PacketBits, PacketError> {
    let mut enc = Encoder {
        packet: P::NAME,
        bits: PacketBits::new(),
        path: Vec::new(),
        error: None,
    };
    pkt.clone().visit(&mut enc, params);
    match enc.error {
        Some(e) => Err(e),
        None => Ok(enc.bits),
    }
}

/// Encode `pkt` and zero-extend it to `width` bits (a bus shared by several variants).
pub fn encode_padded<P: Packet>(
    pkt: &P,
    params: &Params,
    width: usize,
) -> Result<PacketBits, PacketError> {
    let mut bits = encode(pkt, params)?;
    debug_assert!(bits.len() <= width, "{} wider than its bus", P::NAME);
    bits.resize(width.max(bits.len()), false);
    Ok(bits)
}

/// Decode a `P` from `bits`. Bits beyond the packet's length must be zero; every field is
/// checked against its documented range.
pub fn decode<P: Packet>(bits: &BitSlice<u32, Lsb0>, params: &Params) -> Result<P, PacketError> {
    let mut dec = Decoder {
        packet: P::NAME,
        bits,
        offset: 0,
        path: Vec::new(),
        error: None,
    };
    let mut p = P::default();
    p.visit(&mut dec, params);
    if let Some(e) = dec.error {
        return Err(e);
    }
    let end = dec.offset;
    if let Some(first) = bits[end..].first_one() {
        return Err(PacketError::Padding {
            packet: P::NAME,
            from: end + first,
            to: bits.len(),
        });
    }
    Ok(p)
}

/// Read `width` bits at `offset` of a word slice as an integer (at most 64 bits).
pub fn load(bits: &BitSlice<u32, Lsb0>, offset: usize, width: usize) -> u64 {
    if width == 0 {
        0
    } else {
        bits[offset..offset + width].load_le::<u64>()
    }
}

fn path_string(path: &[&'static str], name: &'static str) -> String {
    let mut s = String::new();
    for p in path.iter().chain(std::iter::once(&name)) {
        if !s.is_empty() && !p.starts_with('[') {
            s.push('.');
        }
        s.push_str(p);
    }
    s
}

struct LayoutRecorder {
    stack: Vec<Vec<FieldLayout>>,
    offset: usize,
    starts: Vec<(&'static str, GroupKind, usize)>,
}

impl Visitor for LayoutRecorder {
    fn field(&mut self, name: &'static str, width: u32, _value: &mut u64, domain: Domain) {
        let value = match domain {
            Domain::Const(c) => Some(c),
            _ => None,
        };
        let sv_type = match domain {
            Domain::Fp16 | Domain::Fp16NonNeg => "fp16_t".to_string(),
            _ => String::new(),
        };
        let f = FieldLayout {
            name: name.to_string(),
            offset: self.offset,
            width: width as usize,
            sv_type,
            fields: Vec::new(),
            value,
        };
        self.offset += width as usize;
        if let Some(top) = self.stack.last_mut() {
            top.push(f);
        }
    }

    fn begin(&mut self, name: &'static str, kind: GroupKind) {
        self.starts.push((name, kind, self.offset));
        self.stack.push(Vec::new());
    }

    fn end(&mut self) {
        let (Some((name, kind, start)), Some(fields)) = (self.starts.pop(), self.stack.pop())
        else {
            return;
        };
        let sv_type = match kind {
            GroupKind::Struct(t) => t.to_string(),
            GroupKind::Array { len, elem } => format!("{elem} [{len}]"),
        };
        let f = FieldLayout {
            name: name.to_string(),
            offset: start,
            width: self.offset - start,
            sv_type,
            fields,
            value: None,
        };
        if let Some(top) = self.stack.last_mut() {
            top.push(f);
        }
    }

    fn check_len(&mut self, _name: &'static str, len: &mut usize, want: usize) {
        *len = want;
    }
}

struct Encoder {
    packet: &'static str,
    bits: PacketBits,
    path: Vec<&'static str>,
    error: Option<PacketError>,
}

impl Visitor for Encoder {
    fn field(&mut self, name: &'static str, width: u32, value: &mut u64, _domain: Domain) {
        let w = width as usize;
        if w < 64 && *value >> w != 0 && self.error.is_none() {
            self.error = Some(PacketError::TooWide {
                packet: self.packet,
                field: path_string(&self.path, name),
                width,
                value: *value,
            });
        }
        let start = self.bits.len();
        self.bits.resize(start + w, false);
        if w > 0 {
            self.bits[start..start + w].store_le::<u64>(*value);
        }
    }

    fn begin(&mut self, name: &'static str, _kind: GroupKind) {
        self.path.push(name);
    }

    fn end(&mut self) {
        self.path.pop();
    }

    fn check_len(&mut self, name: &'static str, len: &mut usize, want: usize) {
        if *len != want && self.error.is_none() {
            self.error = Some(PacketError::Length {
                packet: self.packet,
                field: path_string(&self.path, name),
                got: *len,
                want,
            });
        }
        // Encode exactly `want` entries so the layout stays fixed; the error is reported.
        *len = want;
    }
}

struct Decoder<'a> {
    packet: &'static str,
    bits: &'a BitSlice<u32, Lsb0>,
    offset: usize,
    path: Vec<&'static str>,
    error: Option<PacketError>,
}

impl Decoder<'_> {
    fn fail(&mut self, name: &'static str, value: u64, reason: String) {
        if self.error.is_none() {
            self.error = Some(PacketError::Field {
                packet: self.packet,
                field: path_string(&self.path, name),
                value,
                reason,
            });
        }
    }
}

impl Visitor for Decoder<'_> {
    fn field(&mut self, name: &'static str, width: u32, value: &mut u64, domain: Domain) {
        let w = width as usize;
        if self.offset + w > self.bits.len() {
            if self.error.is_none() {
                self.error = Some(PacketError::Short {
                    packet: self.packet,
                    got: self.bits.len(),
                    want: self.offset + w,
                });
            }
            self.offset += w;
            return;
        }
        let v = load(self.bits, self.offset, w);
        self.offset += w;
        *value = v;
        match domain {
            Domain::Any => {}
            Domain::Const(c) if v != c => {
                self.fail(name, v, format!("expected type code {c}"));
            }
            Domain::Const(_) => {}
            Domain::Zero if v != 0 => self.fail(name, v, "reserved bits must be zero".into()),
            Domain::Zero => {}
            Domain::Fp16 | Domain::Fp16NonNeg => {
                let f = Fp16::from_bits(v as u16);
                if f.is_nan() && !f.is_canonical() {
                    self.fail(
                        name,
                        v,
                        "non-canonical NaN (only 0x7e00 is produced)".into(),
                    );
                } else if domain == Domain::Fp16NonNeg && (f.is_nan() || v & 0x8000 != 0) {
                    self.fail(
                        name,
                        v,
                        format!("{} is not a non-negative binary16", f.describe()),
                    );
                }
            }
        }
    }

    fn begin(&mut self, name: &'static str, _kind: GroupKind) {
        self.path.push(name);
    }

    fn end(&mut self) {
        self.path.pop();
    }

    fn check_len(&mut self, _name: &'static str, len: &mut usize, want: usize) {
        *len = want;
    }
}

// ---------------------------------------------------------------------------------------------
// Field helpers shared by all packets: each visits one typed value through the generic visitor.

/// Visit a raw unsigned field.
pub fn uint(v: &mut dyn Visitor, name: &'static str, width: u32, x: &mut u64, d: Domain) {
    v.field(name, width, x, d);
}

/// Visit a single-bit flag.
pub fn flag(v: &mut dyn Visitor, name: &'static str, b: &mut bool) {
    let mut x = *b as u64;
    v.field(name, 1, &mut x, Domain::Any);
    *b = x != 0;
}

/// Visit a type-code field that must hold `code` (the variant is fixed by the struct).
pub fn type_code(v: &mut dyn Visitor, width: u32, code: u64) {
    let mut x = code;
    v.field("type", width, &mut x, Domain::Const(code));
}

/// Visit a binary16 field.
pub fn fp16(v: &mut dyn Visitor, name: &'static str, f: &mut Fp16, d: Domain) {
    let mut x = f.to_bits() as u64;
    v.field(name, 16, &mut x, d);
    *f = Fp16::from_bits(x as u16);
}

fn u16f(v: &mut dyn Visitor, name: &'static str, f: &mut u16) {
    let mut x = *f as u64;
    v.field(name, 16, &mut x, Domain::Any);
    *f = x as u16;
}

/// Visit a position (3 x 16 bits, x in the low half-word).
pub fn pos(v: &mut dyn Visitor, name: &'static str, p: &mut QPos) {
    v.begin(name, GroupKind::Struct("pos3_t"));
    u16f(v, "x", &mut p.x);
    u16f(v, "y", &mut p.y);
    u16f(v, "z", &mut p.z);
    v.end();
}

/// Visit a direction (theta in the low half-word, then phi).
pub fn dir(v: &mut dyn Visitor, name: &'static str, d: &mut QDir) {
    v.begin(name, GroupKind::Struct("dir2_t"));
    u16f(v, "theta", &mut d.theta);
    u16f(v, "phi", &mut d.phi);
    v.end();
}

/// An RGB triple of binary16 values.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash)]
pub struct Rgb16 {
    pub r: Fp16,
    pub g: Fp16,
    pub b: Fp16,
}

impl Rgb16 {
    pub const ZERO: Rgb16 = Rgb16 {
        r: Fp16::ZERO,
        g: Fp16::ZERO,
        b: Fp16::ZERO,
    };

    /// Round each channel of an f32 triple to binary16.
    pub fn from_f32(c: [f32; 3]) -> Self {
        Rgb16 {
            r: Fp16::from_f32(c[0]),
            g: Fp16::from_f32(c[1]),
            b: Fp16::from_f32(c[2]),
        }
    }
}

/// Visit an RGB triple (r in the low half-word).
pub fn rgb(v: &mut dyn Visitor, name: &'static str, c: &mut Rgb16, d: Domain) {
    v.begin(name, GroupKind::Struct("rgb16_t"));
    fp16(v, "r", &mut c.r, d);
    fp16(v, "g", &mut c.g, d);
    fp16(v, "b", &mut c.b, d);
    v.end();
}

/// A pixel's offset within its tile (Table 7.4: 2 x 4 bits).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash)]
pub struct PixelOffset {
    pub xo: u8,
    pub yo: u8,
}

impl PixelOffset {
    /// The offset of pixel `(xo, yo)`, if it lies inside a tile.
    pub fn new(xo: usize, yo: usize) -> Option<Self> {
        (xo < TILE_W && yo < TILE_H).then_some(PixelOffset {
            xo: xo as u8,
            yo: yo as u8,
        })
    }
}

/// Visit a pixel offset (`xo` in the low nibble).
pub fn offset(v: &mut dyn Visitor, o: &mut PixelOffset) {
    v.begin("xo_yo", GroupKind::Struct("pix_ofs_t"));
    let mut x = o.xo as u64;
    v.field("xo", OFFSET_BITS, &mut x, Domain::Any);
    let mut y = o.yo as u64;
    v.field("yo", OFFSET_BITS, &mut y, Domain::Any);
    o.xo = x as u8;
    o.yo = y as u8;
    v.end();
}

/// The partially evaluated BRDF `f_p` (S_B bytes): the surface normal at the point and the
/// Lambertian BRDF value rho/pi. Mirror and glass are resolved by the ray caster, so a diffuse
/// term is all the gatherer ever finishes (docs/packets.md).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash)]
pub struct PartialBrdf {
    /// Surface normal at the point, world frame.
    pub n: QDir,
    /// rho / pi per channel.
    pub f_d: Rgb16,
}

/// Visit a partial BRDF.
pub fn brdf(v: &mut dyn Visitor, name: &'static str, b: &mut PartialBrdf) {
    v.begin(name, GroupKind::Struct("brdf_t"));
    dir(v, "n", &mut b.n);
    rgb(v, "f_d", &mut b.f_d, Domain::Fp16NonNeg);
    v.end();
}

/// Visit an energy table of `want` binary16 cells (`[0]` in the low half-word).
pub fn energy_table(v: &mut dyn Visitor, name: &'static str, cells: &mut Vec<Fp16>, want: usize) {
    let mut len = cells.len();
    v.check_len(name, &mut len, want);
    cells.resize(len, Fp16::ZERO);
    v.begin(
        name,
        GroupKind::Array {
            len,
            elem: "fp16_t",
        },
    );
    for (i, c) in cells.iter_mut().enumerate() {
        let name = cell_name(i);
        fp16(v, name, c, Domain::Fp16NonNeg);
    }
    v.end();
}

/// Field names of energy-table cells; tables are limited to [`MAX_TABLE_CELLS`] entries.
fn cell_name(i: usize) -> &'static str {
    CELL_NAMES.get(i).copied().unwrap_or("[?]")
}

/// Largest energy table a layout can describe.
pub const MAX_TABLE_CELLS: usize = 256;

macro_rules! idx_names {
    ($($n:literal)*) => { [$(concat!("[", $n, "]")),*] };
}

const CELL_NAMES: [&str; MAX_TABLE_CELLS] = idx_names!(
    0 1 2 3 4 5 6 7 8 9 10 11 12 13 14 15 16 17 18 19 20 21 22 23 24 25 26 27 28 29 30 31
    32 33 34 35 36 37 38 39 40 41 42 43 44 45 46 47 48 49 50 51 52 53 54 55 56 57 58 59 60 61 62 63
    64 65 66 67 68 69 70 71 72 73 74 75 76 77 78 79 80 81 82 83 84 85 86 87 88 89 90 91 92 93 94 95
    96 97 98 99 100 101 102 103 104 105 106 107 108 109 110 111 112 113 114 115 116 117 118 119
    120 121 122 123 124 125 126 127 128 129 130 131 132 133 134 135 136 137 138 139 140 141 142 143
    144 145 146 147 148 149 150 151 152 153 154 155 156 157 158 159 160 161 162 163 164 165 166 167
    168 169 170 171 172 173 174 175 176 177 178 179 180 181 182 183 184 185 186 187 188 189 190 191
    192 193 194 195 196 197 198 199 200 201 202 203 204 205 206 207 208 209 210 211 212 213 214 215
    216 217 218 219 220 221 222 223 224 225 226 227 228 229 230 231 232 233 234 235 236 237 238 239
    240 241 242 243 244 245 246 247 248 249 250 251 252 253 254 255
);

/// A bus that carries several packet variants, told apart by a type code at a fixed position
/// just above the tag bit (Tables 7.4 and 7.6). The bus is as wide as the widest variant; a
/// narrower variant is zero-extended.
pub trait Family: Sized + Clone + PartialEq + std::fmt::Debug {
    /// Name of the bus (`<name>_bus_t` in SystemVerilog).
    const NAME: &'static str;
    /// Width of the type field.
    const TYPE_WIDTH: u32;
    /// Bit offset of the type field (after the 1-bit tag).
    const TYPE_OFFSET: usize = 1;
    /// Short names of the type codes, in code order (SystemVerilog enum labels).
    const TYPE_NAMES: &'static [&'static str];
    /// The layouts of the variants, in type-code order.
    fn variants(params: &Params) -> Vec<PacketLayout>;
    /// Encode onto the bus.
    fn encode(&self, params: &Params) -> Result<PacketBits, PacketError>;
    /// Decode from the bus; an unknown type code is an error.
    fn decode(bits: &BitSlice<u32, Lsb0>, params: &Params) -> Result<Self, PacketError>;
    /// Width of the bus in bits.
    fn bus_width(params: &Params) -> usize {
        Self::variants(params)
            .iter()
            .map(|l| l.bits)
            .max()
            .unwrap_or(0)
    }
    /// The type code on a bus word, which must be at least the bus's width.
    fn type_code(bits: &BitSlice<u32, Lsb0>, params: &Params) -> Result<u64, PacketError> {
        let end = Self::bus_width(params).max(Self::TYPE_OFFSET + Self::TYPE_WIDTH as usize);
        if bits.len() < end {
            return Err(PacketError::Short {
                packet: Self::NAME,
                got: bits.len(),
                want: end,
            });
        }
        Ok(load(bits, Self::TYPE_OFFSET, Self::TYPE_WIDTH as usize))
    }
}
