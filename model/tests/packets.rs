//! Conformance tests of the packet layouts (`pm_model::packet`, seed Tables 7.2-7.6).
//!
//! - round trips of valid packets and of both multi-variant buses, with every leaf's bits
//!   checked against a hand-written list of (path, value) pairs in table order;
//! - decoding arbitrary or mutated words never panics and gives exactly the error an
//!   independent checker (written here from the layout) predicts;
//! - specific errors (`Field`, `TypeCode`, `Padding`, `Short`, `TooWide`, `Length`);
//! - layout facts against the chapter's stated sizes;
//! - exhaustive sweeps of one binary16 field, of 16-bit codes and of all pixel offsets;
//! - the JSON form of the catalogue (`pmsim packets --json`).
//!
//! Randomised parts use proptest's own seeding (set `PROPTEST_RNG_SEED` to replay) and write
//! no regression files.

use bitvec::prelude::*;
use pm_model::catalog;
use pm_model::controller::packets::{CausticRequest, FgRay, GatherRequest, IsRavgRequest};
use pm_model::gatherer::packets::{CausticResult, FgResult, GatherResult, IsRavgResult};
use pm_model::num::{Fp16, QDir, QPos};
use pm_model::packet::{
    decode, encode, encode_padded, layout, Family, FieldLayout, Packet, PacketBits, PacketError,
    PacketLayout, PartialBrdf, PixelOffset, Rgb16,
};
use pm_model::params::{Params, S_B};
use pm_model::ray_caster::packets::{eye_record_stated_bytes, EyeResult, FgHit};
use proptest::prelude::*;
use proptest::sample::Index;
use proptest::test_runner::{Config, TestRunner};
use std::fmt::Debug;

const HW: Params = Params::HARDWARE;

// ---------------------------------------------------------------------------------------------
// Test harness helpers
// ---------------------------------------------------------------------------------------------

fn config(cases: u32) -> Config {
    Config {
        cases,
        failure_persistence: None,
        ..Config::default()
    }
}

/// Run a property over `cases` values of `strategy`; panics with the shrunk counterexample.
fn check<S>(cases: u32, strategy: S, test: impl Fn(S::Value) -> Result<(), TestCaseError>)
where
    S: Strategy,
    S::Value: Debug,
{
    let mut runner = TestRunner::new(config(cases));
    if let Err(e) = runner.run(&strategy, test) {
        panic!("{e}");
    }
}

/// Bits packed into `u32` words, least significant first, without going through bitvec's
/// `load`/`store` (an independent packing, as Verilator lays out wide ports).
fn to_words(bits: &BitSlice<u32, Lsb0>) -> Vec<u32> {
    let mut w = vec![0u32; bits.len().div_ceil(32)];
    for i in 0..bits.len() {
        if bits[i] {
            w[i / 32] |= 1 << (i % 32);
        }
    }
    w
}

/// `width` bits at `offset` of a word array, read bit by bit.
fn word_field(words: &[u32], offset: usize, width: usize) -> u64 {
    (0..width).fold(0u64, |acc, i| {
        let b = offset + i;
        acc | (u64::from((words[b / 32] >> (b % 32)) & 1) << i)
    })
}

/// `width` bits at `offset`, read bit by bit.
fn bits_field(bits: &BitSlice<u32, Lsb0>, offset: usize, width: usize) -> u64 {
    (0..width).fold(0u64, |acc, i| acc | (u64::from(bits[offset + i]) << i))
}

fn store(bits: &mut BitSlice<u32, Lsb0>, offset: usize, width: usize, value: u64) {
    for i in 0..width {
        bits.set(offset + i, (value >> i) & 1 == 1);
    }
}

/// Valid non-negative binary16: sign clear and not NaN (`0x0000..=0x7c00`, +inf included).
fn is_valid_nonneg(v: u16) -> bool {
    let nan = v & 0x7c00 == 0x7c00 && v & 0x03ff != 0;
    v & 0x8000 == 0 && !nan
}

// ---------------------------------------------------------------------------------------------
// An independent reading of a layout: leaves with their documented domains
// ---------------------------------------------------------------------------------------------

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Kind {
    Any,
    Const(u64),
    Reserved,
    Fp16NonNeg,
}

#[derive(Clone, Debug)]
struct Leaf {
    path: String,
    offset: usize,
    width: usize,
    kind: Kind,
}

/// Every leaf of a layout with its dotted path (`f_p.n.theta`, `p_li[3]`).
///
/// Every binary16 field of the architecture is a weight, colour, energy or distance, so every
/// `fp16_t` leaf is taken to be `Domain::Fp16NonNeg`.
fn leaves(l: &PacketLayout) -> Vec<Leaf> {
    fn walk(f: &FieldLayout, prefix: &str, out: &mut Vec<Leaf>) {
        let path = if prefix.is_empty() {
            f.name.clone()
        } else if f.name.starts_with('[') {
            format!("{prefix}{}", f.name)
        } else {
            format!("{prefix}.{}", f.name)
        };
        if f.fields.is_empty() {
            let kind = match f.value {
                Some(c) => Kind::Const(c),
                None if f.sv_type == "fp16_t" => Kind::Fp16NonNeg,
                None if f.name == "reserved" => Kind::Reserved,
                None => Kind::Any,
            };
            out.push(Leaf {
                path,
                offset: f.offset,
                width: f.width,
                kind,
            });
        } else {
            for c in &f.fields {
                walk(c, &path, out);
            }
        }
    }
    let mut out = Vec::new();
    for f in &l.fields {
        walk(f, "", &mut out);
    }
    out
}

fn leaf(l: &PacketLayout, path: &str) -> Leaf {
    leaves(l)
        .into_iter()
        .find(|x| x.path == path)
        .unwrap_or_else(|| panic!("{}: no leaf `{path}`", l.name))
}

/// What a decode should produce, with the packet (or bus) it names.
#[derive(Clone, Debug, PartialEq, Eq)]
enum Expect {
    Ok,
    Short {
        packet: String,
        got: usize,
    },
    Field {
        packet: String,
        field: String,
        value: u64,
    },
    Padding {
        packet: String,
        from: usize,
        to: usize,
    },
    TypeCode {
        family: String,
        code: u64,
    },
    Other(String),
}

fn summarize(e: &PacketError) -> Expect {
    match e {
        PacketError::Short { packet, got, .. } => Expect::Short {
            packet: packet.to_string(),
            got: *got,
        },
        PacketError::Field {
            packet,
            field,
            value,
            ..
        } => Expect::Field {
            packet: packet.to_string(),
            field: field.clone(),
            value: *value,
        },
        PacketError::Padding { packet, from, to } => Expect::Padding {
            packet: packet.to_string(),
            from: *from,
            to: *to,
        },
        PacketError::TypeCode { family, code } => Expect::TypeCode {
            family: family.to_string(),
            code: *code,
        },
        other => Expect::Other(format!("{other:?}")),
    }
}

/// The first rule `bits` breaks when read as the packet of layout `l`: fields in offset order
/// (a field that does not fit is `Short`), then the bits beyond the packet.
fn oracle(l: &PacketLayout, bits: &BitSlice<u32, Lsb0>) -> Expect {
    let packet = l.name.to_string();
    for f in leaves(l) {
        if f.offset + f.width > bits.len() {
            return Expect::Short {
                packet,
                got: bits.len(),
            };
        }
        let v = bits_field(bits, f.offset, f.width);
        let ok = match f.kind {
            Kind::Any => true,
            Kind::Const(c) => v == c,
            Kind::Reserved => v == 0,
            Kind::Fp16NonNeg => is_valid_nonneg(v as u16),
        };
        if !ok {
            return Expect::Field {
                packet,
                field: f.path,
                value: v,
            };
        }
    }
    match (l.bits..bits.len()).find(|&i| bits[i]) {
        Some(from) => Expect::Padding {
            packet,
            from,
            to: bits.len(),
        },
        None => Expect::Ok,
    }
}

