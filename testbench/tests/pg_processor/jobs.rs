//! The processor test's jobs (`testbench/tests/pg_processor.rs`): random jobs on traced maps,
//! Cornell-box jobs near stored photons and a render's recorded requests, each with the
//! functional gatherer's answer as its expected result.

use super::*;

pub(super) fn seed(name: &str) -> u64 {
    pm_model::sampling::seed_from_env(name, 0x9e_0001)
}

pub(super) fn load(name: &str) -> Scene {
    let path = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../scenes")
        .join(name);
    scene::load(&path).unwrap_or_else(|e| panic!("{e}"))
}

/// Traced images of a scene: (global, caustic).
pub(super) fn images(s: &Scene, global: u64, caustic: u64) -> (Vec<u8>, Option<Vec<u8>>) {
    let o = TraceOptions {
        global_photons: global,
        caustic_photons: caustic,
        ..TraceOptions::from_run(s.run())
    };
    let m = trace_photons(s, &o).unwrap_or_else(|e| panic!("{e}"));
    (m.global.to_image(), m.caustic.map(|c| c.to_image()))
}

pub(super) fn words(bits: &PacketBits, n: usize) -> Vec<u32> {
    let mut w = vec![0u32; n.div_ceil(32)];
    for (i, b) in bits.iter().by_vals().enumerate().take(n) {
        if b {
            w[i / 32] |= 1 << (i % 32);
        }
    }
    w
}

pub(super) fn fp(rng: &mut Pcg64, hi: f64) -> Fp16 {
    Fp16::from_f64(rng.random_range(0.0..hi))
}

pub(super) fn rgb(rng: &mut Pcg64, hi: f64) -> Rgb16 {
    Rgb16 {
        r: fp(rng, hi),
        g: fp(rng, hi),
        b: fp(rng, hi),
    }
}

pub(super) fn random_dir(rng: &mut Pcg64) -> QDir {
    loop {
        let v = DVec3::new(
            rng.random_range(-1.0..1.0),
            rng.random_range(-1.0..1.0),
            rng.random_range(-1.0..1.0),
        );
        if v.length_squared() > 0.01 && v.length_squared() <= 1.0 {
            return QDir::encode(v).unwrap();
        }
    }
}

/// Where jobs are placed.
#[derive(Clone, Copy, PartialEq)]
pub(super) enum Place {
    /// Near a stored photon (mostly with its arrival hemisphere as the normal).
    NearPhotons,
    /// Anywhere in the position frame (mostly empty space).
    Anywhere,
}

/// Random jobs of all kinds with the functional gatherer's answers as expected results.
pub(super) fn make_jobs(
    g: &Gatherer<'_>,
    n: usize,
    place: Place,
    hit_p: f64,
    rng: &mut Pcg64,
    stats: &mut GatherStats,
) -> Vec<PgJob> {
    make_jobs_of(g, n, place, hit_p, &[0, 1, 2], rng, stats)
}

