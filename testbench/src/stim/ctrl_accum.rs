//! Stimulus of `rtl/pm_ctrl_accum.sv` (cycle model `pm_model::hw::ctrl_accum`, test
//! `tests/ctrl_accum.rs`): tiles (alternating tags) whose pixels are initialised with
//! `L_direct`, then receive caustic and final-gather results (Table 7.6) in random order, in
//! reverse order, or all on one pixel back to back (the read-modify-write hazard), then the
//! linked lists' links (random, or every non-record pixel linked to several records), then
//! are read out; commands in bursts and gaps, the reader stalling. The scoreboard is the
//! golden tile loop's accumulation: `render::accum::Accum` per pixel, links applied as
//! `rgb_mul(weight, E_j.fp16())`, the pixel read as `fb.fp16()`.

use super::common::{ReadyPattern, RESET_CYCLES};
use super::ctrl_tile_store::random_rgb;
use crate::harness::lockstep::Stimulus;
use pm_model::controller::datapath::rgb_mul;
use pm_model::hw::ctrl_accum::{op, AccumPorts};
use pm_model::num::Fp16;
use pm_model::packet::Rgb16;
use pm_model::render::accum::Accum;
use pm_model::sim::PortMap;
use rand::seq::SliceRandom;
use rand::{Rng, SeedableRng};
use rand_pcg::Pcg64;
use std::collections::VecDeque;

/// The order results arrive in.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ResultOrder {
    Random,
    Reverse,
    /// Every result on pixel 0, back to back.
    OnePixel,
}

/// Configuration of [`AccumStim`].
#[derive(Clone, Debug)]
pub struct AccumStimCfg {
    pub seed: u64,
    pub tiles: u32,
    pub pixels: u32,
    /// Final-gather results per tile.
    pub results: u32,
    pub order: ResultOrder,
    /// Every non-record pixel linked rather than a random two thirds.
    pub all_linked: bool,
    /// Links per linked pixel: `1..=max_links`.
    pub max_links: u32,
    /// `L_direct` zero and no caustic results: a linked pixel is the sum of its links.
    pub dark: bool,
    pub drain: ReadyPattern,
}

impl AccumStimCfg {
    pub fn new(seed: u64, tiles: u32) -> Self {
        AccumStimCfg {
            seed,
            tiles,
            pixels: 256,
            results: 2000,
            order: ResultOrder::Random,
            all_linked: false,
            max_links: 4,
            dark: false,
            drain: ReadyPattern::new(300, 2),
        }
    }
}

/// One command: op, tag, pixel, record pixel, a, b.
pub type Cmd = (u64, bool, u8, u8, Rgb16, Rgb16);
/// A finished pixel: tag, pixel, RGB bits.
pub type Pixel = (bool, u8, u64);
/// A prepared tile: its commands and its finished pixels in read order.
pub type TileCmds = (Vec<Cmd>, Vec<Pixel>);

fn bits(c: Rgb16) -> u64 {
    u64::from(c.r.to_bits()) | u64::from(c.g.to_bits()) << 16 | u64::from(c.b.to_bits()) << 32
}

/// A result value: mostly small radiances, some zeros, subnormals and large values.
fn result_rgb(r: &mut Pcg64) -> Rgb16 {
    let mut v = || match r.random_range(0..10) {
        0 => Fp16::ZERO,
        1 => Fp16::from_bits(r.random_range(0..0x400)),
        2 => Fp16::from_bits(r.random_range(0x5000..0x7c00)),
        _ => Fp16::from_bits(r.random_range(0x1000..0x3c00)),
    };
    Rgb16 {
        r: v(),
        g: v(),
        b: v(),
    }
}