/// The same for a bus: the type code selects the variant. As the library does today, a word
/// shorter than the bus is judged by the selected variant's length alone (a 59-bit caustic
/// result is accepted on the 539-bit `pg_res` bus).
fn bus_oracle<F: Family>(bits: &BitSlice<u32, Lsb0>) -> Expect {
    // A bus word is the whole bus: anything shorter is refused before its type code is read.
    let end = F::bus_width(&HW);
    if bits.len() < end {
        return Expect::Short {
            packet: F::NAME.to_string(),
            got: bits.len(),
        };
    }
    let code = bits_field(bits, F::TYPE_OFFSET, F::TYPE_WIDTH as usize);
    match F::variants(&HW).get(code as usize) {
        Some(l) => oracle(l, bits),
        None => Expect::TypeCode {
            family: F::NAME.to_string(),
            code,
        },
    }
}

/// Checks that hold for every decode error: the message names the packet (or bus), the field
/// path when there is one, and a `Short` asks for more bits than it was given.
fn check_error_message(
    e: &PacketError,
    names: &[&str],
    max_bits: usize,
) -> Result<(), TestCaseError> {
    let msg = e.to_string();
    prop_assert!(
        names.iter().any(|n| msg.starts_with(&format!("{n}:"))),
        "message `{}` names none of {:?}",
        msg,
        names
    );
    match e {
        PacketError::Field { field, .. } => {
            prop_assert!(msg.contains(&format!("`{field}`")), "{}", msg);
        }
        PacketError::Short { got, want, .. } => {
            prop_assert!(got < want && *want <= max_bits, "{:?}", e);
            prop_assert!(msg.contains(&got.to_string()), "{}", msg);
        }
        PacketError::Padding { from, to, .. } => {
            prop_assert!(from < to, "{:?}", e);
        }
        _ => {}
    }
    Ok(())
}

/// Decode `bits` as a `P`; compare with the oracle, the catalogue's validator and, on success,
/// re-encoding.
fn check_decode<P: Packet>(bits: &BitSlice<u32, Lsb0>) -> Result<(), TestCaseError> {
    let l = layout::<P>(&HW);
    let got = decode::<P>(bits, &HW);
    let want = oracle(&l, bits);
    let validated = catalog::validate(&HW, P::NAME, bits);
    match &got {
        Ok(p) => {
            prop_assert_eq!(&want, &Expect::Ok, "{} decoded {:?}", P::NAME, p);
            let again = encode(p, &HW).map_err(|e| TestCaseError::fail(e.to_string()))?;
            prop_assert_eq!(&again[..], &bits[..l.bits]);
            prop_assert_eq!(validated, Ok(()));
        }
        Err(e) => {
            prop_assert_eq!(&summarize(e), &want, "{}: {}", P::NAME, e);
            check_error_message(e, &[P::NAME], l.bits)?;
            prop_assert_eq!(validated, Err(e.to_string()));
        }
    }
    Ok(())
}

/// Decode `bits` from a bus; same checks as [`check_decode`].
fn check_bus_decode<F: Family>(
    bits: &BitSlice<u32, Lsb0>,
    catalog_name: &str,
) -> Result<(), TestCaseError> {
    let width = F::bus_width(&HW);
    let got = F::decode(bits, &HW);
    let want = bus_oracle::<F>(bits);
    let validated = catalog::validate(&HW, catalog_name, bits);
    match &got {
        Ok(f) => {
            prop_assert_eq!(&want, &Expect::Ok, "{} decoded {:?}", F::NAME, f);
            let again = F::encode(f, &HW).map_err(|e| TestCaseError::fail(e.to_string()))?;
            prop_assert_eq!(again.len(), width);
            for i in 0..again.len().max(bits.len()) {
                let a = again.get(i).map(|b| *b).unwrap_or(false);
                let b = bits.get(i).map(|b| *b).unwrap_or(false);
                prop_assert_eq!(a, b, "bit {} of re-encoded {:?}", i, f);
            }
            prop_assert_eq!(validated, Ok(()));
        }
        Err(e) => {
            prop_assert_eq!(&summarize(e), &want, "{}: {}", F::NAME, e);
            let variants = F::variants(&HW);
            let mut names: Vec<&str> = variants.iter().map(|l| l.name).collect();
            names.push(F::NAME);
            check_error_message(e, &names, width)?;
            // An error after the type code names the variant that code selects.
            if let PacketError::Field { packet, .. } | PacketError::Padding { packet, .. } = e {
                let code = bits_field(bits, F::TYPE_OFFSET, F::TYPE_WIDTH as usize);
                prop_assert_eq!(*packet, variants[code as usize].name);
            }
            prop_assert_eq!(validated, Err(e.to_string()));
        }
    }
    Ok(())
}

// ---------------------------------------------------------------------------------------------
// Strategies for valid values, and each packet's expected leaves in table order
// ---------------------------------------------------------------------------------------------

fn fp16_nonneg() -> impl Strategy<Value = Fp16> {
    prop_oneof![
        4 => 0u16..=0x7c00,
        1 => prop::sample::select(vec![0x0000u16, 0x0001, 0x03ff, 0x0400, 0x3c00, 0x7bff, 0x7c00]),
    ]
    .prop_map(Fp16::from_bits)
}

fn rgb16() -> impl Strategy<Value = Rgb16> {
    (fp16_nonneg(), fp16_nonneg(), fp16_nonneg()).prop_map(|(r, g, b)| Rgb16 { r, g, b })
}

fn qpos() -> impl Strategy<Value = QPos> {
    any::<(u16, u16, u16)>().prop_map(|(x, y, z)| QPos { x, y, z })
}

fn qdir() -> impl Strategy<Value = QDir> {
    any::<(u16, u16)>().prop_map(|(theta, phi)| QDir { theta, phi })
}

fn pixel() -> impl Strategy<Value = PixelOffset> {
    (0u8..16, 0u8..16).prop_map(|(xo, yo)| PixelOffset { xo, yo })
}

fn brdf16() -> impl Strategy<Value = PartialBrdf> {
    (qdir(), rgb16()).prop_map(|(n, f_d)| PartialBrdf { n, f_d })
}

/// (path, value) of every leaf, built in table order.
#[derive(Default)]
struct Leaves(Vec<(String, u64)>);

impl Leaves {
    fn u(mut self, path: &str, v: u64) -> Self {
        self.0.push((path.to_string(), v));
        self
    }
    fn ofs(self, o: PixelOffset) -> Self {
        self.u("xo_yo.xo", o.xo.into()).u("xo_yo.yo", o.yo.into())
    }
    fn pos(self, n: &str, p: QPos) -> Self {
        self.u(&format!("{n}.x"), p.x.into())
            .u(&format!("{n}.y"), p.y.into())
            .u(&format!("{n}.z"), p.z.into())
    }
    fn dir(self, n: &str, d: QDir) -> Self {
        self.u(&format!("{n}.theta"), d.theta.into())
            .u(&format!("{n}.phi"), d.phi.into())
    }
    fn f16(self, n: &str, f: Fp16) -> Self {
        self.u(n, f.to_bits().into())
    }
    fn rgb(self, n: &str, c: Rgb16) -> Self {
        self.f16(&format!("{n}.r"), c.r)
            .f16(&format!("{n}.g"), c.g)
            .f16(&format!("{n}.b"), c.b)
    }
    fn brdf(self, n: &str, b: PartialBrdf) -> Self {
        self.dir(&format!("{n}.n"), b.n)
            .rgb(&format!("{n}.f_d"), b.f_d)
    }
}

/// What the tests know about each packet type.
trait Spec: Packet {
    fn valid() -> BoxedStrategy<Self>;
    /// Every leaf's value, in the order of the chapter's table.
    fn expected(&self) -> Leaves;
    fn ofs_mut(&mut self) -> &mut PixelOffset;
}

impl Spec for EyeResult {
    fn valid() -> BoxedStrategy<Self> {
        (
            any::<bool>(),
            pixel(),
            any::<bool>(),
            qpos(),
            qdir(),
            qdir(),
            rgb16(),
            rgb16(),
            brdf16(),
        )
            .prop_map(
                |(tag, ofs, hit, x, n, omega_o, w_acc, l_direct, f_p)| EyeResult {
                    tag,
                    ofs,
                    hit,
                    x,
                    n,
                    omega_o,
                    w_acc,
                    l_direct,
                    f_p,
                },
            )
            .boxed()
    }
    fn expected(&self) -> Leaves {
        Leaves::default()
            .u("tag", self.tag.into())
            .ofs(self.ofs)
            .u("flags.hit", self.hit.into())
            .u("flags.reserved", 0)
            .pos("x", self.x)
            .dir("n", self.n)
            .dir("omega_o", self.omega_o)
            .rgb("w_acc", self.w_acc)
            .rgb("l_direct", self.l_direct)
            .brdf("f_p", self.f_p)
    }
    fn ofs_mut(&mut self) -> &mut PixelOffset {
        &mut self.ofs
    }
}

