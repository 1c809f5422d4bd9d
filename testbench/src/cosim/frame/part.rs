//! A frame's results as files, and the frame put together from them (docs/frame.md "Shards"):
//! every run of `pmsim cosim frame` writes `DIR/part.json` (its groups: each tile's finished
//! pixels as binary16 bits, cycles, counters, failures) and `DIR/golden.exr` (the golden
//! render), then [`finish`] makes the image, `stats.json` and the last line from its parts.
//! `pmsim merge DIR...` reads the parts of several shards and calls the same [`finish`], so a
//! merged frame has the same bits and figures as one run.
//!
//! Partners: `mod.rs` (the run), `bus.rs` ([`Activity`]), `src/cli/merge.rs`.

use super::bus::{Activity, BusCfg, OCC_EVERY};
use crate::error::Error;
use anyhow::{bail, Context, Result};
use pm_model::gatherer::memory::DramStats;
use pm_model::image_io::{self, Image};
use pm_model::num::Fp16;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::ExitCode;

/// The part file's format tag.
pub const PART_FORMAT: &str = "pmsim-frame-part-1";

/// What one group of tiles ended with.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct GroupRecord {
    pub group: usize,
    /// The pixel-sample pass (0 with one sample per pixel).
    #[serde(default)]
    pub pass: u32,
    pub tile0: u32,
    /// Cycles from the group's reset to its last pixel (or to the failure).
    pub cycles: u64,
    /// Per tile: the cycle (from the group's reset) its last pixel left the controller.
    pub tile_done: Vec<u64>,
    /// Per tile: the finished pixels in address order, binary16 RGB bits.
    pub pixels: Vec<Vec<[u16; 3]>>,
    pub act: Activity,
    pub mem: DramStats,
    /// The gatherer's line-byte counter at the end (`bytes_o`).
    pub pg_bytes: u64,
    /// Completed handshakes per port group, controller then gatherer.
    pub ctrl_transactions: Vec<(String, u64)>,
    pub pg_transactions: Vec<(String, u64)>,
    /// Mismatch reports, bus errors, watchdog: each one a mismatch of the frame.
    pub failures: Vec<String>,
    /// The cycle of the lockstep mismatch, if one stopped the group.
    pub mismatch_cycle: Option<u64>,
}

/// One run's groups and the frame they belong to.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct Part {
    pub format: String,
    pub scene: String,
    pub width: u32,
    pub height: u32,
    /// The `[run]` overrides in force (the frame defaults, then `--set`).
    pub set: Vec<String>,
    pub group_tiles: u32,
    pub groups_total: usize,
    /// Pixel samples: every group runs once per sample (pass), the frame buffer averages.
    #[serde(default = "one_pass")]
    pub passes: u32,
    /// `[I, N]`: this run's shard (`[0, 1]` for a whole frame).
    pub shard: [usize; 2],
    pub clock_mhz: f64,
    pub groups: Vec<GroupRecord>,
}

fn one_pass() -> u32 {
    1
}

fn is_zero(v: &u32) -> bool {
    *v == 0
}

/// One tile's figures in stats.json.
#[derive(Serialize)]
struct TileStat {
    tile: u32,
    group: usize,
    /// The pixel-sample pass (left out with one sample per pixel).
    #[serde(skip_serializing_if = "is_zero")]
    pass: u32,
    /// Cycle of the group (from reset) the tile's last pixel left.
    done_cycle: u64,
}

#[derive(Serialize)]
struct FrameStats {
    scene: String,
    width: u32,
    height: u32,
    set: Vec<String>,
    tiles: usize,
    tiles_rendered: usize,
    group_tiles: u32,
    groups: usize,
    /// Sum over the groups of their cycles (each group from reset).
    cycles: u64,
    clock_mhz: f64,
    frame_ms: f64,
    dram: DramStats,
    gatherer_line_bytes: u64,
    mismatches: usize,
    image_identical: bool,
    differing_pixels: usize,
    bus: BusCfg,
    activity: Activity,
    /// Completed handshakes per cycle of the frame, per unit and port group.
    utilisation: BTreeMap<String, f64>,
    /// Mean queue occupancy (hashed and request queues) per cycle.
    occupancy_mean: f64,
    tile_stats: Vec<TileStat>,
}