/// Random jobs of `kinds` (drawn uniformly).
pub(super) fn make_jobs_of(
    g: &Gatherer<'_>,
    n: usize,
    place: Place,
    hit_p: f64,
    kinds: &[u8],
    rng: &mut Pcg64,
    stats: &mut GatherStats,
) -> Vec<PgJob> {
    let p = g.params;
    let res_w = GatherResult::bus_width(&p);
    let req_w = GatherRequest::bus_width(&p);
    let mut jobs = Vec::with_capacity(n);
    for _ in 0..n {
        let kind = kinds[rng.random_range(0..kinds.len())];
        let view = match (&g.caustic, kind) {
            (Some(c), job_kind::CAUSTIC) if !c.view.is_empty() => &c.view,
            _ => &g.global.view,
        };
        let (x, n) = if place == Place::NearPhotons && !view.is_empty() {
            let node = rng.random_range(1..=view.len());
            let ph = view.record(node).unwrap().photon;
            let c = ph.coords();
            let j = |v: u16, rng: &mut Pcg64| {
                (i32::from(v) + rng.random_range(-40..=40)).clamp(0, 65535) as u16
            };
            let x = QPos {
                x: j(c[0], rng),
                y: j(c[1], rng),
                z: j(c[2], rng),
            };
            let n = if rng.random_bool(0.7) {
                QDir::encode(-ph.dir().decode()).unwrap()
            } else {
                random_dir(rng)
            };
            (x, n)
        } else {
            (
                QPos {
                    x: rng.random(),
                    y: rng.random(),
                    z: rng.random(),
                },
                random_dir(rng),
            )
        };
        let tag = rng.random_bool(0.5);
        let ofs = PixelOffset::new(rng.random_range(0..16), rng.random_range(0..16)).unwrap();
        let f_p = PartialBrdf {
            n,
            f_d: rgb(rng, 0.4),
        };
        let (bits, expect) = match kind {
            job_kind::FINAL_GATHER => {
                let hit = FgHit {
                    tag,
                    ofs,
                    hit: rng.random_bool(hit_p),
                    y: x,
                    w_acc: rgb(rng, 2.0),
                    w_ic: fp(rng, 2.0),
                    f_p,
                };
                let r = GatherResult::FinalGather(g.fg(&hit, stats));
                (
                    words(&encode(&hit, &p).unwrap(), req_w),
                    words(&r.encode(&p).unwrap(), res_w),
                )
            }
            job_kind::CAUSTIC => {
                let req = CausticRequest {
                    tag,
                    ofs,
                    x,
                    omega_o: random_dir(rng),
                    w_acc: rgb(rng, 2.0),
                    f_p,
                };
                let r = GatherResult::Caustic(g.caustic(&req, stats));
                (
                    words(&GatherRequest::Caustic(req).encode(&p).unwrap(), req_w),
                    words(&r.encode(&p).unwrap(), res_w),
                )
            }
            _ => {
                let req = IsRavgRequest { tag, ofs, x, n };
                let r = GatherResult::IsRavg(g.is_ravg(&req, stats));
                (
                    words(&GatherRequest::IsRavg(req).encode(&p).unwrap(), req_w),
                    words(&r.encode(&p).unwrap(), res_w),
                )
            }
        };
        jobs.push(PgJob { kind, bits, expect });
    }
    jobs
}

/// Jobs whose expected result carries a non-zero value above the header bits (tag, type,
/// offset: bits 10:0), ignoring an IS/Ravg result's "no Ravg" code.
pub(super) fn nonzero_results(jobs: &[PgJob]) -> usize {
    (0..3).map(|k| nonzero_of_kind(jobs, k)).sum()
}

/// [`nonzero_results`] for one job kind.
pub(super) fn nonzero_of_kind(jobs: &[PgJob], kind: u8) -> usize {
    jobs.iter()
        .filter(|j| j.kind == kind)
        .filter(|j| {
            let mut w = j.expect.clone();
            w[0] &= !0x7ff;
            if j.kind == job_kind::IS_RAVG {
                // r_avg in bits 26:11: drop it, keep the energy table.
                w[0] &= !(0xffff << 11);
            }
            w.iter().any(|&x| x != 0)
        })
        .count()
}

pub(super) struct Setup {
    pub(super) jobs: Rc<Vec<PgJob>>,
    pub(super) cfg: Vec<u32>,
    pub(super) image: Vec<u8>,
}

pub(super) fn setup(
    global: &[u8],
    caustic: Option<&[u8]>,
    k: usize,
    radius: f64,
    n: usize,
    place: Place,
    rng: &mut Pcg64,
) -> (Setup, GatherStats) {
    setup_of(global, caustic, k, radius, n, place, &[0, 1, 2], 0.9, rng)
}