impl Spec for FgHit {
    fn valid() -> BoxedStrategy<Self> {
        (
            any::<bool>(),
            pixel(),
            any::<bool>(),
            qpos(),
            rgb16(),
            fp16_nonneg(),
            brdf16(),
        )
            .prop_map(|(tag, ofs, hit, y, w_acc, w_ic, f_p)| FgHit {
                tag,
                ofs,
                hit,
                y,
                w_acc,
                w_ic,
                f_p,
            })
            .boxed()
    }
    fn expected(&self) -> Leaves {
        Leaves::default()
            .u("tag", self.tag.into())
            .ofs(self.ofs)
            .u("hit", self.hit.into())
            .pos("y", self.y)
            .rgb("w_acc", self.w_acc)
            .f16("w_ic", self.w_ic)
            .brdf("f_p", self.f_p)
    }
    fn ofs_mut(&mut self) -> &mut PixelOffset {
        &mut self.ofs
    }
}

impl Spec for CausticRequest {
    fn valid() -> BoxedStrategy<Self> {
        (any::<bool>(), pixel(), qpos(), qdir(), rgb16(), brdf16())
            .prop_map(|(tag, ofs, x, omega_o, w_acc, f_p)| CausticRequest {
                tag,
                ofs,
                x,
                omega_o,
                w_acc,
                f_p,
            })
            .boxed()
    }
    fn expected(&self) -> Leaves {
        Leaves::default()
            .u("tag", self.tag.into())
            .u("type", 0)
            .ofs(self.ofs)
            .pos("x", self.x)
            .dir("omega_o", self.omega_o)
            .rgb("w_acc", self.w_acc)
            .brdf("f_p", self.f_p)
    }
    fn ofs_mut(&mut self) -> &mut PixelOffset {
        &mut self.ofs
    }
}

impl Spec for IsRavgRequest {
    fn valid() -> BoxedStrategy<Self> {
        (any::<bool>(), pixel(), qpos(), qdir())
            .prop_map(|(tag, ofs, x, n)| IsRavgRequest { tag, ofs, x, n })
            .boxed()
    }
    fn expected(&self) -> Leaves {
        Leaves::default()
            .u("tag", self.tag.into())
            .u("type", 1)
            .ofs(self.ofs)
            .pos("x", self.x)
            .dir("n", self.n)
    }
    fn ofs_mut(&mut self) -> &mut PixelOffset {
        &mut self.ofs
    }
}

impl Spec for FgRay {
    fn valid() -> BoxedStrategy<Self> {
        (
            any::<bool>(),
            pixel(),
            qpos(),
            qdir(),
            rgb16(),
            fp16_nonneg(),
        )
            .prop_map(|(tag, ofs, x, omega_i, w_acc, w_ic)| FgRay {
                tag,
                ofs,
                x,
                omega_i,
                w_acc,
                w_ic,
            })
            .boxed()
    }
    fn expected(&self) -> Leaves {
        Leaves::default()
            .u("tag", self.tag.into())
            .ofs(self.ofs)
            .pos("x", self.x)
            .dir("omega_i", self.omega_i)
            .rgb("w_acc", self.w_acc)
            .f16("w_ic", self.w_ic)
    }
    fn ofs_mut(&mut self) -> &mut PixelOffset {
        &mut self.ofs
    }
}

impl Spec for FgResult {
    fn valid() -> BoxedStrategy<Self> {
        (any::<bool>(), pixel(), rgb16(), rgb16())
            .prop_map(|(tag, ofs, fp_part, e_part)| FgResult {
                tag,
                ofs,
                fp_part,
                e_part,
            })
            .boxed()
    }
    fn expected(&self) -> Leaves {
        Leaves::default()
            .u("tag", self.tag.into())
            .u("type", 0)
            .ofs(self.ofs)
            .rgb("fp_part", self.fp_part)
            .rgb("e_part", self.e_part)
    }
    fn ofs_mut(&mut self) -> &mut PixelOffset {
        &mut self.ofs
    }
}

impl Spec for CausticResult {
    fn valid() -> BoxedStrategy<Self> {
        (any::<bool>(), pixel(), rgb16())
            .prop_map(|(tag, ofs, fp_part)| CausticResult { tag, ofs, fp_part })
            .boxed()
    }
    fn expected(&self) -> Leaves {
        Leaves::default()
            .u("tag", self.tag.into())
            .u("type", 1)
            .ofs(self.ofs)
            .rgb("fp_part", self.fp_part)
    }
    fn ofs_mut(&mut self) -> &mut PixelOffset {
        &mut self.ofs
    }
}

impl Spec for IsRavgResult {
    fn valid() -> BoxedStrategy<Self> {
        (
            any::<bool>(),
            pixel(),
            fp16_nonneg(),
            prop::collection::vec(fp16_nonneg(), HW.c_j()),
        )
            .prop_map(|(tag, ofs, r_avg, p_li)| IsRavgResult {
                tag,
                ofs,
                r_avg,
                p_li,
            })
            .boxed()
    }
    fn expected(&self) -> Leaves {
        let mut l = Leaves::default()
            .u("tag", self.tag.into())
            .u("type", 2)
            .ofs(self.ofs)
            .f16("r_avg", self.r_avg);
        for (i, c) in self.p_li.iter().enumerate() {
            l = l.f16(&format!("p_li[{i}]"), *c);
        }
        l
    }
    fn ofs_mut(&mut self) -> &mut PixelOffset {
        &mut self.ofs
    }
}

fn gather_request() -> impl Strategy<Value = GatherRequest> {
    prop_oneof![
        CausticRequest::valid().prop_map(GatherRequest::Caustic),
        IsRavgRequest::valid().prop_map(GatherRequest::IsRavg),
    ]
}

fn gather_result() -> impl Strategy<Value = GatherResult> {
    prop_oneof![
        FgResult::valid().prop_map(GatherResult::FinalGather),
        CausticResult::valid().prop_map(GatherResult::Caustic),
        IsRavgResult::valid().prop_map(GatherResult::IsRavg),
    ]
}

/// Call `$f` (a generic fn of one type parameter `P: Spec`) for every packet type.
macro_rules! for_each_packet {
    ($f:ident) => {{
        $f::<EyeResult>();
        $f::<FgHit>();
        $f::<CausticRequest>();
        $f::<IsRavgRequest>();
        $f::<FgRay>();
        $f::<FgResult>();
        $f::<CausticResult>();
        $f::<IsRavgResult>();
    }};
}

fn enc<P: Packet>(p: &P) -> PacketBits {
    encode(p, &HW).unwrap_or_else(|e| panic!("encoding {p:?}: {e}"))
}

// ---------------------------------------------------------------------------------------------
// 1. Round trips
// ---------------------------------------------------------------------------------------------