/// The commands of one tile and the golden values its read-out gives, pixel by pixel.
pub fn tile_commands(r: &mut Pcg64, c: &AccumStimCfg, tag: bool) -> (Vec<Cmd>, Vec<Rgb16>) {
    let n = c.pixels as usize;
    let z = Rgb16::default();
    let mut fb = vec![Accum::default(); n];
    let mut irr = vec![Accum::default(); n];
    let mut cmds = Vec::new();
    for (p, f) in fb.iter_mut().enumerate() {
        let l = if c.dark { z } else { random_rgb(r) };
        f.add_fp16(l);
        cmds.push((op::INIT, tag, p as u8, 0, l, z));
    }
    let mut results = Vec::new();
    for p in 0..n {
        if !c.dark && r.random_range(0..3) == 0 {
            results.push((op::CAUSTIC, tag, p as u8, 0, result_rgb(r), z));
        }
    }
    let records: Vec<usize> = (0..n).filter(|_| r.random_range(0..4) == 0).collect();
    let records = if records.is_empty() { vec![0] } else { records };
    for _ in 0..c.results {
        let p = match c.order {
            ResultOrder::OnePixel => 0,
            _ => records[r.random_range(0..records.len())],
        };
        results.push((op::FG, tag, p as u8, 0, result_rgb(r), result_rgb(r)));
    }
    match c.order {
        ResultOrder::Random => results.shuffle(r),
        ResultOrder::Reverse => results.reverse(),
        ResultOrder::OnePixel => {}
    }
    for &(o, _, p, _, a, b) in &results {
        fb[p as usize].add_fp16(a);
        if o == op::FG {
            irr[p as usize].add_fp16(b);
        }
    }
    cmds.extend(results);
    let mut links = Vec::new();
    for dep in 0..n {
        if records.contains(&dep) || (!c.all_linked && r.random_range(0..3) != 0) {
            continue;
        }
        for _ in 0..r.random_range(1..=c.max_links) {
            let rec = records[r.random_range(0..records.len())];
            let w = result_rgb(r);
            links.push((op::LINK, tag, dep as u8, rec as u8, w, z));
        }
    }
    links.shuffle(r);
    for &(_, _, dep, rec, w, _) in &links {
        let e = irr[rec as usize].fp16();
        fb[dep as usize].add_fp16(rgb_mul(w, e));
    }
    cmds.extend(links);
    for p in 0..n {
        cmds.push((op::READ, tag, p as u8, 0, z, z));
    }
    (cmds, fb.iter().map(Accum::fp16).collect())
}

/// The commands of recorded tile `t` and its finished pixels in the golden image `img`: every
/// Table 7.2 packet initialises its pixel, the tile's Table 7.6 caustic and final-gather
/// results follow shuffled (or reversed), then every pixel is read. Only for renders without
/// irradiance caching (the links are not recorded). `tiles_x` tiles per image row.
pub fn recorded_tile_commands(
    rec: &super::ctrl_tile_store::Recording,
    t: u32,
    img: &pm_model::image_io::Image,
    (tw, th, tiles_x): (u32, u32, u32),
    r: &mut Pcg64,
    reverse: bool,
) -> TileCmds {
    use pm_model::gatherer::packets::GatherResult;
    use pm_model::packet::{decode, Family};
    use pm_model::params::Params;
    use pm_model::ray_caster::packets::EyeResult;
    let params = &Params::HARDWARE;
    let bits = |w: &[u32]| -> pm_model::packet::PacketBits {
        let mut b = pm_model::packet::PacketBits::from_vec(w.to_vec());
        b.truncate(32 * w.len());
        b
    };
    let z = Rgb16::default();
    let (x0, y0) = ((t % tiles_x) * tw, (t / tiles_x) * th);
    let mut cmds = Vec::new();
    let mut want = Vec::new();
    let mut reads = Vec::new();
    for w in rec.stream(t, "rc_to_ctrl") {
        let b = bits(w);
        let e: EyeResult = decode(&b[..pm_model::hw::ctrl_tile_store::eye_w()], params)
            .expect("recorded Table 7.2 packets decode");
        let p = e.ofs.yo << 4 | e.ofs.xo;
        cmds.push((op::INIT, e.tag, p, 0, e.l_direct, z));
        reads.push((op::READ, e.tag, p, 0, z, z));
        let v = img.get(x0 + u32::from(e.ofs.xo), y0 + u32::from(e.ofs.yo));
        let c = Rgb16 {
            r: Fp16::from_f32(v[0]),
            g: Fp16::from_f32(v[1]),
            b: Fp16::from_f32(v[2]),
        };
        want.push((e.tag, p, bits_of_rgb(c)));
    }
    let mut results = Vec::new();
    for w in rec.stream(t, "pg_to_ctrl") {
        match GatherResult::decode(&bits(w), params).expect("recorded Table 7.6 packets decode") {
            GatherResult::FinalGather(f) => {
                let p = f.ofs.yo << 4 | f.ofs.xo;
                results.push((op::FG, f.tag, p, 0, f.fp_part, f.e_part));
            }
            GatherResult::Caustic(c) => {
                let p = c.ofs.yo << 4 | c.ofs.xo;
                results.push((op::CAUSTIC, c.tag, p, 0, c.fp_part, z));
            }
            GatherResult::IsRavg(_) => {}
        }
    }
    if reverse {
        results.reverse();
    } else {
        results.shuffle(r);
    }
    cmds.extend(results);
    cmds.extend(reads);
    (cmds, want)
}

fn bits_of_rgb(c: Rgb16) -> u64 {
    bits(c)
}

/// Tiles of commands into `pm_ctrl_accum`, the finished pixels out and checked.
pub struct AccumStim {
    c: AccumStimCfg,
    rng: Pcg64,
    h: AccumPorts,
    tile: u32,
    cmds: VecDeque<Cmd>,
    held: Option<Cmd>,
    expect: VecDeque<Pixel>,
    drove: (bool, bool),
    burst: u32,
    /// Replaying recorded tiles: their commands and finished pixels.
    replay: Option<VecDeque<TileCmds>>,
    idle_cycles: u64,
    pub commands: u64,
    pub reads: u64,
    pub links: u64,
    pub wrong: Vec<String>,
}

