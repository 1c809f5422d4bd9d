//! Helpers of the photon-map tests (`tests/photon_map.rs`, `tests/photon_map_records.rs`):
//! seeded streams, the Cornell position frame, random photons and positions, a built map.

use glam::DVec3;
use pm_model::num::{Fp16, PositionFrame, QPos};
use pm_model::photon_map::*;
use rand::{Rng, SeedableRng};
use rand_pcg::Pcg64;

pub fn seed(test: &str) -> u64 {
    pm_model::sampling::seed_from_env(test, 0x5EED_F07A_0003_0001)
}

pub fn rng_for(test: &str) -> Pcg64 {
    let s = seed(test);
    // Different tests draw different streams from the one seed.
    let h = test.bytes().fold(0xcbf2_9ce4_8422_2325u64, |h, b| {
        (h ^ u64::from(b)).wrapping_mul(0x100_0000_01b3)
    });
    Pcg64::seed_from_u64(s ^ h)
}

pub fn cornell() -> PositionFrame {
    PositionFrame::fit(DVec3::splat(-1.0), DVec3::splat(1.0)).unwrap_or_else(|e| panic!("{e}"))
}

pub fn unit(rng: &mut Pcg64) -> DVec3 {
    loop {
        let v = DVec3::new(
            rng.random_range(-1.0..1.0),
            rng.random_range(-1.0..1.0),
            rng.random_range(-1.0..1.0),
        );
        let l = v.length();
        if l > 1e-3 && l <= 1.0 {
            return v / l;
        }
    }
}

pub fn photon_at(rng: &mut Pcg64, pos: QPos) -> Photon {
    let power = [0, 1, 2].map(|_| Fp16::from_f32(rng.random_range(0.0f32..2.0)));
    let dir = PhotonDir::encode(unit(rng)).unwrap_or_else(|e| panic!("{e}"));
    let ravg = if rng.random_bool(0.3) {
        Some(Fp16::from_f32(rng.random_range(0.0f32..0.5)))
    } else {
        None
    };
    Photon::new(pos, power, dir, ravg).unwrap_or_else(|e| panic!("{e}"))
}

pub fn rpos(rng: &mut Pcg64) -> QPos {
    QPos {
        x: rng.random(),
        y: rng.random(),
        z: rng.random(),
    }
}

pub fn clamp16(v: i64) -> u16 {
    v.clamp(0, 65535) as u16
}

pub fn build(rng: &mut Pcg64, positions: &[QPos]) -> (PhotonMap, Vec<Photon>) {
    let photons: Vec<Photon> = positions.iter().map(|&p| photon_at(rng, p)).collect();
    let map = PhotonMap::build(cornell(), MapKind::Indirect, photons.clone())
        .unwrap_or_else(|e| panic!("{e}"));
    (map, photons)
}

pub fn ok<T>(r: Result<T, PhotonError>) -> T {
    r.unwrap_or_else(|e| panic!("{e}"))
}