fn round_trip<P: Spec>() {
    let l = layout::<P>(&HW);
    let paths: Vec<String> = leaves(&l).into_iter().map(|f| f.path).collect();
    check(1000, P::valid(), |p| {
        let bits = encode(&p, &HW).map_err(|e| TestCaseError::fail(e.to_string()))?;
        prop_assert_eq!(bits.len(), l.bits, "{}", P::NAME);
        prop_assert_eq!(decode::<P>(&bits, &HW), Ok(p.clone()));

        // Every leaf holds the struct's value at the layout's offset, and the hand-written
        // table order covers every leaf of the layout in offset order.
        let words = to_words(&bits);
        let expected = p.expected().0;
        let want_paths: Vec<&String> = expected.iter().map(|(n, _)| n).collect();
        let have_paths: Vec<&String> = paths.iter().collect();
        prop_assert_eq!(want_paths, have_paths, "{} leaf order", P::NAME);
        for (path, value) in &expected {
            let f = leaf(&l, path);
            prop_assert_eq!(
                word_field(&words, f.offset, f.width),
                *value,
                "{}.{}",
                P::NAME,
                path
            );
        }

        // From whole words (zero bits up to the word boundary), and with a zero word more.
        let mut longer = words.clone();
        prop_assert_eq!(decode::<P>(longer.view_bits::<Lsb0>(), &HW), Ok(p.clone()));
        longer.push(0);
        prop_assert_eq!(decode::<P>(longer.view_bits::<Lsb0>(), &HW), Ok(p.clone()));
        prop_assert_eq!(
            catalog::validate(&HW, P::NAME, longer.view_bits::<Lsb0>()),
            Ok(())
        );

        // encode_padded zero-extends.
        let padded =
            encode_padded(&p, &HW, l.bits + 45).map_err(|e| TestCaseError::fail(e.to_string()))?;
        prop_assert_eq!(padded.len(), l.bits + 45);
        prop_assert_eq!(&padded[..l.bits], &bits[..]);
        prop_assert!(padded[l.bits..].not_any());
        prop_assert_eq!(decode::<P>(&padded, &HW), Ok(p));
        Ok(())
    });
}

#[test]
fn every_packet_round_trips() {
    for_each_packet!(round_trip);
}

fn bus_round_trip<F: Family>(strategy: impl Strategy<Value = F>, catalog_name: &str) {
    let bus = catalog::buses(&HW)
        .into_iter()
        .find(|b| b.name == F::NAME)
        .expect("bus in catalogue");
    let width = F::bus_width(&HW);
    assert_eq!(bus.bits, width);
    assert_eq!(
        width,
        F::variants(&HW).iter().map(|l| l.bits).max().unwrap_or(0)
    );
    check(2000, strategy, |f| {
        let bits = F::encode(&f, &HW).map_err(|e| TestCaseError::fail(e.to_string()))?;
        prop_assert_eq!(bits.len(), width, "{}", F::NAME);
        prop_assert_eq!(F::decode(&bits, &HW), Ok(f.clone()));
        prop_assert_eq!(catalog::validate(&HW, catalog_name, &bits), Ok(()));
        let words = to_words(&bits);
        prop_assert_eq!(F::decode(words.view_bits::<Lsb0>(), &HW), Ok(f));
        Ok(())
    });
}

/// The bus word is the variant's own encoding, zero-extended, with the variant's type code.
fn bus_variant<F: Family, P: Packet>(f: F, p: &P, code: u64) {
    let bits = F::encode(&f, &HW).unwrap();
    let own = enc(p);
    assert_eq!(&bits[..own.len()], &own[..], "{}", P::NAME);
    assert!(bits[own.len()..].not_any(), "{}", P::NAME);
    assert_eq!(F::type_code(&bits, &HW), Ok(code), "{}", P::NAME);
    assert_eq!(
        bits_field(&bits, F::TYPE_OFFSET, F::TYPE_WIDTH as usize),
        code
    );
    assert_eq!(F::decode(&bits, &HW), Ok(f));
}

#[test]
fn buses_round_trip() {
    bus_round_trip(gather_request(), "pg_req");
    bus_round_trip(gather_result(), "pg_res");

    let mut runner = TestRunner::new(config(1));
    let c = CausticRequest::valid()
        .new_tree(&mut runner)
        .unwrap()
        .current();
    let i = IsRavgRequest::valid()
        .new_tree(&mut runner)
        .unwrap()
        .current();
    bus_variant(GatherRequest::Caustic(c.clone()), &c, 0);
    bus_variant(GatherRequest::IsRavg(i.clone()), &i, 1);
    let fg = FgResult::valid().new_tree(&mut runner).unwrap().current();
    let cr = CausticResult::valid()
        .new_tree(&mut runner)
        .unwrap()
        .current();
    let ir = IsRavgResult::valid()
        .new_tree(&mut runner)
        .unwrap()
        .current();
    bus_variant(GatherResult::FinalGather(fg.clone()), &fg, 0);
    bus_variant(GatherResult::Caustic(cr.clone()), &cr, 1);
    bus_variant(GatherResult::IsRavg(ir.clone()), &ir, 2);
}

/// With another energy-table size the IS/Ravg result scales, and with a tiny table the
/// final-gather result becomes the widest variant of its bus.
#[test]
fn layouts_follow_params() {
    for (t, p) in [(1, 1), (2, 2), (4, 8), (8, 8), (16, 16)] {
        let params = Params {
            c_j_theta: t,
            c_j_phi: p,
        };
        let cj = params.c_j();
        let l = layout::<IsRavgResult>(&params);
        assert_eq!(l.bits, 1 + 2 + 8 + 16 + 16 * cj, "C_J = {cj}");
        assert_eq!(l.stated_bytes, Some(6 + 2 * cj));
        assert_eq!(
            l.field("p_li").map(|f| (f.width, f.fields.len())),
            Some((16 * cj, cj))
        );
        let width = GatherResult::bus_width(&params);
        assert_eq!(width, l.bits.max(107), "C_J = {cj}");

        let pkt = IsRavgResult {
            tag: true,
            ofs: PixelOffset { xo: 15, yo: 1 },
            r_avg: Fp16::ONE,
            p_li: (0..cj).map(|i| Fp16::from_bits(i as u16 * 7)).collect(),
        };
        let bits = encode(&pkt, &params).unwrap();
        assert_eq!(bits.len(), l.bits);
        assert_eq!(decode::<IsRavgResult>(&bits, &params), Ok(pkt.clone()));
        let fg = FgResult {
            tag: false,
            ofs: PixelOffset { xo: 3, yo: 9 },
            fp_part: Rgb16::from_f32([0.5, 1.0, 2.0]),
            e_part: Rgb16::from_f32([4.0, 8.0, 0.0]),
        };
        for f in [GatherResult::IsRavg(pkt), GatherResult::FinalGather(fg)] {
            let bits = f.encode(&params).unwrap();
            assert_eq!(bits.len(), width);
            assert_eq!(GatherResult::decode(&bits, &params), Ok(f));
        }
    }
}

// ---------------------------------------------------------------------------------------------
// 2. Decoding arbitrary bits is total and reports exactly the first broken rule
// ---------------------------------------------------------------------------------------------

/// Arbitrary words and a bit length within them (shorter or longer than a packet).
fn raw_words(bits: usize) -> impl Strategy<Value = (Vec<u32>, usize)> {
    prop::collection::vec(any::<u32>(), 0..=bits.div_ceil(32) + 2).prop_flat_map(|w| {
        let n = w.len() * 32;
        (Just(w), 0..=n)
    })
}

/// Mutations of a valid encoding: zero-extend, flip a few bits, maybe truncate.
#[derive(Clone, Debug)]
struct Mutation {
    extend: usize,
    flips: Vec<Index>,
    truncate: Option<Index>,
}

fn mutation() -> impl Strategy<Value = Mutation> {
    (
        prop_oneof![Just(0usize), 0usize..70],
        prop::collection::vec(any::<Index>(), 0..3),
        prop::option::weighted(0.25, any::<Index>()),
    )
        .prop_map(|(extend, flips, truncate)| Mutation {
            extend,
            flips,
            truncate,
        })
}

fn apply(mut bits: PacketBits, m: &Mutation) -> PacketBits {
    bits.resize(bits.len() + m.extend, false);
    let len = bits.len();
    for f in &m.flips {
        let i = f.index(len);
        let b = bits[i];
        bits.set(i, !b);
    }
    if let Some(t) = &m.truncate {
        bits.truncate(t.index(len + 1));
    }
    bits
}

/// Every prefix length of interest of the words: all of them, `n`, exactly `need` and one less.
fn lengths(words: &[u32], n: usize, need: usize) -> Vec<usize> {
    let all = words.len() * 32;
    let mut v = vec![all, n];
    if need <= all {
        v.push(need);
        v.push(need - 1);
    }
    v
}

fn decode_is_total<P: Spec>() {
    let need = layout::<P>(&HW).bits;
    check(3000, raw_words(need), |(words, n)| {
        let bits = words.view_bits::<Lsb0>();
        for len in lengths(&words, n, need) {
            check_decode::<P>(&bits[..len])?;
        }
        Ok(())
    });
    check(3000, (P::valid(), mutation()), |(p, m)| {
        let bits = apply(enc(&p), &m);
        check_decode::<P>(&bits)
    });
}