/// Write `part` as `dir/part.json`.
pub fn write_part(dir: &Path, part: &Part) -> Result<()> {
    let p = dir.join("part.json");
    let json = serde_json::to_string(part).context("part.json")?;
    std::fs::write(&p, json).map_err(Error::path("writing", &p))?;
    Ok(())
}

/// Read and check `dir/part.json`.
pub fn read_part(dir: &Path) -> Result<Part> {
    let p = dir.join("part.json");
    let s = std::fs::read_to_string(&p).map_err(Error::path("reading", &p))?;
    let part: Part =
        serde_json::from_str(&s).with_context(|| format!("{}: not a frame part", p.display()))?;
    if part.format != PART_FORMAT {
        bail!(
            "{}: format {:?}, this pmsim reads {PART_FORMAT:?}",
            p.display(),
            part.format
        );
    }
    for g in &part.groups {
        if g.pixels
            .iter()
            .any(|t| t.len() != 256 && !g.failures.is_empty())
        {
            continue;
        }
        if g.pixels.iter().any(|t| t.len() != 256) {
            bail!(
                "{}: group {} has a tile without its 256 pixels and no failure",
                p.display(),
                g.group
            );
        }
    }
    Ok(part)
}

/// Put `parts` together (checked to be of one frame, every group at most once), compare with
/// `golden`, write `out/image.exr`, `image.png`, `stats.json` and print the summary and the
/// last line. `whole`: every group of the frame must be present (a merge, or a run without
/// `--shard`/`--group-only`).
pub fn finish(
    parts: &[Part],
    golden: &Image,
    out: &Path,
    bus: BusCfg,
    whole: bool,
) -> Result<ExitCode> {
    let Some(first) = parts.first() else {
        bail!("no parts to put together");
    };
    let (w, h) = (first.width, first.height);
    for p in parts {
        if (
            p.scene.as_str(),
            p.width,
            p.height,
            &p.set,
            p.group_tiles,
            p.groups_total,
            p.passes,
        ) != (
            first.scene.as_str(),
            w,
            h,
            &first.set,
            first.group_tiles,
            first.groups_total,
            first.passes,
        ) {
            bail!(
                "the parts are not of one frame: {} {}x{} {:?} groups of {} against {} {}x{} {:?} \
                 groups of {}",
                p.scene,
                p.width,
                p.height,
                p.set,
                p.group_tiles,
                first.scene,
                w,
                h,
                first.set,
                first.group_tiles
            );
        }
    }
    if (golden.width, golden.height) != (w, h) {
        bail!(
            "the golden image is {}x{}, the frame {w}x{h}",
            golden.width,
            golden.height
        );
    }
    let mut groups: Vec<&GroupRecord> = parts.iter().flat_map(|p| &p.groups).collect();
    groups.sort_by_key(|g| (g.group, g.pass));
    for pair in groups.windows(2) {
        if (pair[0].group, pair[0].pass) == (pair[1].group, pair[1].pass) {
            bail!("group {} is in more than one part", pair[0].group);
        }
    }
    let passes = first.passes.max(1);
    if whole && groups.len() != first.groups_total * passes as usize {
        let missing: Vec<usize> = (0..first.groups_total)
            .filter(|&k| groups.iter().filter(|g| g.group == k).count() != passes as usize)
            .collect();
        bail!(
            "groups {missing:?} of the frame's {} are missing",
            first.groups_total
        );
    }
    // Edge tiles: the controller finishes full tiles; the frame buffer drops the pixels
    // outside the image (docs/frame.md).
    let tiles_x = w.div_ceil(16);
    let tiles = (tiles_x * h.div_ceil(16)) as usize;
    let mut img = Image::new(w, h);
    // The frame buffer: per pixel the sum of its passes' values in f64, in pass order (the
    // groups are sorted by pass), then the mean as f32, as `render/tile.rs` averages.
    let mut sums: Vec<Option<[f64; 3]>> = vec![None; (w * h) as usize];
    let mut passes_done = vec![0u32; tiles];
    let mut done = vec![false; tiles];
    let mut wanted = vec![false; tiles];
    let mut failures = 0usize;
    let mut act = Activity::default();
    let mut dram = DramStats::default();
    let (mut cycles, mut pg_bytes) = (0u64, 0u64);
    let mut util: BTreeMap<String, f64> = BTreeMap::new();
    let mut tile_stats = Vec::new();
    for g in &groups {
        let n = (first.group_tiles as usize).min(tiles - g.tile0 as usize);
        wanted[g.tile0 as usize..g.tile0 as usize + n]
            .iter_mut()
            .for_each(|x| *x = true);
        for (k, px) in g.pixels.iter().enumerate() {
            if px.len() != 256 {
                continue;
            }
            let t = g.tile0 + k as u32;
            passes_done[t as usize] += 1;
            let (x0, y0) = ((t % tiles_x) * 16, (t / tiles_x) * 16);
            for (i, p) in px.iter().enumerate() {
                let f = |b: u16| Fp16::from_bits(b).to_f64();
                let (x, y) = (x0 + i as u32 % 16, y0 + i as u32 / 16);
                if x < w && y < h {
                    let v = [f(p[0]), f(p[1]), f(p[2])];
                    let s = &mut sums[(y * w + x) as usize];
                    *s = Some(match *s {
                        None => v,
                        Some(a) => [a[0] + v[0], a[1] + v[1], a[2] + v[2]],
                    });
                }
            }
        }
        for (k, &c) in g.tile_done.iter().enumerate() {
            tile_stats.push(TileStat {
                tile: g.tile0 + k as u32,
                group: g.group,
                pass: g.pass,
                done_cycle: c,
            });
        }
        for f in &g.failures {
            println!("group {}: {f}", g.group);
        }
        failures += g.failures.len();
        act.add(&g.act);
        dram.requests += g.mem.requests;
        dram.bytes += g.mem.bytes;
        cycles += g.cycles;
        pg_bytes += g.pg_bytes;
        let named = g
            .ctrl_transactions
            .iter()
            .map(|(k, v)| (format!("pm_controller {k}"), v))
            .chain(
                g.pg_transactions
                    .iter()
                    .map(|(k, v)| (format!("pm_photon_gatherer {k}"), v)),
            );
        for (name, v) in named {
            *util.entry(name).or_default() += *v as f64;
        }
    }
    for v in util.values_mut() {
        *v /= cycles.max(1) as f64;
    }
    for (t, &n) in passes_done.iter().enumerate() {
        done[t] = n == passes;
    }
    for y in 0..h {
        for x in 0..w {
            if let Some(s) = sums[(y * w + x) as usize] {
                let m = s.map(|c| (c / f64::from(passes)) as f32);
                img.set(x, y, m);
            }
        }
    }
    let mut differing = 0usize;
    for y in 0..h {
        for x in 0..w {
            if !wanted[((y / 16) * tiles_x + x / 16) as usize] {
                continue;
            }
            let (a, b) = (img.get(x, y), golden.get(x, y));
            if a.iter()
                .zip(b.iter())
                .any(|(p, q)| p.to_bits() != q.to_bits())
            {
                differing += 1;
            }
        }
    }
    let rendered = wanted.iter().filter(|&&x| x).count();
    let complete = done.iter().zip(&wanted).all(|(&d, &w)| d || !w);
    let identical = complete && differing == 0;
    std::fs::create_dir_all(out).map_err(Error::path("creating", out))?;
    image_io::write_exr(&img, &out.join("image.exr")).map_err(pm_model::Error::from)?;
    image_io::write_png(&img, &out.join("image.png")).map_err(pm_model::Error::from)?;
    let frame_ms = cycles as f64 / (first.clock_mhz * 1e3);
    let occupancy_mean = act.occupancy_sum as f64 / cycles.max(1) as f64;
    let stats = FrameStats {
        scene: first.scene.clone(),
        width: w,
        height: h,
        set: first.set.clone(),
        tiles,
        tiles_rendered: rendered,
        group_tiles: first.group_tiles,
        groups: groups.len(),
        cycles,
        clock_mhz: first.clock_mhz,
        frame_ms,
        dram,
        gatherer_line_bytes: pg_bytes,
        mismatches: failures,
        image_identical: identical,
        differing_pixels: differing,
        bus,
        activity: act,
        utilisation: util,
        occupancy_mean,
        tile_stats,
    };
    occupancy_chart(
        &stats.activity.occupancy_trace,
        &out.join("occupancy.png"),
        &first.scene,
    )?;
    let sp = out.join("stats.json");
    let json = serde_json::to_string_pretty(&stats).context("stats.json")?;
    std::fs::write(&sp, json).map_err(Error::path("writing", &sp))?;
    println!(
        "{} rays, {} requests, {} results; DRAM {} bytes; frame time {frame_ms:.3} ms at {} MHz; \
         image and stats.json in {}",
        stats.activity.rays,
        stats.activity.requests,
        stats.activity.results,
        stats.dram.bytes,
        first.clock_mhz,
        out.display()
    );
    if !complete {
        println!(
            "{} of the {rendered} tiles asked for finished: the image is not complete",
            done.iter().filter(|&&d| d).count()
        );
    } else if differing > 0 {
        println!("{differing} pixels differ from the golden render");
    }
    if rendered != tiles {
        println!(
            "partial frame: {rendered} of {tiles} tiles (merge the shards with `pmsim merge`)"
        );
    }
    println!(
        "frame {w}x{h}: {rendered} tiles, {cycles} cycles, {failures} mismatches, image \
         identical: {}",
        if identical { "yes" } else { "no" }
    );
    Ok(if identical && failures == 0 {
        ExitCode::SUCCESS
    } else {
        ExitCode::FAILURE
    })
}

