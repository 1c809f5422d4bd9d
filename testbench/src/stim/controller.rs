//! Stimulus of `rtl/pm_controller.sv` (cycle model `pm_model::hw::controller`, test
//! `tests/controller.rs`, co-simulation `cosim/controller.rs`): the ray caster's Table 7.2
//! packets of a sequence of full tiles (recorded, edge tiles padded to full tiles with "no hit"
//! packets ([`pad_tile`]), or random with chosen hit patterns), the
//! photon gatherer's Table 7.6 answers to every request and ray the controller sends (the
//! recorded results, random ones, or zeros as for rays that all escape), returned out of order
//! after random delays (or all held and returned in reverse), consumers that stall.
//!
//! The scoreboard is the golden tile flow (`render/tile.rs`), irradiance caching and
//! importance sampling on or off: per tile the caustic and IS/Ravg requests in pixel order
//! (`stim::ctrl_req_issue::golden_requests`), with caching the lookups in pixel order
//! (`datapath::ic_lookup`: a pixel with usable records links to them, one without becomes a
//! record), the rays of every final-gathering pixel (`datapath::fg_ray`, with the pixel's
//! `HwTable` when importance sampling is on) in `controller::reorder::send_order`, each as its
//! Table 7.5 packet (`datapath::fg_origin`, `rgb_scale(pixel_weight(W_acc, f_d), W_IC)`), and
//! every pixel as `render::accum::Accum` of `L_direct`, the results given and its links'
//! `rgb_mul(weight, E_j)`. With a recording, those
//! expectations are first checked against the recorded streams and the pixels against the
//! golden render's image ([`recorded_tiles`]).

use super::common::{Producer, ReadyPattern, RESET_CYCLES};
use crate::harness::lockstep::Stimulus;
use anyhow::Context;
use pm_model::controller::datapath::{self as cdp, CtrlConfig, HwRecord, HwTable};
use pm_model::controller::packets::FgRay;
use pm_model::controller::reorder::send_order;
use pm_model::gatherer::packets::{CausticResult, FgResult, GatherResult, IsRavgResult};
use pm_model::hw::controller::{res_w, ControllerPorts};
use pm_model::num::{Fp16, QDir};
use pm_model::packet::{decode, encode, Family, PacketBits, PixelOffset, Rgb16};
use pm_model::params::Params;
use pm_model::ray_caster::packets::EyeResult;
use pm_model::render::accum::Accum;
use pm_model::scene::Reorder;
use pm_model::sim::PortMap;
use rand::seq::IndexedRandom;
use rand::{Rng, SeedableRng};
use rand_pcg::Pcg64;
use std::collections::VecDeque;

/// Where the gatherer's answers come from.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Answers {
    /// The tile's recorded Table 7.6 results (caustic by pixel, final gather by send index).
    Recorded,
    /// Random non-negative colours.
    Random,
    /// Zero final-gather results (every ray escaped) and random caustic results.
    Escape,
}

/// The order answers return in.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Order {
    /// Each answer after a random delay of up to `max_delay` cycles, picked at random among
    /// the due ones.
    Random,
    /// Every answer of the tile held until its last ray has left, then last first.
    Reverse,
}

/// One tile as the stimulus plays it.
#[derive(Clone, Debug)]
pub struct TileIn {
    /// The Table 7.2 packets in arrival order (256, row-major).
    pub eye: Vec<EyeResult>,
    /// Recorded Table 7.6 results: caustic per pixel address, final gather in send order.
    pub caustic: Vec<Option<Rgb16>>,
    pub fg: Vec<(Rgb16, Rgb16)>,
    /// Recorded IS/Ravg results per pixel address: `R_avg` and the energy table's cells.
    pub is_ravg: Vec<Option<(Fp16, Vec<Fp16>)>>,
    /// An edge tile's out-of-frame addresses, "no hit" padding packets among `eye` (their
    /// pixels are dropped by the frame buffer; empty for a full tile).
    pub padding: Vec<u8>,
}

/// Configuration of [`ControllerStim`].
#[derive(Clone, Debug)]
pub struct ControllerStimCfg {
    pub seed: u64,
    pub ctrl: CtrlConfig,
    /// The pass's random seed (`tile.rs` `ctrl_seed`).
    pub ctrl_seed: u64,
    pub caustic: bool,
    /// Importance sampling (`cfg_is_i`): an IS/Ravg request per hit pixel, its answer's table
    /// drawing the pixel's rays.
    pub is: bool,
    /// Irradiance caching (`cfg_ic_i`): an IS/Ravg request per hit pixel, its `R_avg` the
    /// record radius; only the pixels without usable records final-gather.
    pub ic: bool,
    /// Random answers: every IS/Ravg answer's `R_avg` (`None`: random binary16s, subnormals
    /// and large values among them).
    pub r_avg: Option<Fp16>,
    /// `direction_bins` (1 for `reorder = "none"`).
    pub bins: u32,
    pub answers: Answers,
    pub order: Order,
    pub max_delay: u64,
    pub req_drain: ReadyPattern,
    pub ray_drain: ReadyPattern,
    pub pix_drain: ReadyPattern,
    /// Cycles without any handshake before the stimulus gives up (the watchdog).
    pub watchdog: u64,
    /// Never answer (a gatherer that died: the watchdog must end the run).
    pub drop_answers: bool,
    /// Flip bit `.2` of the expected ray `.1` of tile `.0` (proves the scoreboard can fail).
    pub corrupt_ray: Option<(usize, usize, usize)>,
    /// Break the protocol at the first refused answer from this cycle on: change the word on
    /// offer (the RTL's `m_res_stable` must fire).
    pub violate_from: Option<u64>,
    /// `cfg_tile0_i`: the frame index of the first tile (even).
    pub tile0: u32,
}

