//! The oracle: an independent reading of a packet layout (`pm_model::packet`, seed Tables
//! 7.2-7.6) as leaves with their documented domains, the first rule a word breaks, and the
//! checks every decode is held to (oracle, catalogue validator, re-encoding, error message).

use crate::harness::{bits_field, is_valid_nonneg, HW};
use bitvec::prelude::*;
use pm_model::catalog;
use pm_model::packet::{
    decode, encode, layout, Family, FieldLayout, Packet, PacketError, PacketLayout,
};
use proptest::prelude::*;
use std::fmt::Debug;

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum Kind {
    Any,
    Const(u64),
    Reserved,
    Fp16NonNeg,
}

#[derive(Clone, Debug)]
pub(crate) struct Leaf {
    pub(crate) path: String,
    pub(crate) offset: usize,
    pub(crate) width: usize,
    pub(crate) kind: Kind,
}

/// Every leaf of a layout with its dotted path (`f_p.n.theta`, `p_li[3]`).
///
/// Every binary16 field of the architecture is a weight, colour, energy or distance, so every
/// `fp16_t` leaf is taken to be `Domain::Fp16NonNeg`.
pub(crate) fn leaves(l: &PacketLayout) -> Vec<Leaf> {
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

pub(crate) fn leaf(l: &PacketLayout, path: &str) -> Leaf {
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
pub(crate) fn check_decode<P: Packet>(bits: &BitSlice<u32, Lsb0>) -> Result<(), TestCaseError> {
    let l = layout::<P>(&HW);
    let got = decode::<P>(bits, &HW);
    let want = oracle(&l, bits);
    let validated = catalog::validate(&HW, P::NAME, bits).map_err(|e| e.to_string());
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
pub(crate) fn check_bus_decode<F: Family>(
    bits: &BitSlice<u32, Lsb0>,
    catalog_name: &str,
) -> Result<(), TestCaseError> {
    let width = F::bus_width(&HW);
    let got = F::decode(bits, &HW);
    let want = bus_oracle::<F>(bits);
    let validated = catalog::validate(&HW, catalog_name, bits).map_err(|e| e.to_string());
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