impl AccumStim {
    pub fn new(ports: &PortMap, c: AccumStimCfg) -> Self {
        let h = AccumPorts::new();
        debug_assert_eq!(&*h.map, ports);
        AccumStim {
            rng: Pcg64::seed_from_u64(c.seed),
            h,
            tile: 0,
            cmds: VecDeque::new(),
            held: None,
            expect: VecDeque::new(),
            drove: (false, false),
            burst: 0,
            replay: None,
            idle_cycles: 0,
            commands: 0,
            reads: 0,
            links: 0,
            wrong: Vec::new(),
            c,
        }
    }
}

impl AccumStim {
    /// Replay prepared tiles ([`recorded_tile_commands`]) instead of random ones.
    pub fn replay(ports: &PortMap, mut c: AccumStimCfg, tiles: Vec<TileCmds>) -> Self {
        c.tiles = tiles.len() as u32;
        let mut s = Self::new(ports, c);
        s.replay = Some(tiles.into());
        s
    }
}

impl Stimulus for AccumStim {
    fn drive(&mut self, cycle: u64, prev_out: &[u32], inp: &mut [u32]) {
        let h = self.h.clone();
        h.rst_ni.set(inp, (cycle >= RESET_CYCLES) as u64);
        self.idle_cycles += 1;
        let live = cycle > RESET_CYCLES;
        if live {
            let (cv, rr) = self.drove;
            if cv && h.cmd_ready_o.get(prev_out) == 1 {
                let (o, ..) = self.held.take().expect("a command was on offer");
                self.commands += 1;
                self.links += u64::from(o == op::LINK);
                self.idle_cycles = 0;
            }
            if rr && h.out_valid_o.get(prev_out) == 1 {
                let got = (
                    h.out_tag_o.get(prev_out) == 1,
                    h.out_pixel_o.get(prev_out) as u8,
                    h.out_rgb_o.get(prev_out),
                );
                match self.expect.pop_front() {
                    Some(w) if w == got => {}
                    w => {
                        if self.wrong.len() < 8 {
                            self.wrong
                                .push(format!("cycle {cycle}: got {got:x?}, expected {w:x?}"));
                        }
                    }
                }
                self.reads += 1;
                self.idle_cycles = 0;
            }
        }
        if live && self.cmds.is_empty() && self.held.is_none() && self.tile < self.c.tiles {
            if let Some(r) = &mut self.replay {
                let (cmds, want) = r.pop_front().expect("tiles left to replay");
                self.expect.extend(want);
                self.cmds = cmds.into();
            } else {
                let (cmds, pix) = tile_commands(&mut self.rng, &self.c, self.tile % 2 == 1);
                let tag = self.tile % 2 == 1;
                self.expect.extend(
                    pix.iter()
                        .enumerate()
                        .map(|(p, &v)| (tag, p as u8, bits(v))),
                );
                self.cmds = cmds.into();
            }
            self.tile += 1;
        }
        if live && self.held.is_none() {
            if self.burst == 0 && self.rng.random_range(0..6) == 0 {
                self.burst = self.rng.random_range(1..60);
            }
            if self.burst > 0 {
                self.burst -= 1;
                self.held = self.cmds.pop_front();
            }
        }
        h.cmd_valid_i.set(inp, self.held.is_some() as u64);
        if let Some((o, tag, p, rec, a, b)) = self.held {
            h.cmd_op_i.set(inp, o);
            h.cmd_tag_i.set(inp, tag as u64);
            h.cmd_pixel_i.set(inp, p.into());
            h.cmd_rec_i.set(inp, rec.into());
            h.cmd_a_i.set(inp, bits(a));
            h.cmd_b_i.set(inp, bits(b));
        }
        let ready = live && self.c.drain.next(&mut self.rng);
        h.out_ready_i.set(inp, ready as u64);
        self.drove = (self.held.is_some(), ready);
    }

    fn finished(&self) -> Option<String> {
        if self.tile == self.c.tiles
            && self.cmds.is_empty()
            && self.held.is_none()
            && self.expect.is_empty()
        {
            return Some(format!(
                "{} tiles, {} commands, {} links, {} pixels read",
                self.tile, self.commands, self.links, self.reads
            ));
        }
        (self.idle_cycles > 20 * self.c.drain.max_stall + 10_000).then(|| {
            format!(
                "watchdog: no handshake for {} cycles ({} of {} tiles)",
                self.idle_cycles, self.tile, self.c.tiles
            )
        })
    }
}
