//! Photon map records and images: record round trips, image header layout, truncated and
//! corrupted images as errors (proptest: never a panic), quantisation of directions and
//! positions, normal checks, the estimate helpers and the energy table's cells.
//!
//! Randomised tests, proptest properties included, print their seed; set `PM_SEED` (decimal or
//! 0x hex) to replay one (tests/common/mod.rs).

mod common;

use common::photon::*;

use glam::{DVec3, Vec3};
use pm_model::num::{Fp16, QPos};
use pm_model::params::Params;
use pm_model::photon_map::*;
use proptest::prelude::*;
use rand::{Rng, SeedableRng};
use rand_pcg::Pcg64;

#[test]
fn image_header_layout() {
    let mut rng = rng_for("image_header_layout");
    let positions: Vec<QPos> = (0..3).map(|_| rpos(&mut rng)).collect();
    let (map, _) = build(&mut rng, &positions);
    let img = map.to_image();
    assert_eq!(&img[0..4], b"PMKD");
    assert_eq!(&img[4..6], &[1, 0]);
    assert_eq!(&img[6..8], &[16, 0]);
    assert_eq!(&img[8..12], &[3, 0, 0, 0]);
    assert_eq!(&img[12..16], &[0, 0, 0, 0]);
    assert_eq!(&img[16..20], &[64, 0, 0, 0]);
    assert_eq!(&img[20..24], &1.0f32.to_le_bytes());
    assert_eq!(&img[24..32], &(-1.0f64).to_le_bytes());
    assert_eq!(&img[48..56], &(2.0f64 / 65535.0).to_le_bytes());
    assert_eq!(img.len(), 64 + 3 * 16);
    for (i, r) in map.records().iter().enumerate() {
        assert_eq!(&img[64 + 16 * i..80 + 16 * i], &r.encode());
        assert_eq!(MapView::record_address(i as u64 + 1), 64 + 16 * i as u64);
    }
}

#[test]
fn truncated_and_corrupted_images_are_errors() {
    let mut rng = rng_for("truncated_and_corrupted_images_are_errors");
    let positions: Vec<QPos> = (0..40).map(|_| rpos(&mut rng)).collect();
    let (map, _) = build(&mut rng, &positions);
    let img = map.to_image();
    for len in 0..img.len() {
        assert!(
            matches!(
                MapView::parse(&img[..len]),
                Err(PhotonError::ImageLength { .. })
            ),
            "prefix {len}"
        );
    }
    let mut long = img.clone();
    long.push(0);
    assert!(matches!(
        MapView::parse(&long),
        Err(PhotonError::ImageLength { .. })
    ));
    let corrupt = |at: usize, v: u8| {
        let mut c = img.clone();
        c[at] = v;
        c
    };
    let field_of = |c: Vec<u8>| match MapView::parse(&c) {
        Err(PhotonError::Header { field, .. }) => field,
        other => panic!("{other:?}"),
    };
    assert_eq!(field_of(corrupt(0, b'X')), "magic");
    assert_eq!(field_of(corrupt(4, 2)), "version");
    assert_eq!(field_of(corrupt(6, 32)), "record_bytes");
    assert_eq!(field_of(corrupt(12, 2)), "flags");
    assert_eq!(field_of(corrupt(16, 0)), "records_base");
    assert_eq!(field_of(corrupt(23, 0xFF)), "power_scale"); // 1.0f32 -> NaN
    assert_eq!(field_of(corrupt(23, 0xBF)), "power_scale"); // -1.0
    assert_eq!(field_of(corrupt(63, 1)), "reserved1");
    assert!(matches!(
        MapView::parse(&corrupt(8, 41)),
        Err(PhotonError::ImageLength { .. })
    ));
    // Step = NaN.
    let mut c = img.clone();
    c[48..56].copy_from_slice(&f64::NAN.to_le_bytes());
    assert!(matches!(MapView::parse(&c), Err(PhotonError::Format(_))));
    // A negative power in node 3: validate and a gather that reads it report node and field.
    let mut c = img.clone();
    c[64 + 2 * 16 + 7] |= 0x80;
    let view = ok(MapView::parse(&c));
    match view.validate() {
        Err(PhotonError::Record { node: 3, source }) => {
            assert!(matches!(
                *source,
                PhotonError::Field {
                    field: "power.r",
                    ..
                }
            ))
        }
        other => panic!("{other:?}"),
    }
    // Axis of the root set to leaf: validate and gather both refuse.
    let mut c = img.clone();
    c[64 + 14] |= 3;
    let view = ok(MapView::parse(&c));
    assert!(matches!(
        view.validate(),
        Err(PhotonError::Tree { node: 1, .. })
    ));
    let q = ok(Query::new(positions[0], Vec3::Z, 5, 1000));
    assert!(matches!(
        gather(&view, &q),
        Err(PhotonError::Tree { node: 1, .. })
    ));
    // A leaf's position moved across its parent's split: validate catches it.
    let mut found = false;
    for node in (2..=40u64).rev() {
        let parent = map.records()[(node / 2 - 1) as usize];
        let a = parent.axis.index().unwrap_or(0);
        let split = parent.photon.coords()[a];
        let bad = if node % 2 == 0 {
            split.checked_add(1)
        } else {
            split.checked_sub(1)
        };
        if let Some(bad) = bad {
            let mut c = img.clone();
            let at = 64 + 16 * (node as usize - 1) + 2 * a;
            c[at..at + 2].copy_from_slice(&bad.to_le_bytes());
            let view = ok(MapView::parse(&c));
            assert!(matches!(view.validate(), Err(PhotonError::Tree { .. })));
            found = true;
            break;
        }
    }
    assert!(found);
}

