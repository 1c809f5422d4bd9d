//! The photon gatherer top with its photon processors (`pm_photon_gatherer`, seed section
//! 7.3.4) in lockstep with `PhotonGatherer<PgProcessor>` on the recorded request streams of a
//! small Cornell-box render (`render --record`, docs/streams.md), a tile end after each tile.
//! Every result must equal the functional gatherer's answer for its request (scoreboard:
//! conservation and values) and the render's own recorded results (`pg_to_ctrl`); hashed
//! reordering and one FIFO must give the same results. Requests per tile are capped to keep the
//! run short. Seeds from `PM_SEED` (printed).
// The RTL exists only when build.rs found Verilator.
#![cfg(pm_rtl)]

use pm_model::render::driver::{self, Quiet};
use pm_model::render::Numerics;
use pm_testbench::cosim::gatherer::{hex_words, read_tiles, real_setup_of, run_tiles, Procs};
use pm_testbench::harness::lockstep::VcdMode;
use pm_testbench::stim::photon_gatherer::GathererCfg;
use std::path::{Path, PathBuf};
use std::rc::Rc;

fn seed() -> u64 {
    pm_model::sampling::seed_from_env(module_path!(), 1)
}

fn record(name: &str, size: u32) -> (PathBuf, PathBuf) {
    let scene = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../scenes")
        .join(name);
    let mut s = pm_model::scene::load(&scene).unwrap();
    s.set_image_size(size, size);
    let dir = std::env::temp_dir().join(format!("pm_g2_pg_cosim_{}_{name}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    driver::run(&s, Numerics::Packet, Some(&dir), &Quiet).unwrap();
    (dir, scene)
}

/// The Cornell box has no caustic map: its req port carries the controller's IS/Ravg
/// requests (Table 7.4 type 1), one per hit pixel.
#[test]
fn gatherer_with_processors_on_recorded_cornell_streams() {
    recorded_scene("cornell_box.toml", 120, 40);
}

/// The caustics scene adds caustic requests (Table 7.4 type 0, the caustic map after the
/// global one in memory) on the req port.
#[test]
fn gatherer_with_processors_on_recorded_caustic_streams() {
    recorded_scene("cornell_caustics.toml", 60, 40);
}

fn recorded_scene(name: &str, fg_cap: usize, req_cap: usize) {
    let s = seed();
    let (dir, _scene) = record(name, 16);
    let mut tiles = read_tiles(&dir).unwrap();
    assert_eq!(tiles.len(), 1);
    for t in &mut tiles {
        t.fg.truncate(fg_cap);
        t.req.truncate(req_cap);
    }
    let n: u64 = tiles
        .iter()
        .map(|t| (t.fg.len() + t.req.len()) as u64)
        .sum();
    assert_eq!(
        n,
        (fg_cap + req_cap) as u64,
        "the recording has enough requests"
    );
    // The render's own answers for the first final gathers of the tile, in order: each must be
    // among the results (the scoreboard checks all of them against the functional gatherer).
    let recorded: Vec<Vec<u32>> = std::fs::read_to_string(dir.join("pg_to_ctrl.jsonl"))
        .unwrap()
        .lines()
        .map(|l| {
            let v: pm_model::render::streams::Line = serde_json::from_str(l).unwrap();
            hex_words(&v.hex, v.width).unwrap()
        })
        .collect();
    let rec = pm_model::render::streams::read(&dir).unwrap_or_else(|e| panic!("{e}"));
    let procs = Procs::Real(Rc::new(real_setup_of(&rec).unwrap()));
    let mut seen = Vec::new();
    for reorder in [true, false] {
        let mut cfg = GathererCfg::new(s).with_stalls(0.02, 2000);
        cfg.reorder = reorder;
        let r = run_tiles(Rc::new(tiles.clone()), cfg, VcdMode::Off, &procs).unwrap();
        if let Some(mm) = &r.outcome.mismatch {
            panic!("{mm}");
        }
        let b = r.board.borrow();
        assert!(b.errors.is_empty(), "{:?}", b.errors);
        assert_eq!(r.outcome.stopped.as_deref(), Some("done"), "{:?}", b.stuck);
        assert_eq!((b.accepted, b.results, b.outstanding), (n, n, 0));
        let mut v = b.seen.clone();
        v.sort();
        seen.push(v);
        println!(
            "reorder {reorder}: {} cycles, misses {}",
            r.outcome.cycles,
            b.tiles.iter().map(|t| t.misses).sum::<u64>()
        );
    }
    assert_eq!(seen[0], seen[1], "reordering must not change the results");
    // The first final gathers' recorded results (pg_to_ctrl, in flow order, type 0) are all
    // among the results.
    let fg_recorded: Vec<&Vec<u32>> = recorded.iter().filter(|w| (w[0] >> 1) & 3 == 0).collect();
    let mut pool = seen[0].clone();
    for want in fg_recorded.iter().take(fg_cap) {
        let i = pool
            .iter()
            .position(|g| g == *want)
            .expect("a recorded result is missing from the gatherer's results");
        pool.swap_remove(i);
    }
    // The recorded results come from the same functional gatherer as the scoreboard's oracle,
    // so check them against one that shares nothing with it but the ROM (checked on its own in
    // model/tests/datapath_oracle.rs).
    recorded_fg_against_an_independent_oracle(&dir, fg_cap);
    let _ = std::fs::remove_dir_all(&dir);
}

fn lines(path: &Path) -> Vec<pm_model::render::streams::Line> {
    std::fs::read_to_string(path)
        .unwrap_or_else(|e| panic!("{}: {e}", path.display()))
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect()
}

/// The first `n` recorded final gathers (`rc_to_pg`) and their recorded results (`pg_to_ctrl`,
/// same order): a brute-force kNN over the recorded image with the integer checks of
/// docs/gatherer.md "kNN checks" (radius, front-facing, disc of a quarter of the radius; the k
/// smallest by `(dist2, node)`), then the finish in f64 (`L = S / max(r^2, 1) x power_scale /
/// (pi step^2) x f_d`, times `w_acc` and `w_ic`). Each result channel in binary16's normal range
/// is within the radiance bound of docs/formats.md plus one rounding for the weight.
fn recorded_fg_against_an_independent_oracle(dir: &Path, n: usize) {
    use pm_model::gatherer::datapath::{dir_q14, photon_dir_q14};
    use pm_model::gatherer::packets::GatherResult;
    use pm_model::packet::{decode, Family, PacketBits};
    use pm_model::ray_caster::packets::FgHit;
    use pm_model::render::streams::{from_hex, Manifest};
    let params = pm_model::params::Params::HARDWARE;
    let m: Manifest =
        serde_json::from_str(&std::fs::read_to_string(dir.join("manifest.json")).unwrap()).unwrap();
    let img = std::fs::read(dir.join("global.pmkd")).unwrap();
    let view = pm_model::photon_map::MapView::parse(&img).unwrap();
    let records = view.records().unwrap();
    let step = view.frame().step();
    let rmax = (m.max_radius / step).ceil().clamp(1.0, f64::from(u32::MAX)) as i64;
    let c = f64::from(view.power_scale()) / (std::f64::consts::PI * step * step);
    let k = m.k as usize;
    let bits =
        |l: &pm_model::render::streams::Line| -> PacketBits { from_hex(&l.hex, l.width).unwrap() };
    let hits: Vec<FgHit> = lines(&dir.join("rc_to_pg.jsonl"))
        .iter()
        .map(|l| decode(&bits(l), &params).unwrap())
        .collect();
    let results: Vec<_> = lines(&dir.join("pg_to_ctrl.jsonl"))
        .iter()
        .filter_map(|l| match GatherResult::decode(&bits(l), &params).unwrap() {
            GatherResult::FinalGather(r) => Some(r),
            _ => None,
        })
        .collect();
    let u = 1.0 / 2048.0;
    let bound = (1.0f64 + u).powi(k as i32 + 4) * (1.0 + 1.5 * u) - 1.0;
    let v16 = |x: pm_model::num::Fp16| x.to_f64();
    let (mut checked, mut worst, mut full_lists) = (0, 0f64, 0);
    for (hit, res) in hits.iter().zip(&results).take(n) {
        assert_eq!(
            (hit.tag, hit.ofs),
            (res.tag, res.ofs),
            "results in request order"
        );
        if !hit.hit {
            continue;
        }
        let nq = dir_q14(hit.f_p.n).map(i64::from);
        let x = [hit.y.x, hit.y.y, hit.y.z].map(i64::from);
        let mut found: Vec<(i64, usize)> = Vec::new();
        for (i, r) in records.iter().enumerate() {
            let p = r.photon.pos();
            let d = [
                i64::from(p.x) - x[0],
                i64::from(p.y) - x[1],
                i64::from(p.z) - x[2],
            ];
            let d2 = d[0] * d[0] + d[1] * d[1] + d[2] * d[2];
            let dir = r.photon.dir();
            let w = photon_dir_q14(dir.theta_code(), dir.phi_code()).map(i64::from);
            let facing = w[0] * nq[0] + w[1] * nq[1] + w[2] * nq[2] < 0;
            let plane = (d[0] * nq[0] + d[1] * nq[1] + d[2] * nq[2]).abs();
            if d2 <= rmax * rmax && facing && 256 * plane <= 64 * rmax * 16384 {
                found.push((d2, i + 1));
            }
        }
        found.sort_unstable();
        found.truncate(k);
        let r2 = if found.len() == k {
            full_lists += 1;
            found[k - 1].0
        } else {
            rmax * rmax
        }
        .max(1) as f64;
        let f_d = [hit.f_p.f_d.r, hit.f_p.f_d.g, hit.f_p.f_d.b].map(v16);
        let w_acc = [hit.w_acc.r, hit.w_acc.g, hit.w_acc.b].map(v16);
        let got = [
            [res.fp_part.r, res.fp_part.g, res.fp_part.b],
            [res.e_part.r, res.e_part.g, res.e_part.b],
        ];
        for ch in 0..3 {
            let s: f64 = found
                .iter()
                .map(|&(_, node)| v16(records[node - 1].photon.power()[ch]))
                .sum();
            let l = s / r2 * c * f_d[ch];
            for (part, w) in [(0, w_acc[ch]), (1, v16(hit.w_ic))] {
                let want = l * w;
                let g = v16(got[part][ch]);
                if !(want > 2f64.powi(-12) && want < 30000.0 && l > 2f64.powi(-12) && s < 30000.0) {
                    continue;
                }
                let rel = (g - want).abs() / want;
                assert!(
                    rel <= bound,
                    "final gather at {:?}: part {part} channel {ch}: recorded {g}, oracle {want} \
                     ({} photons, r2 {r2}): relative {rel:.3e} > {bound:.3e}",
                    hit.y,
                    found.len()
                );
                worst = worst.max(rel / bound);
                checked += 1;
            }
        }
    }
    println!(
        "independent oracle: {checked} result channels checked, {full_lists} full lists, worst \
         {worst:.3} of the bound"
    );
    assert!(checked > n, "{checked} channels checked of {n} gathers");
    assert!(full_lists > 0, "no gather found k photons");
}
