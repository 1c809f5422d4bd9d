//! Stimulus of `rtl/pm_ctrl_tile_store.sv` (cycle model `pm_model::hw::ctrl_tile_store`, test
//! `tests/ctrl_tile_store.rs`): the ray caster's Table 7.2 packets of a sequence of tiles
//! (alternating tags, so a third tile waits on the first one's slot), in pixel order or
//! shuffled, full tiles or edge tiles (`pixels < 256`), some pixels without a hit; a reader
//! that reads a full slot's pixels in random order with repeats, under a stalling consumer,
//! and then releases it. The scoreboard compares every pixel read with the packet sent for it.

use super::common::{Producer, ReadyPattern, RESET_CYCLES};
use crate::harness::lockstep::Stimulus;
use pm_model::hw::ctrl_tile_store::{pack_pixels, TileStorePorts};
use pm_model::num::{Fp16, QDir, QPos};
use pm_model::packet::{encode, PartialBrdf, PixelOffset, Rgb16};
use pm_model::params::Params;
use pm_model::ray_caster::packets::EyeResult;
use pm_model::sim::PortMap;
use rand::seq::SliceRandom;
use rand::{Rng, SeedableRng};
use rand_pcg::Pcg64;
use std::collections::VecDeque;

/// A random non-negative, non-NaN binary16 (a weight or radiance as packets carry them).
pub fn random_fp16(r: &mut Pcg64) -> Fp16 {
    match r.random_range(0..8) {
        0 => Fp16::ZERO,
        1 => Fp16::from_bits(r.random_range(0..0x400)),
        2 => Fp16::from_bits(0x7c00),
        _ => Fp16::from_bits(r.random_range(0x400..0x7c00)),
    }
}

pub fn random_rgb(r: &mut Pcg64) -> Rgb16 {
    Rgb16 {
        r: random_fp16(r),
        g: random_fp16(r),
        b: random_fp16(r),
    }
}

pub fn random_dir(r: &mut Pcg64) -> QDir {
    QDir {
        theta: r.random(),
        phi: r.random(),
    }
}

/// A random Table 7.2 packet of pixel `ofs` (no hit with chance 1/`miss_every`).
pub fn random_eye(r: &mut Pcg64, tag: bool, ofs: PixelOffset, miss_every: u32) -> EyeResult {
    let hit = miss_every == 0 || r.random_range(0..miss_every) != 0;
    let mut e = EyeResult {
        tag,
        ofs,
        hit,
        omega_o: random_dir(r),
        w_acc: random_rgb(r),
        l_direct: random_rgb(r),
        ..EyeResult::default()
    };
    if hit {
        e.x = QPos {
            x: r.random(),
            y: r.random(),
            z: r.random(),
        };
        e.n = random_dir(r);
        e.f_p = PartialBrdf {
            n: random_dir(r),
            f_d: random_rgb(r),
        };
    }
    e
}

/// The bits of a packet as the ports carry them.
pub fn words_of<P: pm_model::packet::Packet>(p: &P) -> Vec<u32> {
    encode(p, &Params::HARDWARE)
        .expect("stimulus packets encode")
        .as_raw_slice()
        .to_vec()
}

/// Configuration of [`TileStoreStim`].
#[derive(Clone, Debug)]
pub struct TileStoreStimCfg {
    pub seed: u64,
    pub tiles: u32,
    /// Pixels of every even tile (`cfg_pixels_i[0]`): 256, or fewer for an edge tile (the
    /// first `pixels` offsets of a `16 x (pixels / 16)` or narrower tile).
    pub pixels: u32,
    /// Pixels of every odd tile (`cfg_pixels_i[1]`).
    pub pixels_odd: u32,
    /// Send a tile's pixels in random order rather than pixel order.
    pub shuffle: bool,
    /// Extra random reads per tile (repeats), beyond one per pixel.
    pub extra_reads: u32,
    pub drain: ReadyPattern,
    /// Break the protocol at the first refused packet from this cycle on: change the word on
    /// offer (the RTL's `m_eye_stable` must fire).
    pub violate_from: Option<u64>,
}

