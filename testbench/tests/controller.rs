//! Lockstep of `pm_controller` (the controller top, seed section 7.3.3; stage 3 of issue 12:
//! irradiance caching and importance sampling on or off) against `pm_model::hw::controller`,
//! every output every cycle, with the stimulus's scoreboard of the golden tile flow: recorded
//! tiles of both scenes with caching off (importance sampling off and on) and with the scenes'
//! defaults (caching and importance sampling on; requests and rays exactly as recorded, pixels
//! bit-identical to the golden render), random tiles with answers in reverse order under long
//! stalls (with and without importance sampling; with caching every pixel a record, or every
//! pixel but the first linked, or a mix), a tile without a hit pixel, rays that all escape,
//! generation order; a flipped output bit caught at its cycle, a flipped weight bit, a wrong
//! hash dimension, a wrong cell pick, a dropped link and a flipped link-weight bit in the model
//! caught at the first cycle they show; the watchdog on a gatherer that never answers;
//! configurations the top does not do refused. Seeds from `PM_SEED` (printed).
#![cfg(pm_rtl)]

#[path = "common/ctrl.rs"]
mod ctrl;

use pm_model::controller::datapath::CtrlConfig;
use pm_model::hw::controller::{Controller, ControllerMutation, ControllerPorts};
use pm_model::params::Params;
use pm_model::sim::CycleModel;
use pm_testbench::harness::lockstep::{Injection, Options, Outcome};
use pm_testbench::stim::common::ReadyPattern;
use pm_testbench::stim::controller::{
    random_tile, Answers, ControllerStim, ControllerStimCfg, Order, TileIn,
};
use pm_testbench::verilated::{Rtl, PM_CONTROLLER};
use rand::SeedableRng;

fn seed() -> u64 {
    pm_model::sampling::seed_from_env(module_path!(), 1)
}

/// (tiles done, rays, results, wrong, per-tile end cycles).
type Counts = (usize, u64, u64, Vec<String>, Vec<u64>);

fn lockstep(
    c: ControllerStimCfg,
    tiles: Vec<TileIn>,
    inject: Option<Injection>,
    mutation: Option<ControllerMutation>,
) -> (Outcome, Counts) {
    let mut m = Controller::new();
    m.mutation = mutation;
    let ports = m.ports().clone();
    ctrl::lockstep(
        &mut m,
        &PM_CONTROLLER,
        &ctrl::options("controller", 20_000_000, inject),
        move || ControllerStim::new(&ports, c.clone(), &tiles),
        |s: &ControllerStim| {
            (
                s.tiles_done,
                s.rays,
                s.results,
                s.wrong.clone(),
                s.tile_end.clone(),
            )
        },
    )
}

fn must_pass(o: &Outcome, c: &Counts, tiles: usize) {
    ctrl::no_mismatch(o, &c.3, "outputs differ from the golden flow");
    assert_eq!(c.0, tiles, "stopped: {:?}", o.stopped);
}

/// A small configuration for random tiles: N_FG 2.
fn small_cfg(seed: u64) -> ControllerStimCfg {
    let ctrl = CtrlConfig::new(0.05, 0.1, 2.0, 0.1, 2, &Params::HARDWARE).unwrap();
    ControllerStimCfg::new(seed, ctrl)
}

fn tiles(seed: u64, hit_pct: &[u32]) -> Vec<TileIn> {
    let mut r = rand_pcg::Pcg64::seed_from_u64(seed);
    hit_pct
        .iter()
        .enumerate()
        .map(|(k, &h)| random_tile(&mut r, k as u32, h))
        .collect()
}

#[test]
fn ports_match_the_verilated_header() {
    Rtl::check_ports(&PM_CONTROLLER, &ControllerPorts::new().map).unwrap();
}

