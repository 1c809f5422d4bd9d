//! Specific decode errors of the packet layouts (`pm_model::packet::PacketError`: `Field`,
//! `TypeCode`, `Padding`, `Short`, `TooWide`, `Length`).

use crate::harness::{bits_field, config, store, HW};
use crate::oracle::leaf;
use crate::strategies::{enc, for_each_packet, Spec};
use bitvec::prelude::*;
use pm_model::catalog;
use pm_model::controller::packets::{CausticRequest, GatherRequest, IsRavgRequest};
use pm_model::gatherer::packets::{CausticResult, FgResult, GatherResult, IsRavgResult};
use pm_model::num::{Fp16, QDir, QPos};
use pm_model::packet::{
    decode, encode, encode_padded, layout, Family, Packet, PacketError, PartialBrdf, PixelOffset,
    Rgb16,
};
use pm_model::ray_caster::packets::EyeResult;
use proptest::prelude::*;
use proptest::test_runner::TestRunner;
use std::fmt::Debug;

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
        assert_eq!(
            catalog::validate(&HW, "pg_res", &bits).map_err(|e| e.to_string()),
            Err(e.to_string())
        );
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