#[test]
fn decode_of_arbitrary_bits_is_total() {
    for_each_packet!(decode_is_total);
}

fn bus_decode_is_total<F: Family>(strategy: impl Strategy<Value = F>, catalog_name: &str) {
    let need = F::bus_width(&HW);
    check(5000, raw_words(need), |(words, n)| {
        let bits = words.view_bits::<Lsb0>();
        for len in lengths(&words, n, need).into_iter().chain([0, 1, 2, 3]) {
            if len <= bits.len() {
                check_bus_decode::<F>(&bits[..len], catalog_name)?;
            }
        }
        Ok(())
    });
    check(5000, (strategy, mutation()), |(f, m)| {
        let bits = F::encode(&f, &HW).map_err(|e| TestCaseError::fail(e.to_string()))?;
        check_bus_decode::<F>(&apply(bits, &m), catalog_name)
    });
}

#[test]
fn bus_decode_of_arbitrary_bits_is_total() {
    bus_decode_is_total(gather_request(), "pg_req");
    bus_decode_is_total(gather_result(), "pg_res");
}

// ---------------------------------------------------------------------------------------------
// 3. Specific errors
// ---------------------------------------------------------------------------------------------

fn sample_caustic_request() -> CausticRequest {
    CausticRequest {
        tag: true,
        ofs: PixelOffset { xo: 5, yo: 12 },
        x: QPos {
            x: 1,
            y: 0x8000,
            z: 0xffff,
        },
        omega_o: QDir {
            theta: 0x1234,
            phi: 0xfedc,
        },
        w_acc: Rgb16::from_f32([1.0, 0.5, 0.25]),
        f_p: PartialBrdf {
            n: QDir { theta: 7, phi: 9 },
            f_d: Rgb16::from_f32([0.1, 0.2, 0.3]),
        },
    }
}

fn sample_eye_result() -> EyeResult {
    EyeResult {
        tag: false,
        ofs: PixelOffset { xo: 15, yo: 15 },
        hit: true,
        x: QPos { x: 3, y: 4, z: 5 },
        n: QDir {
            theta: 100,
            phi: 200,
        },
        omega_o: QDir {
            theta: 300,
            phi: 400,
        },
        w_acc: Rgb16::from_f32([1.0, 1.0, 1.0]),
        l_direct: Rgb16::from_f32([0.0, 65504.0, f32::INFINITY]),
        f_p: PartialBrdf::default(),
    }
}

fn field_error(r: Result<impl Debug, PacketError>) -> (String, String, u64, String) {
    match r {
        Err(e @ PacketError::Field { .. }) => {
            let msg = e.to_string();
            let PacketError::Field {
                packet,
                field,
                value,
                ..
            } = e
            else {
                unreachable!()
            };
            (packet.to_string(), field, value, msg)
        }
        other => panic!("expected a Field error, got {other:?}"),
    }
}

#[test]
fn sign_bit_of_w_acc_r_is_a_field_error() {
    let p = sample_caustic_request();
    let l = layout::<CausticRequest>(&HW);
    let r = leaf(&l, "w_acc.r");
    let mut bits = enc(&p);
    let sign = r.offset + 15;
    let b = bits[sign];
    bits.set(sign, !b);
    let (packet, field, value, msg) = field_error(decode::<CausticRequest>(&bits, &HW));
    assert_eq!(packet, "ctrl_pg_caustic");
    assert_eq!(field, "w_acc.r");
    assert_eq!(value, 0x8000 | u64::from(Fp16::ONE.to_bits()));
    assert!(
        msg.contains("ctrl_pg_caustic") && msg.contains("`w_acc.r`"),
        "{msg}"
    );

    // The same word on the bus.
    let mut bus = GatherRequest::Caustic(p).encode(&HW).unwrap();
    let b = bus[sign];
    bus.set(sign, !b);
    let (packet, field, _, _) = field_error(GatherRequest::decode(&bus, &HW));
    assert_eq!(
        (packet.as_str(), field.as_str()),
        ("ctrl_pg_caustic", "w_acc.r")
    );

    // -0 is rejected too.
    let mut bits = enc(&sample_caustic_request());
    store(&mut bits, r.offset, 16, 0x8000);
    let (_, field, value, _) = field_error(decode::<CausticRequest>(&bits, &HW));
    assert_eq!((field.as_str(), value), ("w_acc.r", 0x8000));
}

#[test]
fn non_canonical_nan_is_a_field_error() {
    let l = layout::<CausticRequest>(&HW);
    for path in ["w_acc.g", "f_p.f_d.b"] {
        let f = leaf(&l, path);
        let mut bits = enc(&sample_caustic_request());
        store(&mut bits, f.offset, 16, 0x7e01);
        let (packet, field, value, msg) = field_error(decode::<CausticRequest>(&bits, &HW));
        assert_eq!(
            (packet.as_str(), field.as_str(), value),
            ("ctrl_pg_caustic", path, 0x7e01)
        );
        assert!(msg.contains("non-canonical NaN"), "{msg}");
    }
    let l = layout::<IsRavgResult>(&HW);
    let f = leaf(&l, "p_li[17]");
    let mut bits = enc(&IsRavgResult {
        p_li: vec![Fp16::ONE; 32],
        ..IsRavgResult::default()
    });
    store(&mut bits, f.offset, 16, 0x7e01);
    let (_, field, value, msg) = field_error(decode::<IsRavgResult>(&bits, &HW));
    assert_eq!((field.as_str(), value), ("p_li[17]", 0x7e01));
    assert!(msg.contains("`p_li[17]`"), "{msg}");
    // The canonical NaN is not a non-negative value either.
    store(&mut bits, f.offset, 16, 0x7e00);
    let (_, field, value, _) = field_error(decode::<IsRavgResult>(&bits, &HW));
    assert_eq!((field.as_str(), value), ("p_li[17]", 0x7e00));
}

#[test]
fn reserved_flag_bits_are_a_field_error() {
    let l = layout::<EyeResult>(&HW);
    let r = leaf(&l, "flags.reserved");
    assert_eq!(r.width, 7);
    assert_eq!(leaf(&l, "flags.hit").offset + 1, r.offset);
    let good = enc(&sample_eye_result());
    assert_eq!(bits_field(&good, r.offset, 7), 0);
    for i in 0..r.width {
        let mut bits = good.clone();
        bits.set(r.offset + i, true);
        let (packet, field, value, msg) = field_error(decode::<EyeResult>(&bits, &HW));
        assert_eq!(
            (packet.as_str(), field.as_str(), value),
            ("rc_eye_result", "flags.reserved", 1 << i)
        );
        assert!(msg.contains("`flags.reserved`"), "{msg}");
    }
}

#[test]
fn invalid_bus_type_code() {
    for f in [
        GatherResult::FinalGather(FgResult::default()),
        GatherResult::IsRavg(IsRavgResult {
            p_li: vec![Fp16::ZERO; 32],
            ..IsRavgResult::default()
        }),
    ] {
        let mut bits = f.encode(&HW).unwrap();
        store(&mut bits, GatherResult::TYPE_OFFSET, 2, 3);
        let e = GatherResult::decode(&bits, &HW).unwrap_err();
        assert_eq!(
            e,
            PacketError::TypeCode {
                family: "pg_res",
                code: 3
            }
        );
        assert!(e.to_string().contains("pg_res") && e.to_string().contains('3'));
        assert_eq!(catalog::validate(&HW, "pg_res", &bits), Err(e.to_string()));
    }
    // Shorter than the bus (here too short even for the type code): refused as a whole.
    let bits = bitvec![u32, Lsb0; 1; 2];
    assert!(matches!(
        GatherResult::decode(&bits, &HW),
        Err(PacketError::Short {
            packet: "pg_res",
            got: 2,
            want: 539
        })
    ));
    assert!(matches!(
        GatherRequest::decode(&bits[..1], &HW),
        Err(PacketError::Short {
            packet: "pg_req",
            got: 1,
            want: 218
        })
    ));
}