/// Whole recorded tiles of both scenes (32 x 32, 4000 photons per map, N_FG 4; `sets`
/// overriding caching and importance sampling, else the scenes' defaults, both on, which
/// `want` (is, ic) states): the golden flow's requests and rays equal the recorded streams and
/// its pixels the golden image, and the RTL and model produce exactly them.
fn recorded_tiles_of_both_scenes(sets: &[&str], want: (bool, bool)) {
    use pm_testbench::stim::controller::{check_against_recording, recorded_tiles};
    use pm_testbench::stim::ctrl_tile_store::record_scene;
    let (is, ic) = want;
    for scene in ["cornell_box.toml", "cornell_caustics.toml"] {
        let mut set = vec![
            "global_photons=4000",
            "caustic_photons=4000",
            "final_gather_rays=4",
        ];
        set.extend_from_slice(sets);
        let (sc, img, rec) = record_scene(scene, &set, 32, 32).unwrap();
        let c = ControllerStimCfg::replaying(seed(), &sc, &rec).unwrap();
        assert_eq!((c.is, c.ic), want, "{scene}");
        let t = recorded_tiles(&rec, 4).unwrap();
        if is {
            let n = t.iter().flat_map(|t| &t.is_ravg).flatten().count();
            assert!(n > 0, "{scene}: no recorded IS/Ravg result");
        }
        // The expectations against the recording and the golden image, before the RTL runs.
        let stim = ControllerStim::new(&ControllerPorts::new().map, c.clone(), &t);
        for (k, x) in stim.expectations().iter().enumerate() {
            let k = k as u32;
            let (x0, y0) = ((k % 2) * 16, (k / 2) * 16);
            let d = check_against_recording(x, &rec, k, &|xo, yo| img.get(x0 + xo, y0 + yo));
            assert!(d.is_empty(), "{scene}: {d:?}");
            assert!(!x.rays.is_empty(), "{scene} tile {k}: no rays");
        }
        let (records, links) = stim
            .expectations()
            .iter()
            .fold((0, 0), |a, x| (a.0 + x.records, a.1 + x.links));
        if ic {
            // The lookups both link and make records.
            assert!(
                records > 0 && links > 0,
                "{scene}: {records} records, {links} links"
            );
        }
        let (o, counts) = lockstep(c, t, None, None);
        must_pass(&o, &counts, 4);
        println!(
            "{scene} (importance sampling {is}, caching {ic}): 4 tiles, {records} \
             final-gathering pixels, {links} links, {} rays, {} results, {} cycles (tile ends \
             {:?}), 0 mismatches",
            counts.1, counts.2, o.cycles, counts.4
        );
    }
}

#[test]
fn recorded_tiles_of_both_scenes_finish_bit_identical_to_the_golden_render() {
    recorded_tiles_of_both_scenes(
        &["irradiance_cache=false", "importance_sampling=false"],
        (false, false),
    );
}

#[test]
fn recorded_tiles_with_importance_sampling_finish_bit_identical_to_the_golden_render() {
    recorded_tiles_of_both_scenes(
        &["irradiance_cache=false", "importance_sampling=true"],
        (true, false),
    );
}

/// The scenes' defaults: irradiance caching and importance sampling on.
#[test]
fn recorded_tiles_with_irradiance_caching_finish_bit_identical_to_the_golden_render() {
    recorded_tiles_of_both_scenes(&[], (true, true));
}

/// A small configuration with irradiance caching at `eps_max` (importance sampling off).
fn ic_cfg(seed: u64, eps_max: f64) -> ControllerStimCfg {
    let ctrl = CtrlConfig::new(eps_max, 0.1, 2.0, 0.1, 2, &Params::HARDWARE).unwrap();
    let mut c = ControllerStimCfg::new(seed, ctrl);
    c.ic = true;
    c
}

/// Random tiles with caching on: the smallest `eps_max` (2^-16: no record is ever usable,
/// every hit pixel a record), the largest (15.99, with every `R_avg` the frame's extent: every
/// hit pixel after the first links to the first), and one between with importance sampling
/// (positions and normals clustered, `R_avg` 0.02 of the extent: some pixels link, to one
/// record or several, others become records); answers held and returned last
/// first, consumers stalling for up to 3000 cycles, a tile without a hit pixel.
#[test]
fn irradiance_caching_on_random_tiles_every_pixel_a_record_or_linked() {
    let s = seed() ^ 0x1c;
    println!("seed {s}");
    for (k, eps_max, is) in [
        (0u64, 1.0 / 65536.0, false),
        (1, 15.99, false),
        (2, 0.5, true),
    ] {
        let mut c = ic_cfg(s ^ k, eps_max);
        c.is = is;
        let mut t = tiles(s ^ k, &[40, 0, 100]);
        match k {
            1 => c.r_avg = Some(pm_model::num::Fp16::ONE),
            2 => {
                c.r_avg = Some(pm_model::num::Fp16::from_f64(0.02));
                let mut r = rand_pcg::Pcg64::seed_from_u64(s);
                for e in t
                    .iter_mut()
                    .flat_map(|t| t.eye.iter_mut())
                    .filter(|e| e.hit)
                {
                    use rand::Rng;
                    e.x.x = r.random_range(30000..33000);
                    e.x.y = r.random_range(30000..33000);
                    e.x.z = r.random_range(30000..33000);
                    e.n.theta = r.random_range(0x3000..0x3800);
                    e.n.phi = r.random_range(0..0x400);
                }
            }
            _ => {}
        }
        c.order = Order::Reverse;
        c.req_drain = ReadyPattern::new(3000, 3);
        c.ray_drain = ReadyPattern::new(3000, 3);
        c.pix_drain = ReadyPattern::new(3000, 3);
        let stim = ControllerStim::new(&ControllerPorts::new().map, c.clone(), &t);
        let x = stim.expectations();
        let hits: Vec<usize> = t
            .iter()
            .map(|t| t.eye.iter().filter(|e| e.hit).count())
            .collect();
        let (records, links): (Vec<usize>, Vec<usize>) =
            x.iter().map(|x| (x.records, x.links)).unzip();
        match k {
            0 => assert_eq!(records, hits, "every hit pixel a record"),
            1 => {
                // The first hit pixel is the record; each other links to it alone.
                assert_eq!(records, vec![1, 0, 1]);
                assert_eq!(links, vec![hits[0] - 1, 0, hits[2] - 1]);
            }
            _ => assert!(
                records[2] > 1 && links[2] > records[2],
                "{records:?} records, {links:?} links"
            ),
        }
        let (o, n) = lockstep(c, t, None, None);
        must_pass(&o, &n, 3);
        println!(
            "eps_max {eps_max}: {records:?} records, {links:?} links, {} cycles",
            o.cycles
        );
    }
}