impl ControllerStimCfg {
    pub fn new(seed: u64, ctrl: CtrlConfig) -> Self {
        ControllerStimCfg {
            seed,
            ctrl,
            ctrl_seed: pm_model::sampling::mix64(seed),
            caustic: true,
            is: false,
            ic: false,
            r_avg: None,
            bins: 8,
            answers: Answers::Random,
            order: Order::Random,
            max_delay: 400,
            req_drain: ReadyPattern::new(200, 2),
            ray_drain: ReadyPattern::new(200, 2),
            pix_drain: ReadyPattern::new(200, 2),
            watchdog: 20_000,
            drop_answers: false,
            corrupt_ray: None,
            violate_from: None,
            tile0: 0,
        }
    }

    /// The configuration that replays `rec`, a recording of `scene`, with the recorded answers:
    /// the scene's controller settings ([`scene_config`], which refuses what the top does not
    /// do) and the recording's caustic map.
    pub fn replaying(
        seed: u64,
        scene: &pm_model::scene::Scene,
        rec: &super::ctrl_tile_store::Recording,
    ) -> anyhow::Result<Self> {
        let (ctrl, ctrl_seed, bins, is, ic) = scene_config(scene)?;
        Ok(ControllerStimCfg {
            ctrl_seed,
            bins,
            is,
            ic,
            caustic: rec.caustic,
            answers: Answers::Recorded,
            ..Self::new(seed, ctrl)
        })
    }
}

/// A tile's expectations: requests, rays (with the index of their answer), answers, pixels.
#[derive(Clone, Debug, Default)]
pub struct Expect {
    pub reqs: Vec<Vec<u32>>,
    pub rays: Vec<Vec<u32>>,
    /// Per request its answer (caustic or IS/Ravg result words).
    pub req_answers: Vec<Vec<u32>>,
    /// Per ray (in send order) its answer.
    pub ray_answers: Vec<Vec<u32>>,
    /// Per pixel address (tag, pixel, rgb bits) of the finished tile.
    pub pixels: Vec<(bool, u8, u64)>,
    /// Irradiance caching: the tile's records (final-gathering pixels) and links.
    pub records: usize,
    pub links: usize,
    /// The tile's padding addresses ([`TileIn::padding`]): finished, but not in the image.
    pub padding: Vec<u8>,
}

fn words(b: &PacketBits) -> Vec<u32> {
    b.as_raw_slice().to_vec()
}

fn rgb_bits(c: Rgb16) -> u64 {
    u64::from(c.r.to_bits()) | u64::from(c.g.to_bits()) << 16 | u64::from(c.b.to_bits()) << 32
}

fn random_rgb(r: &mut Pcg64) -> Rgb16 {
    let mut f = || match r.random_range(0..6) {
        0 => Fp16::ZERO,
        1 => Fp16::from_bits(r.random_range(0..0x400)),
        _ => Fp16::from_bits(r.random_range(0x1000..0x5000)),
    };
    Rgb16 {
        r: f(),
        g: f(),
        b: f(),
    }
}

/// Pad a result to the bus width.
fn bus(w: Vec<u32>) -> Vec<u32> {
    let mut v = w;
    v.resize(res_w().div_ceil(32), 0);
    v
}

/// Random energy cells: zeros, subnormals and normals, now and then a table without energy.
fn random_cells(r: &mut Pcg64) -> Vec<Fp16> {
    let empty = r.random_range(0..8) == 0;
    (0..Params::HARDWARE.c_j())
        .map(|_| match r.random_range(0..5) {
            _ if empty => Fp16::ZERO,
            0 => Fp16::ZERO,
            1 => Fp16::from_bits(r.random_range(0..0x400)),
            _ => Fp16::from_bits(r.random_range(0x1000..0x6000)),
        })
        .collect()
}