/// `occupancy.png`: the gatherer's queue occupancy (hashed and request queues, summed) over the
/// frame's cycles, one point every [`OCC_EVERY`] cycles, the groups one after another.
fn occupancy_chart(trace: &[u32], path: &Path, scene: &str) -> Result<()> {
    use crate::study::chart;
    use plotters::prelude::*;
    let text = chart::font();
    let xhi = (trace.len().max(2) as u64 * OCC_EVERY) as f64;
    let yhi = f64::from(trace.iter().copied().max().unwrap_or(0).max(1)) * 1.1;
    let root = chart::canvas(path, (960, 480))?;
    let caption = format!("pmsim cosim frame {scene}: gatherer queue occupancy");
    let mut c = chart::builder(&root, text, &caption, 20, 60)
        .build_cartesian_2d(0f64..xhi, 0f64..yhi)
        .map_err(|e| chart::error(path, &e))?;
    let mut mesh = c.configure_mesh();
    if text {
        mesh.x_desc("cycle of the frame (groups one after another)")
            .y_desc("entries in the queues")
            .x_label_formatter(&|v| format!("{v:.1e}"));
    } else {
        mesh.x_labels(0).y_labels(0);
    }
    mesh.draw().map_err(|e| chart::error(path, &e))?;
    let pts = trace
        .iter()
        .enumerate()
        .map(|(k, &v)| ((k as u64 * OCC_EVERY) as f64, f64::from(v)));
    c.draw_series(LineSeries::new(pts, BLUE.stroke_width(1)))
        .map_err(|e| chart::error(path, &e))?;
    root.present().map_err(|e| chart::error(path, &e))?;
    Ok(())
}