fn valid_photon() -> impl Strategy<Value = Photon> {
    let power = 0u16..0x7C00;
    (
        any::<[u16; 3]>(),
        [power.clone(), power.clone(), power],
        0u8..128,
        0u8..128,
        proptest::option::of(0u16..0x7C00),
    )
        .prop_map(|(c, p, t, ph, r)| {
            let dir = PhotonDir::from_codes(t, ph).unwrap_or_default();
            Photon::new(
                QPos {
                    x: c[0],
                    y: c[1],
                    z: c[2],
                },
                p.map(Fp16::from_bits),
                dir,
                r.map(Fp16::from_bits),
            )
            .unwrap_or_else(|e| panic!("{e}"))
        })
}

proptest! {
    #![proptest_config(common::proptest_config("photon_map records proptest", 2000))]

    #[test]
    fn record_round_trip(photon in valid_photon(), axis in 0u8..4) {
        let rec = Record { photon, axis: Axis::from_code(axis) };
        let bytes = rec.encode();
        prop_assert_eq!(Record::decode(&bytes), Ok(rec));
    }

    #[test]
    fn record_decode_is_canonical(bytes in any::<[u8; 16]>()) {
        if let Ok(rec) = Record::decode(&bytes) {
            prop_assert_eq!(rec.encode(), bytes);
        }
    }
}

proptest! {
    #![proptest_config(common::proptest_config("photon_map images proptest", 500))]

    #[test]
    fn arbitrary_bytes_never_panic(bytes in proptest::collection::vec(any::<u8>(), 0..400)) {
        if let Ok(view) = MapView::parse(&bytes) {
            let _ = view.validate();
            if let Ok(q) = Query::new(QPos::default(), Vec3::Z, 4, 70000) {
                let _ = gather(&view, &q);
            }
        }
    }

    /// A valid header over random record bytes: every path reads records; on images that
    /// validate, gather equals brute force.
    #[test]
    fn random_records_never_panic(
        count in 0usize..40,
        seed in any::<u64>(),
        qx in any::<u16>(), qy in any::<u16>(), qz in any::<u16>(),
        k in 1usize..10,
    ) {
        let mut img = ok(PhotonMap::build(cornell(), MapKind::Indirect, vec![])).to_image();
        img[8..12].copy_from_slice(&(count as u32).to_le_bytes());
        let mut rng = Pcg64::seed_from_u64(seed);
        img.extend((0..16 * count).map(|_| rng.random::<u8>()));
        let view = ok(MapView::parse(&img));
        let q = Query {
            check: NormalCheck::NONE,
            ..ok(Query::new(QPos { x: qx, y: qy, z: qz }, Vec3::Z, k, 120_000))
        };
        let valid = view.validate().is_ok();
        let fast = gather(&view, &q);
        let cell = gather(&view, &Query { pruning: Pruning::Cell, ..q });
        if valid {
            let slow = ok(gather_brute_force(&view, &q));
            prop_assert_eq!(&ok(fast).neighbours, &slow.neighbours);
            prop_assert_eq!(&ok(cell).neighbours, &slow.neighbours);
        }
    }

    #[test]
    fn mutated_images_never_panic(at in 0usize..(64 + 30 * 16), v in any::<u8>(), qn in 0usize..30) {
        let mut rng = Pcg64::seed_from_u64(7);
        let positions: Vec<QPos> = (0..30).map(|_| rpos(&mut rng)).collect();
        let (map, _) = build(&mut rng, &positions);
        let mut img = map.to_image();
        img[at] = v;
        if let Ok(view) = MapView::parse(&img) {
            let mut q = ok(Query::new(positions[qn], Vec3::Z, 6, 40_000));
            q.check = NormalCheck::NONE;
            let valid = view.validate().is_ok();
            let fast = gather(&view, &q);
            if valid {
                prop_assert_eq!(ok(fast).neighbours, ok(gather_brute_force(&view, &q)).neighbours);
            }
        }
    }
}

