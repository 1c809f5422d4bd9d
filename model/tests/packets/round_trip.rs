//! Round trips of valid packets and of both multi-variant buses (`pm_model::packet`, seed Tables
//! 7.2-7.6), every leaf's bits checked against the hand-written list in table order; layouts
//! that follow the energy-table size.

use crate::harness::{bits_field, check, config, to_words, word_field, HW};
use crate::oracle::{leaf, leaves};
use crate::strategies::{enc, for_each_packet, gather_request, gather_result, Spec};
use bitvec::prelude::*;
use pm_model::catalog;
use pm_model::controller::packets::{CausticRequest, GatherRequest, IsRavgRequest};
use pm_model::gatherer::packets::{CausticResult, FgResult, GatherResult, IsRavgResult};
use pm_model::num::Fp16;
use pm_model::packet::{decode, encode, encode_padded, layout, Family, Packet, PixelOffset, Rgb16};
use pm_model::params::Params;
use proptest::prelude::*;
use proptest::test_runner::TestRunner;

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