/// Importance sampling on random tiles and random IS/Ravg answers (tables without energy
/// among them): answers held and returned last first (the IS/Ravg answers after random
/// delays, as the ray pass waits for them), consumers stalling for up to 3000 cycles, a tile
/// without a hit pixel; the tiles are frame tiles 10..13 (`cfg_tile0_i`).
#[test]
fn importance_sampling_on_random_tiles_under_stalls() {
    let s = seed() ^ 0x15;
    println!("seed {s}");
    let mut c = small_cfg(s);
    c.is = true;
    c.order = Order::Reverse;
    // A group of tiles that starts mid-frame (the hash's tile coordinate is tile0 + k).
    c.tile0 = 10;
    c.req_drain = ReadyPattern::new(3000, 3);
    c.ray_drain = ReadyPattern::new(3000, 3);
    c.pix_drain = ReadyPattern::new(3000, 3);
    let (o, n) = lockstep(c, tiles(s, &[25, 0, 10]), None, None);
    must_pass(&o, &n, 3);
}

#[test]
fn reverse_answers_long_stalls_no_hits_and_escaping_rays() {
    let s = seed();
    println!("seed {s}");
    // Answers held and returned last first, consumers stalling for up to 3000 cycles; the
    // second tile has no hit pixel.
    let mut c = small_cfg(s);
    c.order = Order::Reverse;
    c.req_drain = ReadyPattern::new(3000, 3);
    c.ray_drain = ReadyPattern::new(3000, 3);
    c.pix_drain = ReadyPattern::new(3000, 3);
    let (o, n) = lockstep(c, tiles(s, &[30, 0, 10]), None, None);
    must_pass(&o, &n, 3);
    // Every ray escapes (zero answers), in generation order (one bin).
    let mut c = small_cfg(s ^ 1);
    c.answers = Answers::Escape;
    c.bins = 1;
    c.caustic = false;
    let (o, n) = lockstep(c, tiles(s ^ 2, &[20, 100]), None, None);
    must_pass(&o, &n, 2);
    assert_eq!(n.1, n.2, "one answer per ray without caustic requests");
}

#[test]
fn a_flipped_output_bit_is_caught_at_its_cycle() {
    ctrl::flips_are_caught_at_their_cycles(
        &[(900, "ray_o", 100), (700, "res_ready_o", 0)],
        |inject| lockstep(small_cfg(seed()), tiles(seed(), &[20]), Some(inject), None).0,
    );
}

/// The first cycle at which the mutated model's outputs differ from the clean model's.
fn first_difference(c: &ControllerStimCfg, t: &[TileIn], mutation: ControllerMutation) -> u64 {
    let (mut a, mut b) = (Controller::new(), Controller::new());
    b.mutation = Some(mutation);
    let mut stim = ControllerStim::new(&a.ports().clone(), c.clone(), t);
    ctrl::first_difference(&mut a, &mut b, &mut stim, 2_000_000)
}