/// The golden tile flow (caching as `c.ic`, importance sampling as `c.is`) for tile `k` (hash
/// tile index `k`, tag `k mod 2`).
pub fn expect_tile(c: &ControllerStimCfg, k: u32, t: &TileIn, r: &mut Pcg64) -> Expect {
    let params = &Params::HARDWARE;
    let tag = k % 2 == 1;
    let need_is = c.is || c.ic;
    let mut x = Expect {
        padding: t.padding.clone(),
        ..Expect::default()
    };
    let mut acc: Vec<Accum> = vec![Accum::default(); 256];
    let mut irr: Vec<Accum> = vec![Accum::default(); 256];
    let mut stored: Vec<(usize, QDir, Fp16)> = Vec::new();
    let mut tables: Vec<Option<HwTable>> = vec![None; 256];
    let mut radius: Vec<Fp16> = vec![Fp16::ZERO; 256];
    for e in &t.eye {
        let p = usize::from(e.ofs.yo << 4 | e.ofs.xo);
        acc[p] = Accum::default();
        acc[p].add_fp16(e.l_direct);
        let reqs = super::ctrl_req_issue::golden_requests(e, c.caustic, need_is);
        for (j, q) in reqs.into_iter().enumerate() {
            x.reqs.push(q);
            if need_is && j == usize::from(c.caustic) {
                let (r_avg, cells) = match (c.answers, t.is_ravg.get(p).cloned().flatten()) {
                    (Answers::Recorded, Some(v)) => v,
                    (Answers::Recorded, None) => panic!("tile {k}: no recorded IS/Ravg result"),
                    _ => (
                        c.r_avg
                            .unwrap_or_else(|| Fp16::from_bits(r.random_range(0..0x7c00))),
                        random_cells(r),
                    ),
                };
                if c.is {
                    tables[p] = Some(HwTable::new(&cells, c.ctrl.floor_q8));
                }
                radius[p] = cdp::record_radius(r_avg, &c.ctrl).0;
                let res = GatherResult::IsRavg(IsRavgResult {
                    tag,
                    ofs: e.ofs,
                    r_avg,
                    p_li: cells,
                });
                x.req_answers
                    .push(bus(words(&res.encode(params).expect("results encode"))));
                continue;
            }
            let fp = match (c.answers, t.caustic.get(p).copied().flatten()) {
                (Answers::Recorded, Some(v)) => v,
                (Answers::Recorded, None) => panic!("tile {k}: no recorded caustic result"),
                _ => random_rgb(r),
            };
            acc[p].add_fp16(fp);
            let res = GatherResult::Caustic(CausticResult {
                tag,
                ofs: e.ofs,
                fp_part: fp,
            });
            x.req_answers
                .push(bus(words(&res.encode(params).expect("results encode"))));
        }
    }
    let rgb_w = |e: &EyeResult| {
        pm_model::render::rgb16(glam::DVec3::new(
            e.w_acc.r.to_f64(),
            e.w_acc.g.to_f64(),
            e.w_acc.b.to_f64(),
        ))
    };
    // Irradiance caching in arrival order (tile.rs step 3), then the final-gathering pixels'
    // rays.
    let mut records: Vec<HwRecord> = Vec::new();
    let mut links: Vec<Vec<(usize, Rgb16)>> = vec![Vec::new(); 256];
    for e in t.eye.iter().filter(|e| e.hit) {
        let p = usize::from(e.ofs.yo << 4 | e.ofs.xo);
        if c.ic {
            let uses = cdp::ic_lookup(e.x, e.n, &records, &c.ctrl);
            if !uses.is_empty() {
                let wf = cdp::pixel_weight(rgb_w(e), e.f_p.f_d);
                for (j, w) in uses {
                    links[usize::from(records[j].pixel)].push((p, cdp::rgb_scale(wf, w)));
                    x.links += 1;
                }
                continue;
            }
            records.push(HwRecord {
                pixel: p as u8,
                x: e.x,
                n: e.n,
                r: radius[p],
            });
        }
        x.records += 1;
        for ray in 0..c.ctrl.n_fg {
            let (code, w_ic) = cdp::fg_ray(
                c.ctrl_seed,
                c.tile0 + k,
                e.ofs,
                ray as u16,
                e.n,
                tables[p].as_ref(),
                &c.ctrl,
            );
            stored.push((p, code, w_ic));
        }
    }
    let codes: Vec<QDir> = stored.iter().map(|s| s.1).collect();
    let (reorder, bins) = if c.bins == 1 {
        (Reorder::None, 8)
    } else {
        (Reorder::Binned, c.bins)
    };
    let order = send_order(&codes, reorder, bins);
    let by_pix: std::collections::HashMap<usize, &EyeResult> = t
        .eye
        .iter()
        .map(|e| (usize::from(e.ofs.yo << 4 | e.ofs.xo), e))
        .collect();
    for (i, &o) in order.iter().enumerate() {
        let (p, code, w_ic) = stored[o];
        let e = by_pix[&p];
        let w = rgb_w(e);
        let ray = FgRay {
            tag,
            ofs: e.ofs,
            x: cdp::fg_origin(e.x, e.n),
            omega_i: code,
            w_acc: cdp::rgb_scale(cdp::pixel_weight(w, e.f_p.f_d), w_ic),
            w_ic,
        };
        x.rays
            .push(words(&encode(&ray, params).expect("rays encode")));
        let (fp, ep) = match c.answers {
            Answers::Recorded => *t
                .fg
                .get(i)
                .unwrap_or_else(|| panic!("tile {k}: no recorded result for ray {i}")),
            Answers::Random => (random_rgb(r), random_rgb(r)),
            Answers::Escape => (Rgb16::default(), Rgb16::default()),
        };
        acc[p].add_fp16(fp);
        irr[p].add_fp16(ep);
        let res = GatherResult::FinalGather(FgResult {
            tag,
            ofs: e.ofs,
            fp_part: fp,
            e_part: ep,
        });
        x.ray_answers
            .push(bus(words(&res.encode(params).expect("results encode"))));
    }
    // The records' irradiance through the linked lists (tile.rs step 6).
    for (rec, list) in links.iter().enumerate() {
        let e16 = irr[rec].fp16();
        for &(dep, w) in list {
            acc[dep].add_fp16(cdp::rgb_mul(w, e16));
        }
    }
    x.pixels = (0..256)
        .map(|p| (tag, p as u8, rgb_bits(acc[p].fp16())))
        .collect();
    x
}