#[test]
fn direction_error_within_bound() {
    let mut rng = rng_for("direction_error_within_bound");
    let mut worst = 0f64;
    for _ in 0..200_000 {
        let d = unit(&mut rng);
        let q = ok(PhotonDir::encode(d)).decode();
        let e = d.angle_between(q);
        worst = worst.max(e);
        assert!(e <= PhotonDir::MAX_ANGULAR_ERROR, "{d} -> {q}: {e}");
    }
    println!(
        "photon direction: worst sampled error {worst:.6} rad, bound {}",
        PhotonDir::MAX_ANGULAR_ERROR
    );
    assert!(worst > 0.8 * PhotonDir::MAX_ANGULAR_ERROR);
}

#[test]
fn from_world_quantises_and_names_errors() {
    let f = cornell();
    let p = ok(Photon::from_world(
        &f,
        DVec3::new(0.0, -1.0, 1.0),
        [1.0, 0.5, 0.0],
        DVec3::new(0.0, 0.0, -1.0),
        Some(0.1),
    ));
    assert_eq!(
        p.pos(),
        QPos {
            x: 32768,
            y: 0,
            z: 65535
        }
    );
    assert_eq!(p.power(), [Fp16::ONE, Fp16::from_f32(0.5), Fp16::ZERO]);
    assert_eq!(p.dir().theta_code(), 127);
    assert_eq!(p.ravg(), Some(Fp16::from_f64(0.05)));
    let err = |power: [f32; 3], r: Option<f64>| {
        Photon::from_world(&f, DVec3::ZERO, power, DVec3::Z, r)
            .err()
            .map(|e| e.to_string())
            .unwrap_or_default()
    };
    assert!(err([1.0, -1.0, 0.0], None).contains("power.g"));
    assert!(err([1.0, 0.0, 1e6], None).contains("power.b"));
    assert!(err([1.0, 0.0, 0.0], Some(f64::NAN)).contains("ravg"));
    assert!(
        Photon::from_world(&f, DVec3::new(f64::NAN, 0.0, 0.0), [0.0; 3], DVec3::Z, None).is_err()
    );
    assert!(Photon::new(
        QPos::default(),
        [Fp16::NEG_ZERO, Fp16::ZERO, Fp16::ZERO],
        PhotonDir::default(),
        None
    )
    .is_ok_and(|p| p.power()[0] == Fp16::ZERO));
    assert!(Photon::new(
        QPos::default(),
        [Fp16::ZERO, Fp16::INFINITY, Fp16::ZERO],
        PhotonDir::default(),
        None
    )
    .is_err());
}

#[test]
fn normal_checks() {
    let mut rng = rng_for("normal_checks");
    let frame = cornell();
    let at = |x: u16, y: u16, z: u16| QPos { x, y, z };
    let mk = |rng: &mut Pcg64, pos: QPos, dir: DVec3| {
        let _ = rng;
        ok(Photon::new(
            pos,
            [Fp16::ONE; 3],
            ok(PhotonDir::encode(dir)),
            None,
        ))
    };
    // Query on the floor z = 1000 with normal +z, radius 100.
    let photons = vec![
        mk(&mut rng, at(1000, 1000, 1000), -DVec3::Z), // arrives from above: accepted
        mk(&mut rng, at(1001, 1000, 1000), DVec3::Z),  // from below: front-facing rejects
        mk(&mut rng, at(1000, 1001, 1030), -DVec3::Z), // 30 above the plane: disc (25) rejects
        mk(&mut rng, at(1000, 1002, 1025), -DVec3::Z), // 25 above: disc accepts (inclusive)
        mk(&mut rng, at(1000, 1003, 1000), DVec3::X),  // grazing: dot = 0, rejected
        mk(&mut rng, at(1100, 1000, 1000), -DVec3::Z), // at exactly the radius: accepted
        mk(&mut rng, at(1101, 1000, 1000), -DVec3::Z), // beyond: rejected
    ];
    let map = ok(PhotonMap::build(frame, MapKind::Indirect, photons));
    let img = map.to_image();
    let view = ok(MapView::parse(&img));
    let q = ok(Query::new(at(1000, 1000, 1000), Vec3::Z, 10, 100));
    let r = ok(gather(&view, &q));
    let mut got: Vec<QPos> = r.neighbours.iter().map(|n| n.photon.pos()).collect();
    got.sort_by_key(|p| (p.x, p.y, p.z));
    assert_eq!(
        got,
        vec![
            at(1000, 1000, 1000),
            at(1000, 1002, 1025),
            at(1100, 1000, 1000)
        ]
    );
    assert_eq!(r.counters.rejected_radius, 1);
    assert_eq!(r.counters.rejected_normal, 3);
    let mut q2 = q;
    q2.check = NormalCheck::NONE;
    assert_eq!(ok(gather(&view, &q2)).neighbours.len(), 6);
}