/// `n` jobs of `kinds` near the stored photons of the Cornell box (20k global photons, no
/// caustic map, k = 50, the scene's radius): full lists.
pub(super) fn cornell_setup(seed: u64, n: usize, kinds: &[u8], hit_p: f64) -> (Setup, GatherStats) {
    let s = load("cornell_box.toml");
    let (g, c) = images(&s, 20_000, 0);
    let mut rng = Pcg64::seed_from_u64(seed);
    let radius = s.run().max_radius;
    setup_of(
        &g,
        c.as_deref(),
        50,
        radius,
        n,
        Place::NearPhotons,
        kinds,
        hit_p,
        &mut rng,
    )
}

#[allow(clippy::too_many_arguments)]
pub(super) fn setup_of(
    global: &[u8],
    caustic: Option<&[u8]>,
    k: usize,
    radius: f64,
    n: usize,
    place: Place,
    kinds: &[u8],
    hit_p: f64,
    rng: &mut Pcg64,
) -> (Setup, GatherStats) {
    let (image, cbase) = RecordMemory::unified(global, caustic);
    let gm = ImageMap::new(MapView::parse(global).unwrap(), k, radius).unwrap();
    let cm = caustic.map(|c| ImageMap::new(MapView::parse(c).unwrap(), k, radius).unwrap());
    let cfg = PgConfig::from_maps(&gm, cm.as_ref(), cbase).unwrap();
    let g = Gatherer {
        global: gm,
        caustic: cm,
        params: Params::HARDWARE,
    };
    let mut stats = GatherStats::default();
    let jobs = make_jobs_of(&g, n, place, hit_p, kinds, rng, &mut stats);
    (
        Setup {
            jobs: Rc::new(jobs),
            cfg: cfg.to_words(),
            image,
        },
        stats,
    )
}

/// The jobs of a recorded render of `scene` at `size` x `size` (`render --record`, the
/// gatherer's input streams of its first tile): every final-gather hit and controller
/// request, interleaved as the recording lists them per port (at most `cap` of each), with the
/// functional gatherer's answers as expected results.
pub(super) fn recorded(scene_name: &str, size: u32, cap: usize) -> Setup {
    let scene = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../scenes")
        .join(scene_name);
    let mut s = scene::load(&scene).unwrap();
    s.set_image_size(size, size);
    let dir =
        std::env::temp_dir().join(format!("pm_pgproc_rec_{}_{scene_name}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    driver::run(&s, Numerics::Packet, Some(&dir), &Quiet).unwrap();
    let tiles = read_tiles(&dir).unwrap();
    let rec = pm_model::render::streams::read(&dir).unwrap_or_else(|e| panic!("{e}"));
    let rs = real_setup_of(&rec).unwrap();
    let global = std::fs::read(dir.join("global.pmkd")).unwrap();
    let caustic = std::fs::read(dir.join("caustic.pmkd")).ok();
    let (image, _) = RecordMemory::unified(&global, caustic.as_deref());
    let t = &tiles[0];
    let mut jobs = Vec::new();
    let (mut fg, mut req) = (t.fg.iter().take(cap), t.req.iter().take(cap));
    loop {
        let (a, b) = (fg.next(), req.next());
        if a.is_none() && b.is_none() {
            break;
        }
        if let Some(w) = a {
            let expect = (rs.oracle)(JobKind::FinalGather, w);
            jobs.push(PgJob {
                kind: job_kind::FINAL_GATHER,
                bits: w.clone(),
                expect,
            });
        }
        if let Some(w) = b {
            let (kind, jk) = if w[0] >> 1 & 1 == 1 {
                (job_kind::IS_RAVG, JobKind::IsRavg)
            } else {
                (job_kind::CAUSTIC, JobKind::Caustic)
            };
            let expect = (rs.oracle)(jk, w);
            jobs.push(PgJob {
                kind,
                bits: w.clone(),
                expect,
            });
        }
    }
    let _ = std::fs::remove_dir_all(&dir);
    Setup {
        jobs: Rc::new(jobs),
        cfg: rs.pg_cfg.clone(),
        image,
    }
}
