//! Exhaustive sweeps over packet fields (seed Tables 7.2-7.6): every value of a binary16 field,
//! every 16-bit position and direction code, every pixel offset.

use crate::harness::{bits_field, config, is_valid_nonneg, store, HW};
use crate::oracle::{leaf, leaves, Kind, Leaf};
use crate::strategies::{enc, for_each_packet, Spec};
use pm_model::controller::packets::FgRay;
use pm_model::num::{Fp16, QDir, QPos};
use pm_model::packet::{decode, encode, layout, PacketError, PixelOffset, Rgb16};
use proptest::prelude::*;
use proptest::test_runner::TestRunner;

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