impl TileStoreStimCfg {
    pub fn new(seed: u64, tiles: u32) -> Self {
        TileStoreStimCfg {
            seed,
            tiles,
            pixels: 256,
            pixels_odd: 256,
            shuffle: false,
            extra_reads: 64,
            drain: ReadyPattern::new(300, 2),
            violate_from: None,
        }
    }
}

impl TileStoreStimCfg {
    /// The pixels of tile `t` (by its slot).
    pub fn slot_pixels(&self, t: u32) -> u32 {
        if t % 2 == 0 {
            self.pixels
        } else {
            self.pixels_odd
        }
    }
}

/// The pixel offsets of a tile of `pixels` pixels: a `w x h` block at the top left with
/// `w = 16` unless the tile is narrower than a row.
pub fn tile_offsets(pixels: u32) -> Vec<PixelOffset> {
    let w = if pixels >= 16 { 16 } else { pixels };
    (0..pixels)
        .map(|k| PixelOffset {
            xo: (k % w) as u8,
            yo: (k / w) as u8,
        })
        .collect()
}

/// A tile slot as the stimulus expects it: the tile, its packets by pixel address, how many.
type Slot = (u32, Vec<Option<Vec<u32>>>, u32);

/// Tiles of Table 7.2 packets into `pm_ctrl_tile_store`, reads back, releases.
pub struct TileStoreStim {
    c: TileStoreStimCfg,
    rng: Pcg64,
    h: TileStorePorts,
    eye: Producer,
    /// Packets still to send, in order, with their tile index.
    to_send: VecDeque<(u32, Vec<u32>)>,
    /// Per slot: the tile held and its packets by pixel address.
    slot: [Option<Slot>; 2],
    /// The tile being read: its slot and the reads still to issue.
    reading: Option<(usize, VecDeque<u8>)>,
    rd_held: Option<(bool, u8)>,
    expect: VecDeque<Vec<u32>>,
    release: u64,
    drove_rd: bool,
    drove_ready: bool,
    idle_cycles: u64,
    pub sent: u64,
    pub reads: u64,
    pub tiles_done: u32,
    /// Cycles in which a packet was refused (its slot still held).
    pub refused: u64,
    /// The cycle whose input broke the protocol, if it was.
    pub violated: Option<u64>,
    pub wrong: Vec<String>,
}

impl TileStoreStim {
    pub fn new(ports: &PortMap, c: TileStoreStimCfg) -> Self {
        let h = TileStorePorts::new();
        debug_assert_eq!(&*h.map, ports);
        let mut rng = Pcg64::seed_from_u64(c.seed);
        let mut to_send = VecDeque::new();
        for t in 0..c.tiles {
            let mut o = tile_offsets(c.slot_pixels(t));
            if c.shuffle {
                o.shuffle(&mut rng);
            }
            for ofs in o {
                let e = random_eye(&mut rng, t % 2 == 1, ofs, 5);
                to_send.push_back((t, words_of(&e)));
            }
        }
        TileStoreStim {
            eye: Producer::on(h.eye_valid_i, h.eye_ready_o, Some(h.eye_i)),
            h,
            rng,
            to_send,
            slot: [None, None],
            reading: None,
            rd_held: None,
            expect: VecDeque::new(),
            release: 0,
            drove_rd: false,
            drove_ready: false,
            idle_cycles: 0,
            sent: 0,
            reads: 0,
            tiles_done: 0,
            refused: 0,
            violated: None,
            wrong: Vec::new(),
            c,
        }
    }
}

impl TileStoreStim {
    /// Replay recorded tiles: each tile's Table 7.2 words in their recorded order (every tile
    /// `c.pixels` of them), read back and compared with what was sent.
    pub fn replay(ports: &PortMap, mut c: TileStoreStimCfg, tiles: Vec<Vec<Vec<u32>>>) -> Self {
        c.tiles = tiles.len() as u32;
        let mut s = Self::new(
            ports,
            TileStoreStimCfg {
                tiles: 0,
                ..c.clone()
            },
        );
        s.c = c;
        for (t, words) in tiles.into_iter().enumerate() {
            s.to_send.extend(words.into_iter().map(|w| (t as u32, w)));
        }
        s
    }
}

