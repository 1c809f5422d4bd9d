//! Decoding arbitrary or mutated words (`pm_model::packet::decode`, seed Tables 7.2-7.6) never
//! panics and reports exactly the first broken rule the oracle predicts.

use crate::harness::{check, HW};
use crate::oracle::{check_bus_decode, check_decode};
use crate::strategies::{enc, for_each_packet, gather_request, gather_result, Spec};
use bitvec::prelude::*;
use pm_model::packet::{layout, Family, PacketBits};
use proptest::prelude::*;
use proptest::sample::Index;
use std::fmt::Debug;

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