fn wrong_type<A: Packet, B: Packet>(a: &A, width: usize, code_a: u64) {
    let bits = encode_padded(a, &HW, width).unwrap();
    let (packet, field, value, msg) = field_error(decode::<B>(&bits, &HW));
    assert_eq!(
        (packet.as_str(), field.as_str(), value),
        (B::NAME, "type", code_a),
        "{} decoded as {}",
        A::NAME,
        B::NAME
    );
    assert!(msg.contains("`type`"), "{msg}");
}

#[test]
fn wrong_type_code_for_a_specific_variant() {
    let w = GatherRequest::bus_width(&HW);
    let is = IsRavgRequest {
        tag: true,
        ofs: PixelOffset { xo: 1, yo: 2 },
        ..IsRavgRequest::default()
    };
    wrong_type::<IsRavgRequest, CausticRequest>(&is, w, 1);
    wrong_type::<CausticRequest, IsRavgRequest>(&sample_caustic_request(), w, 0);

    let w = GatherResult::bus_width(&HW);
    let fg = FgResult::default();
    let cr = CausticResult::default();
    let ir = IsRavgResult {
        p_li: vec![Fp16::ZERO; 32],
        ..IsRavgResult::default()
    };
    wrong_type::<FgResult, CausticResult>(&fg, w, 0);
    wrong_type::<FgResult, IsRavgResult>(&fg, w, 0);
    wrong_type::<CausticResult, FgResult>(&cr, w, 1);
    wrong_type::<CausticResult, IsRavgResult>(&cr, w, 1);
    wrong_type::<IsRavgResult, FgResult>(&ir, w, 2);
    wrong_type::<IsRavgResult, CausticResult>(&ir, w, 2);
}

fn padding_and_short<P: Spec>() {
    let mut runner = TestRunner::new(config(1));
    let p = P::valid().new_tree(&mut runner).unwrap().current();
    let bits = enc(&p);
    let n = bits.len();
    for (extra, at) in [(1, 0), (5, 4), (64, 0), (64, 31), (64, 63)] {
        let mut b = bits.clone();
        b.resize(n + extra, false);
        b.set(n + at, true);
        let e = decode::<P>(&b, &HW).unwrap_err();
        assert_eq!(
            e,
            PacketError::Padding {
                packet: P::NAME,
                from: n + at,
                to: n + extra
            }
        );
        assert!(e.to_string().starts_with(P::NAME), "{e}");
    }
    for cut in [1, 7, 16] {
        let e = decode::<P>(&bits[..n - cut], &HW).unwrap_err();
        match e {
            PacketError::Short { packet, got, want } => {
                assert_eq!((packet, got), (P::NAME, n - cut));
                assert!(want > got && want <= n, "{e:?}");
                if cut == 1 {
                    assert_eq!(want, n);
                }
            }
            other => panic!("{}: expected Short, got {other:?}", P::NAME),
        }
    }
    let e = decode::<P>(BitSlice::<u32, Lsb0>::empty(), &HW).unwrap_err();
    assert!(matches!(e, PacketError::Short { got: 0, .. }), "{e:?}");
}

#[test]
fn padding_and_short_errors() {
    for_each_packet!(padding_and_short);
    // A narrow variant on its bus: the bits above it must be zero.
    let mut bits = GatherRequest::IsRavg(IsRavgRequest::default())
        .encode(&HW)
        .unwrap();
    bits.set(200, true);
    assert_eq!(
        GatherRequest::decode(&bits, &HW),
        Err(PacketError::Padding {
            packet: "ctrl_pg_is_ravg",
            from: 200,
            to: 218
        })
    );
}

fn too_wide<P: Spec>() {
    let mut runner = TestRunner::new(config(1));
    let p = P::valid().new_tree(&mut runner).unwrap().current();
    for (xo, yo, field, value) in [
        (16u8, 0u8, "xo_yo.xo", 16u64),
        (255, 3, "xo_yo.xo", 255),
        (0, 16, "xo_yo.yo", 16),
    ] {
        let mut q = p.clone();
        *q.ofs_mut() = PixelOffset { xo, yo };
        let e = encode(&q, &HW).unwrap_err();
        assert_eq!(
            e,
            PacketError::TooWide {
                packet: P::NAME,
                field: field.to_string(),
                width: 4,
                value
            }
        );
        assert!(e.to_string().contains(&format!("`{field}`")), "{e}");
    }
    assert_eq!(PixelOffset::new(16, 0), None);
    assert_eq!(PixelOffset::new(0, 16), None);
    assert_eq!(
        PixelOffset::new(15, 15),
        Some(PixelOffset { xo: 15, yo: 15 })
    );
}

#[test]
fn pixel_offset_16_is_too_wide() {
    for_each_packet!(too_wide);
    let f = GatherResult::Caustic(CausticResult {
        ofs: PixelOffset { xo: 16, yo: 0 },
        ..CausticResult::default()
    });
    assert!(matches!(
        f.encode(&HW),
        Err(PacketError::TooWide {
            packet: "pg_res_caustic",
            ..
        })
    ));
}

#[test]
fn energy_table_of_wrong_length() {
    for n in [0, 1, 31, 33, 64] {
        let p = IsRavgResult {
            p_li: vec![Fp16::ONE; n],
            ..IsRavgResult::default()
        };
        let e = encode(&p, &HW).unwrap_err();
        assert_eq!(
            e,
            PacketError::Length {
                packet: "pg_res_is_ravg",
                field: "p_li".to_string(),
                got: n,
                want: 32
            }
        );
        assert!(e.to_string().contains("`p_li`"), "{e}");
        assert_eq!(GatherResult::IsRavg(p).encode(&HW), Err(e));
    }
}

// ---------------------------------------------------------------------------------------------
// 4. Layout facts against the chapter
// ---------------------------------------------------------------------------------------------

fn check_tiling(name: &str, fields: &[FieldLayout], start: usize, end: usize) {
    let mut at = start;
    for f in fields {
        assert_eq!(
            f.offset, at,
            "{name}: `{}` does not follow its predecessor",
            f.name
        );
        assert!(f.width > 0, "{name}: `{}` is empty", f.name);
        if !f.fields.is_empty() {
            check_tiling(
                &format!("{name}.{}", f.name),
                &f.fields,
                f.offset,
                f.offset + f.width,
            );
        }
        at += f.width;
    }
    assert_eq!(at, end, "{name}: fields do not cover {start}..{end}");
}

fn width(l: &PacketLayout, name: &str) -> usize {
    l.field(name)
        .unwrap_or_else(|| panic!("{}: no field `{name}`", l.name))
        .width
}

/// Bytes of the top-level fields the chapter lists in bytes (all but tag and type).
fn byte_fields(l: &PacketLayout) -> usize {
    l.fields
        .iter()
        .filter(|f| f.name != "tag" && f.name != "type")
        .map(|f| {
            assert_eq!(
                f.width % 8,
                0,
                "{}: `{}` is not whole bytes",
                l.name,
                f.name
            );
            f.width / 8
        })
        .sum()
}