#[test]
fn model_mutations_are_caught_where_they_show() {
    for m in [
        ControllerMutation::WaccBit,
        ControllerMutation::HashDim,
        ControllerMutation::CellPick,
        ControllerMutation::DropLink,
        ControllerMutation::LinkWeightBit,
    ] {
        let link = matches!(
            m,
            ControllerMutation::DropLink | ControllerMutation::LinkWeightBit
        );
        let mut c = if link {
            ic_cfg(seed() ^ 7, 1.5)
        } else {
            small_cfg(seed() ^ 7)
        };
        c.is = m == ControllerMutation::CellPick;
        let t = tiles(seed() ^ 7, &[25]);
        let want = first_difference(&c, &t, m);
        let (o, _) = lockstep(c, t, None, Some(m));
        ctrl::caught_where_it_shows(&o, want, &format!("{m:?}"));
    }
}

/// A wrong expectation (one bit of one Table 7.5 word) is reported by the scoreboard at that
/// ray, while RTL and model still agree.
#[test]
fn the_scoreboard_catches_a_wrong_weight_bit() {
    let mut c = small_cfg(seed() ^ 9);
    // Bit 89 is W_acc's red channel's least significant bit.
    c.corrupt_ray = Some((0, 5, 89));
    let (o, n) = lockstep(c, tiles(seed() ^ 9, &[15]), None, None);
    assert!(o.mismatch.is_none());
    assert_eq!(n.3.len(), 1, "{:?}", n.3);
    assert!(n.3[0].contains("tile 0 ray 5"), "{:?}", n.3);
}

#[test]
fn an_answer_changed_while_refused_trips_the_assumption() {
    let mut c = small_cfg(seed() ^ 0x5a);
    // Caustic answers come back fast, while the request pass's init commands hold the port.
    c.violate_from = Some(300);
    c.max_delay = 20;
    let t = tiles(seed() ^ 0x5a, &[100]);
    let mut m = Controller::new();
    let ports = m.ports().clone();
    let (o, at) = ctrl::lockstep(
        &mut m,
        &PM_CONTROLLER,
        &Options::default(),
        move || ControllerStim::new(&ports, c.clone(), &t),
        |s: &ControllerStim| s.violated,
    );
    ctrl::assumption_fires_at(&o, at, "an answer was refused after cycle 300");
}

#[test]
fn the_watchdog_ends_a_run_whose_answers_never_come() {
    let mut c = small_cfg(seed());
    c.drop_answers = true;
    c.watchdog = 5000;
    let (o, n) = lockstep(c, tiles(seed(), &[10]), None, None);
    assert!(o.mismatch.is_none());
    assert_eq!(n.0, 0);
    let why = o.stopped.expect("the watchdog must stop the run");
    assert!(why.starts_with("watchdog"), "{why}");
}

#[test]
fn configurations_the_top_does_not_do_are_refused() {
    use pm_testbench::stim::controller::scene_config;
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../scenes/cornell_box.toml");
    // The defaults (caching and importance sampling on) are taken.
    let mut sc = pm_model::scene::load_with_run_overrides(&path, &[]).unwrap();
    sc.set_image_size(32, 32);
    let (_, _, _, is, ic) = scene_config(&sc).unwrap();
    assert!(is && ic);
    for (o, size, what) in [
        (
            vec!["pixel_samples=2".to_string()],
            (32, 32),
            "pixel sample",
        ),
        (
            vec!["ic_scope=\"neighbours\"".to_string()],
            (32, 32),
            "ic_scope",
        ),
    ] {
        let mut sc = pm_model::scene::load_with_run_overrides(&path, &o).unwrap();
        sc.set_image_size(size.0, size.1);
        let e = scene_config(&sc).unwrap_err().to_string();
        assert!(e.contains(what), "{e}");
    }
}

/// `eye_samples` and `shadow_strata` are the ray caster's: it still sends one Table 7.2 packet
/// per pixel (docs/render.md, "Anti-aliasing"), so the top takes them.
#[test]
fn eye_samples_and_shadow_strata_are_taken() {
    use pm_testbench::stim::controller::scene_config;
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../scenes/cornell_box.toml");
    for o in [
        vec!["eye_samples=4".to_string()],
        vec!["shadow_strata=true".to_string()],
        vec![
            "eye_samples=16".to_string(),
            "shadow_strata=true".to_string(),
        ],
    ] {
        let mut sc = pm_model::scene::load_with_run_overrides(&path, &o).unwrap();
        sc.set_image_size(32, 32);
        scene_config(&sc).unwrap_or_else(|e| panic!("{o:?}: {e}"));
    }
}