/// The store's address of a packet's pixel: bits 1..8 of the packet.
fn pixel_of(w: &[u32]) -> u8 {
    (w[0] >> 1) as u8
}

impl Stimulus for TileStoreStim {
    fn drive(&mut self, cycle: u64, prev_out: &[u32], inp: &mut [u32]) {
        let h = self.h.clone();
        h.rst_ni.set(inp, (cycle >= RESET_CYCLES) as u64);
        h.cfg_pixels_i
            .set(inp, pack_pixels([self.c.pixels, self.c.pixels_odd]));
        self.idle_cycles += 1;
        let live = cycle > RESET_CYCLES;
        if live {
            if self.eye.refused(prev_out) {
                self.refused += 1;
                if self.violated.is_none() && self.c.violate_from.is_some_and(|v| cycle >= v) {
                    self.eye.corrupt();
                    self.violated = Some(cycle);
                }
            }
            let was_held = !self.eye.idle();
            self.eye.observe(prev_out);
            if was_held && self.eye.idle() {
                let (t, w) = self.to_send.pop_front().expect("a packet was on offer");
                let s = (t % 2) as usize;
                let e = self.slot[s].get_or_insert_with(|| (t, vec![None; 256], 0));
                assert_eq!(e.0, t, "a slot holds one tile");
                let px = usize::from(pixel_of(&w));
                e.1[px] = Some(w);
                e.2 += 1;
                self.sent += 1;
                self.idle_cycles = 0;
            }
            if self.drove_rd && h.rd_ready_o.get(prev_out) == 1 {
                let (tag, px) = self.rd_held.take().expect("a read was on offer");
                let s = usize::from(tag);
                let want = self.slot[s]
                    .as_ref()
                    .and_then(|e| e.1[usize::from(px)].clone());
                self.expect
                    .push_back(want.expect("reads only name written pixels"));
                self.idle_cycles = 0;
            }
            if self.drove_ready && h.out_valid_o.get(prev_out) == 1 {
                let got = h.out_o.words(prev_out).to_vec();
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
        // Release the slot read completely (all reads answered).
        let mut rel = 0;
        if let Some((s, left)) = &self.reading {
            if left.is_empty() && self.rd_held.is_none() && self.expect.is_empty() {
                rel = 1u64 << s;
                self.slot[*s] = None;
                self.reading = None;
                self.tiles_done += 1;
            }
        }
        h.release_i.set(inp, rel);
        self.release += rel.count_ones() as u64;
        // Start reading the next full slot, in tile order.
        if self.reading.is_none() && live {
            let next = self.tiles_done;
            let s = (next % 2) as usize;
            let full = h.full_o.get(prev_out) >> s & 1 == 1;
            if let Some(e) = &self.slot[s] {
                if e.0 == next && e.2 == self.c.slot_pixels(next) && full {
                    let mut px: Vec<u8> = (0..256)
                        .filter(|&p| e.1[p as usize].is_some())
                        .map(|p| p as u8)
                        .collect();
                    for _ in 0..self.c.extra_reads {
                        let k = self.rng.random_range(0..px.len());
                        px.push(px[k]);
                    }
                    px.shuffle(&mut self.rng);
                    self.reading = Some((s, px.into()));
                }
            }
        }
        // Offer the next packet (the producer holds it until taken).
        if live && self.eye.idle() {
            if let Some((_, w)) = self.to_send.front() {
                if self.rng.random_range(0..4) != 0 {
                    self.eye.offer(w.clone());
                }
            }
        }
        if live && self.rd_held.is_none() && rel == 0 {
            if let Some((s, left)) = &mut self.reading {
                if self.rng.random_range(0..3) != 0 {
                    if let Some(p) = left.pop_front() {
                        self.rd_held = Some((*s == 1, p));
                    }
                }
            }
        }
        self.eye.drive(inp);
        h.rd_valid_i.set(inp, self.rd_held.is_some() as u64);
        if let Some((tag, p)) = self.rd_held {
            h.rd_tag_i.set(inp, tag as u64);
            h.rd_pixel_i.set(inp, p.into());
        }
        self.drove_rd = self.rd_held.is_some();
        let ready = live && self.c.drain.next(&mut self.rng);
        h.out_ready_i.set(inp, ready as u64);
        self.drove_ready = ready;
    }

    fn finished(&self) -> Option<String> {
        if self.tiles_done == self.c.tiles {
            return Some(format!(
                "{} tiles, {} packets, {} reads, {} cycles refused",
                self.tiles_done, self.sent, self.reads, self.refused
            ));
        }
        (self.idle_cycles > 20 * self.c.drain.max_stall + 10_000).then(|| {
            format!(
                "watchdog: no handshake for {} cycles ({} of {} tiles)",
                self.idle_cycles, self.tiles_done, self.c.tiles
            )
        })
    }
}

/// A render's recorded packets per tile (docs/streams.md), as port words: stream name ->
/// words in recorded order; and whether the render had a caustic map.
pub struct Recording {
    pub tiles: std::collections::BTreeMap<u32, std::collections::BTreeMap<String, Vec<Vec<u32>>>>,
    pub caustic: bool,
}

impl Recording {
    /// Tile `t`'s words of `stream` (none if it recorded none).
    pub fn stream(&self, t: u32, stream: &str) -> &[Vec<u32>] {
        self.tiles
            .get(&t)
            .and_then(|s| s.get(stream))
            .map_or(&[], Vec::as_slice)
    }
}

/// Read the recording in `dir` (`pmsim render --record DIR`).
pub fn read_recording(dir: &std::path::Path) -> anyhow::Result<Recording> {
    use anyhow::Context;
    use std::io::BufRead;
    let mut tiles = std::collections::BTreeMap::new();
    for s in pm_model::render::Stream::ALL {
        let path = dir.join(format!("{}.jsonl", s.name()));
        let f =
            std::fs::File::open(&path).with_context(|| format!("opening {}", path.display()))?;
        for (n, line) in std::io::BufReader::new(f).lines().enumerate() {
            let line = line?;
            if line.trim().is_empty() {
                continue;
            }
            let l: pm_model::render::streams::Line = serde_json::from_str(&line)
                .with_context(|| format!("{}:{}: not a stream line", path.display(), n + 1))?;
            let w = crate::cosim::gatherer::hex_words(&l.hex, l.width)
                .with_context(|| format!("{}:{}", path.display(), n + 1))?;
            tiles
                .entry(l.tile)
                .or_insert_with(std::collections::BTreeMap::new)
                .entry(s.name().to_string())
                .or_insert_with(Vec::new)
                .push(w);
        }
    }
    let caustic = dir.join("caustic.pmkd").exists();
    Ok(Recording { tiles, caustic })
}

/// Render scene file `name` of `scenes/` at `w x h` with `[run]` overrides (`key=value`),
/// recording its streams: the scene, the golden image and the recording.
pub fn record_scene(
    name: &str,
    overrides: &[&str],
    w: u32,
    h: u32,
) -> anyhow::Result<(pm_model::scene::Scene, pm_model::image_io::Image, Recording)> {
    use pm_model::render::driver::{run_with, Quiet};
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../scenes")
        .join(name);
    let o: Vec<String> = overrides.iter().map(|s| s.to_string()).collect();
    let mut scene = pm_model::scene::load_with_run_overrides(&path, &o)?;
    scene.set_image_size(w, h);
    static RUNS: std::sync::atomic::AtomicU64 = std::sync::atomic::AtomicU64::new(0);
    let k = RUNS.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
    let dir = std::env::temp_dir().join(format!(
        "pmsim-ctrl-{}-{}-{k}",
        name.trim_end_matches(".toml"),
        std::process::id()
    ));
    let opts = pm_model::render::RenderOptions {
        record: Some(&dir),
        ..pm_model::render::RenderOptions::new(pm_model::render::Numerics::Packet)
    };
    let (img, _) = run_with(&scene, &opts, &Quiet)?;
    let rec = read_recording(&dir);
    let _ = std::fs::remove_dir_all(&dir);
    Ok((scene, img, rec?))
}