/// A random full tile: every pixel a hit with chance `hit_pct` percent.
pub fn random_tile(r: &mut Pcg64, k: u32, hit_pct: u32) -> TileIn {
    let eye = super::ctrl_tile_store::tile_offsets(256)
        .into_iter()
        .map(|ofs| {
            let mut e = super::ctrl_tile_store::random_eye(r, k % 2 == 1, ofs, 0);
            e.hit = r.random_range(0..100) < hit_pct;
            if !e.hit {
                e.x = Default::default();
                e.n = Default::default();
                e.f_p = Default::default();
            }
            e
        })
        .collect();
    TileIn {
        eye,
        caustic: Vec::new(),
        fg: Vec::new(),
        is_ravg: Vec::new(),
        padding: Vec::new(),
    }
}

/// Edge tiles (docs/controller.md, "Edge tiles"): the ray caster sends `pm_controller` a full
/// 16 x 16 tile, its in-image pixels' packets (`addrs`, their addresses in arrival order, which
/// must increase: the golden tile loop's row-major order) at their addresses and a "no hit"
/// packet ([`padding_packet`]) at every other. Per address 0..256 the index into `addrs` of its
/// packet, `None` for padding. A full tile's is the identity.
pub fn edge_tile_slots(addrs: &[u8]) -> anyhow::Result<Vec<Option<usize>>> {
    anyhow::ensure!(
        addrs.windows(2).all(|w| w[0] < w[1]),
        "the tile's Table 7.2 packets are not in increasing pixel order: {addrs:?}"
    );
    let mut slots = vec![None; 256];
    for (i, &a) in addrs.iter().enumerate() {
        slots[usize::from(a)] = Some(i);
    }
    Ok(slots)
}

/// The ray caster's "no hit" packet for an out-of-frame pixel `addr` of an edge tile: no
/// diffuse hit and zero `l_direct`, so the controller issues no request, no lookup and no ray
/// for it, and its finished pixel (zero) is dropped by the frame buffer.
pub fn padding_packet(tag: bool, addr: u8) -> EyeResult {
    EyeResult {
        tag,
        ofs: ofs_of(addr),
        ..EyeResult::default()
    }
}

/// A recorded tile's packets padded to a full tile ([`edge_tile_slots`]): the packets and the
/// padding addresses.
pub fn pad_tile(eye: Vec<EyeResult>) -> anyhow::Result<(Vec<EyeResult>, Vec<u8>)> {
    anyhow::ensure!(!eye.is_empty(), "a tile without any Table 7.2 packet");
    let tag = eye[0].tag;
    let addrs: Vec<u8> = eye.iter().map(|e| e.ofs.yo << 4 | e.ofs.xo).collect();
    let slots = edge_tile_slots(&addrs)?;
    let mut padding = Vec::new();
    let full = slots
        .iter()
        .enumerate()
        .map(|(a, s)| match s {
            Some(i) => eye[*i].clone(),
            None => {
                padding.push(a as u8);
                padding_packet(tag, a as u8)
            }
        })
        .collect();
    Ok((full, padding))
}