#[test]
fn layouts_match_the_chapter() {
    assert_eq!(S_B, 10);
    assert_eq!(HW.c_j(), 32);
    let all = catalog::packets(&HW);
    let names: Vec<(&str, &str)> = all.iter().map(|l| (l.name, l.table)).collect();
    assert_eq!(
        names,
        [
            ("rc_eye_result", "7.2"),
            ("rc_fg_hit", "7.3"),
            ("ctrl_pg_caustic", "7.4"),
            ("ctrl_pg_is_ravg", "7.4"),
            ("ctrl_fg_ray", "7.5"),
            ("pg_res_fg", "7.6"),
            ("pg_res_caustic", "7.6"),
            ("pg_res_is_ravg", "7.6"),
        ]
    );
    let get = |n: &str| {
        let l = catalog::find(&HW, n).unwrap_or_else(|| panic!("no packet {n}"));
        assert_eq!(Some(&l), all.iter().find(|x| x.name == n));
        l
    };
    assert_eq!(catalog::find(&HW, "pg_res"), None);

    for l in &all {
        assert_eq!(l.bytes, l.bits.div_ceil(8), "{}", l.name);
        check_tiling(l.name, &l.fields, 0, l.bits);
        // The library's own leaf list agrees with the walk here.
        let mine: Vec<(String, usize, usize, bool)> = leaves(l)
            .into_iter()
            .map(|f| (f.path, f.offset, f.width, f.kind == Kind::Fp16NonNeg))
            .collect();
        let theirs: Vec<(String, usize, usize, bool)> = l
            .leaves()
            .into_iter()
            .map(|f| (f.path, f.offset, f.width, f.fp16))
            .collect();
        assert_eq!(mine, theirs, "{}", l.name);
        // Common fields.
        let tag = l.field("tag").unwrap();
        assert_eq!((tag.offset, tag.width), (0, 1), "{}", l.name);
        let ofs = l.field("xo_yo").unwrap();
        assert_eq!(ofs.width, 8, "{}", l.name);
        let xo = leaf(l, "xo_yo.xo");
        let yo = leaf(l, "xo_yo.yo");
        assert_eq!((xo.offset, xo.width), (ofs.offset, 4), "{}", l.name);
        assert_eq!((yo.offset, yo.width), (ofs.offset + 4, 4), "{}", l.name);
        for g in ["x", "y"] {
            if let Some(f) = l.field(g) {
                assert_eq!(f.width, 48, "{}.{g}", l.name);
                assert_eq!(
                    f.fields.iter().map(|c| c.width).collect::<Vec<_>>(),
                    [16, 16, 16]
                );
            }
        }
        for g in ["n", "omega_o", "omega_i"] {
            if let Some(f) = l.field(g) {
                assert_eq!(f.width, 32, "{}.{g}", l.name);
            }
        }
        for g in ["w_acc", "l_direct", "fp_part", "e_part"] {
            if let Some(f) = l.field(g) {
                assert_eq!(f.width, 48, "{}.{g}", l.name);
                let rgb: Vec<(&str, usize)> = f
                    .fields
                    .iter()
                    .map(|c| (c.name.as_str(), c.width))
                    .collect();
                assert_eq!(rgb, [("r", 16), ("g", 16), ("b", 16)], "{}.{g}", l.name);
            }
        }
        for g in ["w_ic", "r_avg"] {
            if let Some(f) = l.field(g) {
                assert_eq!(f.width, 16, "{}.{g}", l.name);
            }
        }
        if let Some(f) = l.field("f_p") {
            assert_eq!(f.width, 8 * S_B, "{}.f_p", l.name);
            assert_eq!(leaf(l, "f_p.n.theta").width, 16);
        }
    }

    // Table 7.2 and its central-table record.
    let eye = get("rc_eye_result");
    assert_eq!(eye.stated_bytes, None);
    assert_eq!(eye_record_stated_bytes(), 21 + S_B);
    let record_bits =
        eye.bits - width(&eye, "tag") - width(&eye, "xo_yo") - width(&eye, "l_direct");
    assert_eq!(record_bits / 8, eye_record_stated_bytes());
    assert_eq!(width(&eye, "flags"), 8);
    assert_eq!(width(&eye, "n"), 32);
    assert_eq!(width(&eye, "omega_o"), 32);

    // Table 7.3 (reconstructed): no stated size.
    let hit = get("rc_fg_hit");
    assert_eq!(hit.stated_bytes, None);
    assert_eq!(width(&hit, "y"), 48);

    // Table 7.4.
    let c = get("ctrl_pg_caustic");
    assert_eq!((c.bits, c.bytes, c.stated_bytes), (218, 28, Some(18 + S_B)));
    assert_eq!(18 + S_B, 28);
    let i = get("ctrl_pg_is_ravg");
    assert_eq!((i.bits, i.bytes, i.stated_bytes), (90, 12, Some(12)));
    for l in [&c, &i] {
        let t = l.field("type").unwrap();
        assert_eq!((t.offset, t.width), (1, 1), "{}", l.name);
        assert_eq!(t.offset, GatherRequest::TYPE_OFFSET);
        assert_eq!(t.width as u32, GatherRequest::TYPE_WIDTH);
        // The listed byte fields plus one byte for tag and type give the stated size.
        assert_eq!(byte_fields(l) + 1, l.stated_bytes.unwrap(), "{}", l.name);
        assert_eq!(l.bytes, l.stated_bytes.unwrap(), "{}", l.name);
    }
    assert_eq!(c.field("type").unwrap().value, Some(0));
    assert_eq!(i.field("type").unwrap().value, Some(1));
    assert_eq!(width(&c, "omega_o"), 32);
    assert_eq!(width(&i, "n"), 32);
    assert_eq!(c.field("w_acc").map(|f| f.width), Some(48));
    assert!(i.field("w_acc").is_none() && i.field("f_p").is_none());

    // Table 7.5.
    let r = get("ctrl_fg_ray");
    assert_eq!((r.bits, r.bytes, r.stated_bytes), (153, 20, Some(20)));
    assert!(r.field("type").is_none());
    assert_eq!(byte_fields(&r) + 1, 20);
    assert_eq!(width(&r, "omega_i"), 32);
    assert_eq!(width(&r, "w_ic"), 16);

    // Table 7.6: the listed byte fields come to exactly 3 bytes under each stated total.
    let fg = get("pg_res_fg");
    let cr = get("pg_res_caustic");
    let ir = get("pg_res_is_ravg");
    assert_eq!((fg.bits, fg.bytes, fg.stated_bytes), (107, 14, Some(16)));
    assert_eq!((cr.bits, cr.bytes, cr.stated_bytes), (59, 8, Some(10)));
    assert_eq!(
        (ir.bits, ir.bytes, ir.stated_bytes),
        (539, 68, Some(6 + 2 * 32))
    );
    for (code, l) in [&fg, &cr, &ir].into_iter().enumerate() {
        let t = l.field("type").unwrap();
        assert_eq!(
            (t.offset, t.width, t.value),
            (1, 2, Some(code as u64)),
            "{}",
            l.name
        );
        assert_eq!(byte_fields(l) + 3, l.stated_bytes.unwrap(), "{}", l.name);
    }
    assert_eq!(width(&fg, "fp_part"), 48);
    assert_eq!(width(&fg, "e_part"), 48);
    assert!(cr.field("e_part").is_none() && cr.field("r_avg").is_none());
    assert_eq!(width(&ir, "r_avg"), 16);
    let p_li = ir.field("p_li").unwrap();
    assert_eq!(p_li.width, 16 * HW.c_j());
    assert_eq!(p_li.fields.len(), HW.c_j());
    assert!(p_li
        .fields
        .iter()
        .all(|c| c.width == 16 && c.sv_type == "fp16_t"));
    assert_eq!(leaf(&ir, "p_li[0]").offset, p_li.offset);
    assert_eq!(leaf(&ir, "p_li[31]").offset, p_li.offset + 31 * 16);

    // The buses.
    let buses = catalog::buses(&HW);
    let req = buses.iter().find(|b| b.name == "pg_req").unwrap();
    assert_eq!((req.bits, req.type_offset, req.type_width), (218, 1, 1));
    assert_eq!(
        req.variants,
        [
            (0, "caustic", "ctrl_pg_caustic"),
            (1, "is_ravg", "ctrl_pg_is_ravg")
        ]
    );
    let res = buses.iter().find(|b| b.name == "pg_res").unwrap();
    assert_eq!((res.bits, res.type_offset, res.type_width), (539, 1, 2));
    assert_eq!(
        res.variants,
        [
            (0, "fg", "pg_res_fg"),
            (1, "caustic", "pg_res_caustic"),
            (2, "is_ravg", "pg_res_is_ravg")
        ]
    );
}

// ---------------------------------------------------------------------------------------------
// 5. Exhaustive sweeps
// ---------------------------------------------------------------------------------------------

fn sample_fg_ray() -> FgRay {
    FgRay {
        tag: true,
        ofs: PixelOffset { xo: 9, yo: 6 },
        x: QPos {
            x: 0xaaaa,
            y: 0x5555,
            z: 0x0f0f,
        },
        omega_i: QDir {
            theta: 0x8001,
            phi: 0x7ffe,
        },
        w_acc: Rgb16::from_f32([0.75, 2.0, 1e-6]),
        w_ic: Fp16::ONE,
    }
}