#[test]
fn estimates() {
    let frame = cornell();
    let step = frame.step();
    let n = 20u16;
    // k photons of power (1, 2, 4) at distance 10 from the query, arriving straight down.
    let photons: Vec<Photon> = (0..n)
        .map(|i| {
            let ravg = if i == 7 {
                Some(Fp16::from_f32(0.25))
            } else {
                None
            };
            ok(Photon::new(
                QPos {
                    x: 5000 + if i % 2 == 0 { 10 } else { 0 },
                    y: 5000 + if i % 2 == 1 { 10 } else { 0 },
                    z: 5000,
                },
                [Fp16::ONE, Fp16::from_f32(2.0), Fp16::from_f32(4.0)],
                ok(PhotonDir::encode(-DVec3::Z)),
                ravg,
            ))
        })
        .collect();
    let map = ok(PhotonMap::build(frame, MapKind::Indirect, photons));
    let img = map.to_image();
    let view = ok(MapView::parse(&img));
    let q = ok(Query::new(
        QPos {
            x: 5000,
            y: 5000,
            z: 5000,
        },
        Vec3::Z,
        n as usize,
        50,
    ));
    let r = ok(gather(&view, &q));
    assert_eq!(r.neighbours.len(), n as usize);
    assert_eq!(r.radius2, 100);
    let l = radiance_lambertian(&r, [0.5, 0.5, 0.5], step, view.power_scale());
    let area = std::f64::consts::PI * 100.0 * step * step;
    let want = 0.5 * 20.0 / area;
    for (c, m) in [1.0, 2.0, 4.0].into_iter().enumerate() {
        let rel = (f64::from(l[c]) - want * m).abs() / (want * m);
        assert!(rel < 1e-5, "channel {c}: {} vs {}", l[c], want * m);
    }
    let params = Params::HARDWARE;
    let table = energy_table(&r, Vec3::Z, &params);
    assert_eq!(table.len(), 32);
    // All from (nearly) the normal direction: one cell of row 0 holds everything. (-z encodes
    // to theta code 127, 1.4 degrees off the pole at phi = 0, hence w has phi = pi: cell 4.)
    let lum = luminance([Fp16::ONE, Fp16::from_f32(2.0), Fp16::from_f32(4.0)]);
    let nonzero: Vec<usize> = (0..32).filter(|&i| table[i] != Fp16::ZERO).collect();
    assert_eq!(nonzero, vec![4]);
    assert_eq!(table[4], Fp16::from_f32(20.0 * lum));
    // Seen from below nothing is in the hemisphere.
    assert!(energy_table(&r, -Vec3::Z, &params)
        .iter()
        .all(|&c| c == Fp16::ZERO));
    let (node, ravg) = nearest_ravg(&r).unwrap_or((0, Fp16::NAN));
    assert_eq!(ravg, Fp16::from_f32(0.25));
    assert_eq!(map.source_index(node as usize), Some(7));
}

#[test]
fn energy_table_cells() {
    // One photon per direction; check its cell against the documented mapping.
    let frame = cornell();
    let params = Params::HARDWARE;
    let n = Vec3::new(0.2, -0.3, 0.9).normalize();
    let (t, b) = local_frame(n);
    let mut rng = rng_for("energy_table_cells");
    for _ in 0..500 {
        let w = unit(&mut rng);
        let photon = ok(Photon::new(
            QPos::default(),
            [Fp16::ONE; 3],
            ok(PhotonDir::encode(-w)),
            None,
        ));
        let map = ok(PhotonMap::build(frame, MapKind::Indirect, vec![photon]));
        let img = map.to_image();
        let view = ok(MapView::parse(&img));
        let mut q = ok(Query::new(QPos::default(), n, 1, 10));
        q.check = NormalCheck::NONE;
        let r = ok(gather(&view, &q));
        let table = energy_table(&r, n, &params);
        let wq = -photon.dir().decode().as_vec3();
        let wz = wq.dot(n);
        let nonzero: Vec<usize> = (0..32).filter(|&i| table[i] != Fp16::ZERO).collect();
        if wz <= 0.0 {
            assert!(nonzero.is_empty());
            continue;
        }
        let row = (((1.0 - wz * wz) * 4.0) as usize).min(3);
        let mut phi = wq.dot(b).atan2(wq.dot(t));
        if phi < 0.0 {
            phi += std::f32::consts::TAU;
        }
        let col = ((phi / std::f32::consts::TAU * 8.0) as usize).min(7);
        assert_eq!(nonzero, vec![row * 8 + col]);
        assert_eq!(table[row * 8 + col], Fp16::from_f32(1.0));
    }
}