/// The recorded tiles `0..n` of a render with caching off (`rec`,
/// read by `stim::ctrl_tile_store::read_recording`), with their recorded answers; edge tiles
/// padded to full tiles ([`pad_tile`]).
pub fn recorded_tiles(
    rec: &super::ctrl_tile_store::Recording,
    n: u32,
) -> anyhow::Result<Vec<TileIn>> {
    let params = &Params::HARDWARE;
    let bits = |w: &[u32], n: usize| {
        let mut b = PacketBits::from_vec(w.to_vec());
        b.truncate(n);
        b
    };
    let eye_w = pm_model::hw::ctrl_tile_store::eye_w();
    let mut out = Vec::new();
    for t in 0..n {
        let eye: Vec<EyeResult> = rec
            .stream(t, "rc_to_ctrl")
            .iter()
            .map(|w| decode(&bits(w, eye_w), params))
            .collect::<Result<_, _>>()?;
        anyhow::ensure!(
            (1..=256).contains(&eye.len()),
            "tile {t}: {} Table 7.2 packets; a 16 x 16 tile has 1 to 256",
            eye.len()
        );
        let (eye, padding) = pad_tile(eye).with_context(|| format!("tile {t}"))?;
        let mut caustic = vec![None; 256];
        let mut fg = Vec::new();
        let mut is_ravg = vec![None; 256];
        for w in rec.stream(t, "pg_to_ctrl") {
            match GatherResult::decode(&bits(w, 32 * w.len()), params)? {
                GatherResult::Caustic(c) => {
                    caustic[usize::from(c.ofs.yo << 4 | c.ofs.xo)] = Some(c.fp_part)
                }
                GatherResult::FinalGather(f) => fg.push((f.fp_part, f.e_part)),
                GatherResult::IsRavg(r) => {
                    is_ravg[usize::from(r.ofs.yo << 4 | r.ofs.xo)] = Some((r.r_avg, r.p_li))
                }
            }
        }
        out.push(TileIn {
            eye,
            caustic,
            fg,
            is_ravg,
            padding,
        });
    }
    Ok(out)
}

/// Check tile `k`'s expectations against its recording: the requests and rays exactly as
/// recorded, in order, and the pixels as the golden image's (`px(xo, yo)`). A list of the
/// differences (empty when they agree).
pub fn check_against_recording(
    x: &Expect,
    rec: &super::ctrl_tile_store::Recording,
    k: u32,
    px: &dyn Fn(u32, u32) -> [f32; 3],
) -> Vec<String> {
    let mut d = Vec::new();
    let norm = |w: &[Vec<u32>]| w.to_vec();
    if norm(rec.stream(k, "ctrl_to_pg")) != x.reqs {
        d.push(format!(
            "tile {k}: the golden requests differ from the recorded ctrl_to_pg ({} vs {})",
            x.reqs.len(),
            rec.stream(k, "ctrl_to_pg").len()
        ));
    }
    if norm(rec.stream(k, "ctrl_to_rc")) != x.rays {
        d.push(format!(
            "tile {k}: the golden rays differ from the recorded ctrl_to_rc ({} vs {})",
            x.rays.len(),
            rec.stream(k, "ctrl_to_rc").len()
        ));
    }
    for &(_, p, bits) in x.pixels.iter().filter(|p| !x.padding.contains(&p.1)) {
        let v = px(u32::from(p & 15), u32::from(p >> 4));
        let want = rgb_bits(Rgb16 {
            r: Fp16::from_f32(v[0]),
            g: Fp16::from_f32(v[1]),
            b: Fp16::from_f32(v[2]),
        });
        if want != bits && d.len() < 8 {
            d.push(format!(
                "tile {k} pixel {p:#04x}: accumulated {bits:012x}, golden image {want:012x}"
            ));
        }
    }
    d
}

/// An answer waiting to be returned: due cycle, words.
type Pending = (u64, Vec<u32>);

/// Tiles into `pm_controller`, answers back, every output checked against [`Expect`].
pub struct ControllerStim {
    c: ControllerStimCfg,
    rng: Pcg64,
    h: ControllerPorts,
    eye: Producer,
    res: Producer,
    to_send: VecDeque<Vec<u32>>,
    expect: Vec<Expect>,
    /// Per tile: requests, rays and pixels seen.
    req_k: (usize, usize),
    ray_k: (usize, usize),
    pix_k: (usize, usize),
    pending: Vec<Pending>,
    /// Reverse order: answers of the tile held until its rays are out.
    held: Vec<Vec<u32>>,
    drove: (bool, bool, bool),
    drove_end: bool,
    idle: u64,
    pub tiles_done: usize,
    pub reqs: u64,
    pub rays: u64,
    pub results: u64,
    pub pixels: u64,
    /// `fg_end` handshakes (one per tile, after its last ray).
    pub ends: u64,
    /// Cycle of each tile's last pixel.
    pub tile_end: Vec<u64>,
    pub wrong: Vec<String>,
    pub watchdog_fired: bool,
    /// The cycle whose input broke the protocol, if it was.
    pub violated: Option<u64>,
}

fn eye_words(e: &EyeResult) -> Vec<u32> {
    words(&encode(e, &Params::HARDWARE).expect("eye packets encode"))
}