#[test]
fn every_w_ic_value() {
    let base = sample_fg_ray();
    let l = layout::<FgRay>(&HW);
    let f = leaf(&l, "w_ic");
    let good = enc(&base);
    let mut accepted = 0usize;
    for v in 0..=u16::MAX {
        let valid = is_valid_nonneg(v);
        assert_eq!(valid, v <= 0x7c00, "{v:#06x}");
        let want = FgRay {
            w_ic: Fp16::from_bits(v),
            ..base.clone()
        };
        // Written into a valid word directly.
        let mut bits = good.clone();
        store(&mut bits, f.offset, 16, v.into());
        // Through the encoder (which may or may not refuse an invalid value).
        match encode(&want, &HW) {
            Ok(e) => assert_eq!(e, bits, "{v:#06x}"),
            Err(e) => {
                assert!(!valid, "{v:#06x}: {e}");
                assert!(e.to_string().contains("`w_ic`"), "{e}");
            }
        }
        match decode::<FgRay>(&bits, &HW) {
            Ok(p) => {
                assert!(valid, "{v:#06x} accepted");
                assert_eq!(p, want);
                assert_eq!(p.w_ic.to_bits(), v);
                accepted += 1;
            }
            Err(PacketError::Field {
                packet,
                field,
                value,
                ..
            }) => {
                assert!(!valid, "{v:#06x} rejected");
                assert_eq!(
                    (packet, field.as_str(), value),
                    ("ctrl_fg_ray", "w_ic", u64::from(v))
                );
            }
            Err(e) => panic!("{v:#06x}: {e:?}"),
        }
    }
    // +0 .. +inf: 0x7c01 values.
    assert_eq!(accepted, 0x7c01);
}

/// The first and last fp16 leaf of every packet, all 2^16 values written into a valid word.
fn every_value_of_first_and_last_fp16_leaf<P: Spec>() {
    let mut runner = TestRunner::new(config(1));
    let p = P::valid().new_tree(&mut runner).unwrap().current();
    let good = enc(&p);
    let l = layout::<P>(&HW);
    let fp: Vec<Leaf> = leaves(&l)
        .into_iter()
        .filter(|f| f.kind == Kind::Fp16NonNeg)
        .collect();
    if fp.is_empty() {
        // IsRavgRequest carries no binary16 field.
        assert_eq!(P::NAME, "ctrl_pg_is_ravg");
        return;
    }
    for f in [fp.first().unwrap(), fp.last().unwrap()] {
        let mut accepted = 0usize;
        for v in 0..=u16::MAX {
            let mut bits = good.clone();
            store(&mut bits, f.offset, 16, v.into());
            match decode::<P>(&bits, &HW) {
                Ok(q) => {
                    assert!(is_valid_nonneg(v), "{}.{}: {v:#06x}", P::NAME, f.path);
                    assert_eq!(enc(&q), bits);
                    accepted += 1;
                }
                Err(PacketError::Field { field, value, .. }) => {
                    assert!(!is_valid_nonneg(v), "{}.{}: {v:#06x}", P::NAME, f.path);
                    assert_eq!((field.as_str(), value), (f.path.as_str(), u64::from(v)));
                }
                Err(e) => panic!("{}.{}: {v:#06x}: {e:?}", P::NAME, f.path),
            }
        }
        assert_eq!(accepted, 0x7c01, "{}.{}", P::NAME, f.path);
    }
}

#[test]
fn every_value_of_an_fp16_field_of_each_packet() {
    for_each_packet!(every_value_of_first_and_last_fp16_leaf);
}

#[test]
fn every_position_and_direction_code() {
    let base = sample_fg_ray();
    for v in 0..=u16::MAX {
        let mut p = base.clone();
        p.x.y = v;
        p.omega_i.phi = v.rotate_left(5);
        let bits = enc(&p);
        assert_eq!(decode::<FgRay>(&bits, &HW), Ok(p));
    }
    let l = layout::<FgRay>(&HW);
    let y = leaf(&l, "x.y");
    let phi = leaf(&l, "omega_i.phi");
    let mut p = base;
    p.x.y = 0xbeef;
    p.omega_i.phi = 0x1234;
    let bits = enc(&p);
    assert_eq!(bits_field(&bits, y.offset, 16), 0xbeef);
    assert_eq!(bits_field(&bits, phi.offset, 16), 0x1234);
}

fn every_offset<P: Spec>() {
    let mut runner = TestRunner::new(config(1));
    let p = P::valid().new_tree(&mut runner).unwrap().current();
    let at = layout::<P>(&HW).field("xo_yo").unwrap().offset;
    for xo in 0..16u8 {
        for yo in 0..16u8 {
            let mut q = p.clone();
            *q.ofs_mut() = PixelOffset { xo, yo };
            assert_eq!(PixelOffset::new(xo.into(), yo.into()), Some(*q.ofs_mut()));
            let bits = enc(&q);
            assert_eq!(
                bits_field(&bits, at, 8),
                u64::from(xo | (yo << 4)),
                "{}",
                P::NAME
            );
            assert_eq!(decode::<P>(&bits, &HW), Ok(q));
        }
    }
    // And every out-of-range xo.
    for xo in 16..=255u8 {
        let mut q = p.clone();
        q.ofs_mut().xo = xo;
        let e = encode(&q, &HW);
        assert!(
            matches!(&e, Err(PacketError::TooWide { field, .. }) if field == "xo_yo.xo"),
            "{} xo = {xo}: {e:?}",
            P::NAME
        );
    }
}

#[test]
fn every_pixel_offset() {
    for_each_packet!(every_offset);
}

// ---------------------------------------------------------------------------------------------
// 6. JSON
// ---------------------------------------------------------------------------------------------

fn check_json_fields(ctx: &str, fields: &serde_json::Value, layout: &[FieldLayout]) {
    let arr = fields
        .as_array()
        .unwrap_or_else(|| panic!("{ctx}: `fields` is not a list"));
    assert_eq!(arr.len(), layout.len(), "{ctx}");
    assert!(!arr.is_empty(), "{ctx}: no fields");
    for (j, f) in arr.iter().zip(layout) {
        let name = j["name"]
            .as_str()
            .unwrap_or_else(|| panic!("{ctx}: field without name: {j}"));
        assert_eq!(name, f.name, "{ctx}");
        assert_eq!(j["offset"].as_u64(), Some(f.offset as u64), "{ctx}.{name}");
        assert_eq!(j["width"].as_u64(), Some(f.width as u64), "{ctx}.{name}");
        match j.get("fields") {
            Some(sub) => check_json_fields(&format!("{ctx}.{name}"), sub, &f.fields),
            None => assert!(f.fields.is_empty(), "{ctx}.{name}: sub-fields missing"),
        }
    }
}

#[test]
fn json_catalogue() {
    let all = catalog::packets(&HW);
    let v = serde_json::to_value(&all).unwrap();
    let list = v.as_array().expect("a list");
    assert_eq!(list.len(), 8);
    for (j, l) in list.iter().zip(&all) {
        assert!(j.is_object(), "{j}");
        assert_eq!(j["name"].as_str(), Some(l.name));
        assert_eq!(j["bits"].as_u64(), Some(l.bits as u64), "{}", l.name);
        assert_eq!(j["bytes"].as_u64(), Some(l.bytes as u64), "{}", l.name);
        check_json_fields(l.name, &j["fields"], &l.fields);
    }
    let eye = &list[0];
    assert_eq!(eye["bits"], 305);
    assert!(eye.get("stated_bytes").is_none());
    assert_eq!(list[2]["stated_bytes"], 28);
    let ty = list[7]["fields"]
        .as_array()
        .unwrap()
        .iter()
        .find(|f| f["name"] == "type")
        .unwrap();
    assert_eq!(ty["value"], 2);
    // Round-trips through text as `pmsim packets --json` prints it.
    let text = serde_json::to_string_pretty(&all).unwrap();
    let back: serde_json::Value = serde_json::from_str(&text).unwrap();
    assert_eq!(back, v);

    let buses = serde_json::to_value(catalog::buses(&HW)).unwrap();
    assert_eq!(buses[0]["name"], "pg_req");
    assert_eq!(buses[0]["bits"], 218);
    assert_eq!(buses[1]["name"], "pg_res");
    assert_eq!(buses[1]["bits"], 539);
}