/// A recorded tile of `cornell_caustics` with `eye_samples = 4` and `shadow_strata` (16 x 16,
/// the scene's caching and importance sampling, N_FG 4): its Table 7.2 packets differ from the
/// one-eye-ray render's, the golden flow still equals the recording and the golden image, and
/// the RTL and model finish the tile bit-identical with 0 mismatches.
#[test]
fn a_recorded_tile_with_eye_samples_and_shadow_strata_finishes_bit_identical() {
    use pm_testbench::stim::controller::{check_against_recording, recorded_tiles};
    use pm_testbench::stim::ctrl_tile_store::record_scene;
    let base = [
        "global_photons=4000",
        "caustic_photons=4000",
        "final_gather_rays=4",
    ];
    let mut set = base.to_vec();
    set.extend(["eye_samples=4", "shadow_strata=true"]);
    let (sc, img, rec) = record_scene("cornell_caustics.toml", &set, 16, 16).unwrap();
    let (_, _, one) = record_scene("cornell_caustics.toml", &base, 16, 16).unwrap();
    assert_ne!(
        rec.stream(0, "rc_to_ctrl"),
        one.stream(0, "rc_to_ctrl"),
        "eye_samples = 4 must change the ray caster's packets"
    );
    let t = recorded_tiles(&rec, 1).unwrap();
    let c = ControllerStimCfg::replaying(seed(), &sc, &rec).unwrap();
    let stim = ControllerStim::new(&ControllerPorts::new().map, c.clone(), &t);
    let x = &stim.expectations()[0];
    let d = check_against_recording(x, &rec, 0, &|xo, yo| img.get(xo, yo));
    assert!(d.is_empty(), "{d:?}");
    assert!(!x.rays.is_empty(), "no rays");
    let (o, counts) = lockstep(c, t, None, None);
    must_pass(&o, &counts, 1);
    println!(
        "eye_samples 4, shadow_strata: 1 tile, {} rays, {} results, {} cycles, 0 mismatches",
        counts.1, counts.2, o.cycles
    );
}

/// Edge tiles (docs/controller.md, "Edge tiles"): a 40 x 24 render of both scenes (tiles 3 x 2,
/// the right column 8 pixels wide, the bottom row 8 high; the scenes' caching and importance
/// sampling, N_FG 4), its edge tiles padded to full tiles with "no hit" packets: the golden
/// flow's requests and rays still equal the recorded ones (the padding changes no lookup, key,
/// request or ray), the in-image pixels the golden image, and the RTL and model finish every
/// tile, the padding included, with 0 mismatches.
#[test]
fn recorded_edge_tiles_finish_bit_identical_to_the_golden_render() {
    use pm_testbench::stim::controller::{check_against_recording, recorded_tiles};
    use pm_testbench::stim::ctrl_tile_store::record_scene;
    for scene in ["cornell_box.toml", "cornell_caustics.toml"] {
        let set = [
            "global_photons=4000",
            "caustic_photons=4000",
            "final_gather_rays=4",
        ];
        let (sc, img, rec) = record_scene(scene, &set, 40, 24).unwrap();
        let t = recorded_tiles(&rec, 6).unwrap();
        let pad: Vec<usize> = t.iter().map(|t| t.padding.len()).collect();
        assert_eq!(pad, [0, 0, 128, 128, 128, 192], "{scene}");
        let c = ControllerStimCfg::replaying(seed(), &sc, &rec).unwrap();
        let stim = ControllerStim::new(&ControllerPorts::new().map, c.clone(), &t);
        for (k, x) in stim.expectations().iter().enumerate() {
            let k = k as u32;
            let (x0, y0) = ((k % 3) * 16, (k / 3) * 16);
            let d = check_against_recording(x, &rec, k, &|xo, yo| img.get(x0 + xo, y0 + yo));
            assert!(d.is_empty(), "{scene}: {d:?}");
            assert_eq!(x.pixels.len(), 256, "{scene} tile {k}");
        }
        // The edge tiles do work (a corner tile may see past the box: no hit, no ray).
        let edge_rays: usize = stim.expectations()[2..].iter().map(|x| x.rays.len()).sum();
        assert!(edge_rays > 0, "{scene}: no rays in the edge tiles");
        let (o, counts) = lockstep(c, t, None, None);
        must_pass(&o, &counts, 6);
        println!(
            "{scene} 40 x 24: 6 tiles, {} rays, {} results, {} cycles (tile ends {:?}), 0 \
             mismatches",
            counts.1, counts.2, o.cycles, counts.4
        );
    }
}