impl ControllerStim {
    pub fn new(ports: &PortMap, c: ControllerStimCfg, tiles: &[TileIn]) -> Self {
        let h = ControllerPorts::new();
        debug_assert_eq!(&*h.map, ports);
        let mut rng = Pcg64::seed_from_u64(c.seed);
        let mut expect: Vec<Expect> = tiles
            .iter()
            .enumerate()
            .map(|(k, t)| expect_tile(&c, k as u32, t, &mut rng))
            .collect();
        if let Some((k, i, b)) = c.corrupt_ray {
            expect[k].rays[i][b / 32] ^= 1 << (b % 32);
        }
        let to_send = tiles
            .iter()
            .flat_map(|t| t.eye.iter().map(eye_words))
            .collect();
        ControllerStim {
            eye: Producer::on(h.eye_valid_i, h.eye_ready_o, Some(h.eye_i)),
            res: Producer::on(h.res_valid_i, h.res_ready_o, Some(h.res_i)),
            h,
            rng,
            to_send,
            expect,
            req_k: (0, 0),
            ray_k: (0, 0),
            pix_k: (0, 0),
            pending: Vec::new(),
            held: Vec::new(),
            drove: (false, false, false),
            idle: 0,
            tiles_done: 0,
            reqs: 0,
            rays: 0,
            results: 0,
            pixels: 0,
            tile_end: Vec::new(),
            wrong: Vec::new(),
            watchdog_fired: false,
            violated: None,
            ends: 0,
            drove_end: false,
            c,
        }
    }

    /// The expectations (for reports and the recording check).
    pub fn expectations(&self) -> &[Expect] {
        &self.expect
    }

    fn note(&mut self, s: String) {
        if self.wrong.len() < 8 {
            self.wrong.push(s);
        }
    }

    /// Take the next output of a stream: (tile, index) advanced past finished tiles.
    fn check(&mut self, cycle: u64, what: &str, got: Vec<u32>) -> Option<Vec<u32>> {
        let (k, i) = match what {
            "req" => &mut self.req_k,
            _ => &mut self.ray_k,
        };
        let ex = &self.expect;
        while *k < ex.len()
            && *i
                >= if what == "req" {
                    ex[*k].reqs.len()
                } else {
                    ex[*k].rays.len()
                }
        {
            *k += 1;
            *i = 0;
        }
        let (kk, ii) = (*k, *i);
        *i += 1;
        let Some(x) = self.expect.get(kk) else {
            self.note(format!("cycle {cycle}: an unexpected {what} {got:x?}"));
            return None;
        };
        let (want, ans) = if what == "req" {
            (&x.reqs[ii], &x.req_answers[ii])
        } else {
            (&x.rays[ii], &x.ray_answers[ii])
        };
        let ans = ans.clone();
        if *want != got {
            let w = want.clone();
            self.note(format!(
                "cycle {cycle}: tile {kk} {what} {ii}: got {got:x?}, expected {w:x?}"
            ));
        }
        Some(ans)
    }

    fn answer(&mut self, cycle: u64, ans: Vec<u32>) {
        if self.c.drop_answers {
            return;
        }
        // The ray pass waits for the IS/Ravg answers: they are never held for the reverse.
        let is_ravg = ans[0] >> 1 & 3 == 2;
        match self.c.order {
            Order::Reverse if is_ravg => {
                let d = self.rng.random_range(0..=self.c.max_delay);
                self.pending.push((cycle + d, ans));
            }
            Order::Random => {
                let d = self.rng.random_range(0..=self.c.max_delay);
                self.pending.push((cycle + d, ans));
            }
            Order::Reverse => self.held.push(ans),
        }
    }
}