/// `pmsim merge DIR... --out OUT`: the shards' parts put together; every shard's golden
/// image must be the same bits.
pub fn merge(dirs: &[PathBuf], out: &Path) -> Result<ExitCode> {
    if dirs.is_empty() {
        return Err(Error::flag("DIR", "give the output folders of the shards").into());
    }
    let mut parts = Vec::new();
    let mut golden: Option<(PathBuf, Image)> = None;
    for d in dirs {
        parts.push(read_part(d)?);
        let gp = d.join("golden.exr");
        let g = image_io::read_exr(&gp).map_err(pm_model::Error::from)?;
        match &golden {
            None => golden = Some((gp, g)),
            Some((p0, g0)) => {
                let same = g0.width == g.width
                    && g0.height == g.height
                    && (0..g.height).all(|y| {
                        (0..g.width).all(|x| {
                            let (a, b) = (g0.get(x, y), g.get(x, y));
                            a.iter().zip(&b).all(|(p, q)| p.to_bits() == q.to_bits())
                        })
                    });
                if !same {
                    bail!(
                        "{} and {} differ: the shards rendered different golden frames",
                        p0.display(),
                        gp.display()
                    );
                }
            }
        }
    }
    let (_, g) = golden.expect("at least one shard");
    std::fs::create_dir_all(out).map_err(Error::path("creating", out))?;
    image_io::write_exr(&g, &out.join("golden.exr")).map_err(pm_model::Error::from)?;
    finish(&parts, &g, out, BusCfg::default(), true)
}