impl Stimulus for ControllerStim {
    fn drive(&mut self, cycle: u64, prev_out: &[u32], inp: &mut [u32]) {
        let h = self.h.clone();
        h.rst_ni.set(inp, (cycle >= RESET_CYCLES) as u64);
        h.cfg_caustic_i.set(inp, self.c.caustic as u64);
        h.cfg_bins_i.set(inp, self.c.bins.into());
        h.cfg_n_fg_i.set(inp, self.c.ctrl.n_fg.into());
        h.cfg_w_ic_i
            .set(inp, cdp::w_ic(None, &self.c.ctrl).to_bits().into());
        h.cfg_seed_i.set(inp, self.c.ctrl_seed);
        h.cfg_is_i.set(inp, self.c.is as u64);
        h.cfg_floor_i.set(inp, self.c.ctrl.floor_q8.into());
        h.cfg_kw_i.set(inp, self.c.ctrl.kw);
        h.cfg_ic_i.set(inp, self.c.ic as u64);
        h.cfg_eps_max_i.set(inp, self.c.ctrl.eps_max_q16.into());
        h.cfg_kinv_i.set(inp, self.c.ctrl.eps_kinv);
        h.cfg_r_fb_i
            .set(inp, self.c.ctrl.r_fallback.to_bits().into());
        h.cfg_tile0_i.set(inp, self.c.tile0.into());
        self.idle += 1;
        let live = cycle > RESET_CYCLES;
        if live {
            let was = !self.eye.idle();
            self.eye.observe(prev_out);
            if was && self.eye.idle() {
                self.to_send.pop_front();
                self.idle = 0;
            }
            if self.res.refused(prev_out)
                && self.violated.is_none()
                && self.c.violate_from.is_some_and(|v| cycle >= v)
            {
                self.res.corrupt();
                self.violated = Some(cycle);
            }
            let was = !self.res.idle();
            self.res.observe(prev_out);
            if was && self.res.idle() {
                self.results += 1;
                self.idle = 0;
            }
            let (dq, dr, dp) = self.drove;
            if dq && h.req_valid_o.get(prev_out) == 1 {
                let got = h.req_o.words(prev_out).to_vec();
                if let Some(a) = self.check(cycle, "req", got) {
                    self.answer(cycle, a);
                }
                self.reqs += 1;
                self.idle = 0;
            }
            if dr && h.ray_valid_o.get(prev_out) == 1 {
                let got = h.ray_o.words(prev_out).to_vec();
                if let Some(a) = self.check(cycle, "ray", got) {
                    self.answer(cycle, a);
                }
                self.rays += 1;
                self.idle = 0;
                // Reverse order: the tile's answers go back once its last ray is out.
                let k = self.ray_k.0;
                if self.c.order == Order::Reverse
                    && k < self.expect.len()
                    && self.ray_k.1 == self.expect[k].rays.len()
                {
                    while let Some(a) = self.held.pop() {
                        self.pending.push((cycle, a));
                    }
                }
            }
            if self.drove_end && h.fg_end_valid_o.get(prev_out) == 1 {
                // The end follows the tile's last ray: every ray of this tile is out.
                let k = self.ends as usize;
                let rays = self.expect.get(k).map_or(0, |x| x.rays.len());
                // (ray_k only moves on at the next tile's first ray.)
                let out = match self.ray_k.0.cmp(&k) {
                    std::cmp::Ordering::Equal => self.ray_k.1,
                    std::cmp::Ordering::Less => 0,
                    std::cmp::Ordering::Greater => usize::MAX,
                };
                if out != rays {
                    self.note(format!(
                        "cycle {cycle}: tile {k}: fg_end after {out} of its {rays} rays"
                    ));
                }
                self.ends += 1;
                self.idle = 0;
            }
            if dp && h.pix_valid_o.get(prev_out) == 1 {
                let got = (
                    h.pix_tag_o.get(prev_out) == 1,
                    h.pix_pixel_o.get(prev_out) as u8,
                    h.pix_rgb_o.get(prev_out),
                );
                let (k, i) = self.pix_k;
                match self.expect.get(k).map(|x| x.pixels[i]) {
                    Some(w) if w == got => {}
                    w => self.note(format!(
                        "cycle {cycle}: tile {k} pixel {i}: got {got:x?}, expected {w:x?}"
                    )),
                }
                self.pix_k.1 += 1;
                if self.pix_k.1 == 256 {
                    self.pix_k = (k + 1, 0);
                    self.tiles_done += 1;
                    self.tile_end.push(cycle);
                }
                self.pixels += 1;
                self.idle = 0;
            }
        }
        // A tile without rays: its held answers go back when its last request has left.
        if self.c.order == Order::Reverse && !self.held.is_empty() {
            let k = self.req_k.0;
            if k < self.expect.len()
                && self.expect[k].rays.is_empty()
                && self.req_k.1 == self.expect[k].reqs.len()
            {
                while let Some(a) = self.held.pop() {
                    self.pending.push((cycle, a));
                }
            }
        }
        if live && self.eye.idle() && self.rng.random_range(0..3) != 0 {
            if let Some(w) = self.to_send.front() {
                self.eye.offer(w.clone());
            }
        }
        if live && self.res.idle() {
            let due: Vec<usize> = (0..self.pending.len())
                .filter(|&i| self.pending[i].0 <= cycle)
                .collect();
            if !due.is_empty() {
                let pick = match self.c.order {
                    Order::Random => *due.choose(&mut self.rng).expect("due answers"),
                    Order::Reverse => due[0],
                };
                let (_, w) = self.pending.remove(pick);
                self.res.offer(w);
            }
        }
        self.eye.drive(inp);
        self.res.drive(inp);
        let rq = live && self.c.req_drain.next(&mut self.rng);
        let rr = live && self.c.ray_drain.next(&mut self.rng);
        let rp = live && self.c.pix_drain.next(&mut self.rng);
        h.req_ready_i.set(inp, rq as u64);
        h.ray_ready_i.set(inp, rr as u64);
        h.pix_ready_i.set(inp, rp as u64);
        // The end is held for a cycle now and then (no random draw: the other ports'
        // sequences stay those of the recorded runs).
        let re = live && cycle % 4 != 1;
        h.fg_end_ready_i.set(inp, re as u64);
        self.drove = (rq, rr, rp);
        self.drove_end = re;
    }

    /// The tile the controller is working on: the one after the last finished.
    fn tile(&self) -> Option<u64> {
        Some(self.tiles_done as u64)
    }

    fn finished(&self) -> Option<String> {
        if self.tiles_done == self.expect.len() {
            return Some(format!(
                "{} tiles, {} requests, {} rays, {} results, {} pixels",
                self.tiles_done, self.reqs, self.rays, self.results, self.pixels
            ));
        }
        // A scan of a tile of hit pixels hands nothing over for up to 256 N_FG 60 cycles
        // (with importance sampling a 96-cycle load per pixel and up to 2 x 60 a ray).
        // With caching a lookup against up to 256 records takes 4 cycles a record and 3 a
        // link besides the 41-cycle division.
        let per_ray = if self.c.is { 128 } else { 64 };
        let per_lookup = if self.c.ic { 64 + 7 * 256 } else { 0 };
        let limit = self.c.watchdog
            + 256 * (96 + per_lookup + per_ray * u64::from(self.c.ctrl.n_fg))
            + self.c.max_delay
            + 2 * self
                .c
                .req_drain
                .max_stall
                .max(self.c.ray_drain.max_stall)
                .max(self.c.pix_drain.max_stall);
        (self.idle > limit).then(|| {
            format!(
                "watchdog: no handshake for {} cycles ({} of {} tiles, {} requests, {} rays, \
                 {} results, {} pixels)",
                self.idle,
                self.tiles_done,
                self.expect.len(),
                self.reqs,
                self.rays,
                self.results,
                self.pixels
            )
        })
    }
}

/// The top's configuration of a scene (the controller config, the pass's seed, the bins,
/// whether importance sampling is on and whether irradiance caching is on): refuses what the
/// top does not do yet, and several pixel samples (a recording's passes are not split per pass
/// here; `pmsim cosim frame` runs them: [`scene_config_per_pass`]).
pub fn scene_config(
    scene: &pm_model::scene::Scene,
) -> anyhow::Result<(CtrlConfig, u64, u32, bool, bool)> {
    let run = scene.run();
    anyhow::ensure!(
        run.pixel_samples.max(1) == 1,
        "pm_controller runs one pixel sample per pass: pixel_samples must be 1, not {} \
         (`pmsim cosim frame` runs one pass of the controller per pixel sample)",
        run.pixel_samples
    );
    scene_config_per_pass(scene)
}

/// The seeds of pixel sample `s`'s pass (`render/tile.rs` `Pass`): the controller's
/// (`cfg_seed_i`) and the ray caster's for the pass's final-gather rays.
pub fn pass_seeds(render_seed: u64, s: u32) -> (u64, u64) {
    let fg = render_seed ^ u64::from(s) << 48;
    (pm_model::sampling::mix64(fg), fg)
}

/// [`scene_config`] for one pass of the controller over a tile, whatever `pixel_samples`
/// (the seed returned is pass 0's; pass `s`'s are [`pass_seeds`]).
pub fn scene_config_per_pass(
    scene: &pm_model::scene::Scene,
) -> anyhow::Result<(CtrlConfig, u64, u32, bool, bool)> {
    let run = scene.run();
    // `eye_samples` and `shadow_strata` are the ray caster's alone (docs/render.md,
    // "Anti-aliasing"): it still sends one Table 7.2 packet per pixel, which the recording
    // holds, so the controller's work is the same kind of work and nothing is refused.
    anyhow::ensure!(
        !run.irradiance_cache || run.ic_scope == pm_model::scene::IcScope::Tile,
        "pm_controller keeps the chapter's tile-local irradiance cache: ic_scope must be \
         \"tile\", not \"neighbours\""
    );
    anyhow::ensure!(
        run.density_estimate == pm_model::scene::DensityEstimate::K,
        "pm_photon_gatherer sums all k photons of a radiance estimate: density_estimate must be \
         \"k\", not \"k_minus_1\" (the model's alone)"
    );
    anyhow::ensure!(
        run.tile_width == 16 && run.tile_height == 16,
        "pm_controller takes 16 x 16 tiles, not {} x {}",
        run.tile_width,
        run.tile_height
    );
    // Edge tiles (an image size not a multiple of 16) are padded to full tiles by the ray
    // caster ([`pad_tile`]).
    let n_fg = run.final_gather_rays.max(1);
    anyhow::ensure!(
        n_fg <= 64,
        "pm_controller's ray store holds 256 x 64 rays: final_gather_rays must be at most 64, \
         not {n_fg}"
    );
    anyhow::ensure!(
        run.energy_table == Params::HARDWARE,
        "pm_controller needs the hardware energy table (4 x 8)"
    );
    let ctrl = CtrlConfig::new(
        run.eps_max,
        run.max_radius,
        scene.position_frame().extent(),
        run.is_floor,
        n_fg,
        &run.energy_table,
    )?;
    let bins = match run.reorder {
        Reorder::None => 1,
        _ => run.direction_bins,
    };
    anyhow::ensure!(
        (1..=8).contains(&bins),
        "direction_bins must be 1..=8 for pm_ctrl_ray_store, not {bins}"
    );
    Ok((
        ctrl,
        pass_seeds(run.render_seed, 0).0,
        bins,
        run.importance_sampling,
        run.irradiance_cache,
    ))
}

/// Make a pixel offset from an address.
pub fn ofs_of(p: u8) -> PixelOffset {
    PixelOffset {
        xo: p & 15,
        yo: p >> 4,
    }
}
