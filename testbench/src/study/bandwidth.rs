//! The photon-map bandwidth study over a design space (issue 11; seed section 7.3.4: the
//! gatherer's hashed queues and cache exist for memory efficiency): one frame's final gathers
//! (`pm_model::render::driver::frame_gathers`) replayed through `pm_model::bandwidth` for every
//! point of a grid of cache geometries, hashed-queue geometries, direction bins, image layouts
//! and traversal bounds; a CSV row per point and order, and a chart of bytes fetched per frame
//! against cache size, one curve per order and layout, with the Hilbert bound and the
//! compulsory bytes. docs/bandwidth.md, "Design-space study"; CLI `testbench/src/cli/bandwidth.rs`;
//! test `testbench/tests/bandwidth_study.rs`.

use anyhow::{bail, Context, Result};
use pm_model::bandwidth::{
    analyse_many, BandwidthReport, CacheConfig, FgQuery, FrameLayout, Order, QueueGeometry, Sink,
    StudyOptions,
};
use pm_model::photon_map::{ImageLayout, MapView, Pruning};
use std::io::Write;
use std::path::Path;

/// The grid `pmsim bandwidth` runs without `--grid`.
pub const DEFAULT_GRID: &str = "cache=16k,32k,64k,128k,256k,512k,1m;line=64;ways=4;queues=17x128;\
     bins=8;layout=heap,blocked;pruning=plane";

/// The grid keys, in the order the CSV gives them.
pub const KEYS: [&str; 8] = [
    "cache",
    "line",
    "ways",
    "queues",
    "hash_shift",
    "bins",
    "layout",
    "pruning",
];

/// A layout value: a fixed layout, or `blocked` (one block per cache line of the point).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum LayoutSpec {
    Fixed(ImageLayout),
    PerLine,
    /// `bottom:L` (`None`: one block per line), aligned to the map's depth.
    Bottom(Option<u32>),
}

impl LayoutSpec {
    /// The layout at a point with lines of `line_bytes`, for a map of `count` nodes.
    pub fn at(self, line_bytes: usize, count: u64) -> ImageLayout {
        let per_line = || match ImageLayout::blocked_for_line(line_bytes) {
            ImageLayout::Blocked { levels } => levels,
            _ => 2,
        };
        match self {
            LayoutSpec::Fixed(l) => l,
            LayoutSpec::PerLine => ImageLayout::blocked_for_line(line_bytes),
            LayoutSpec::Bottom(l) => ImageLayout::bottom_blocked(l.unwrap_or_else(per_line), count),
        }
    }
}

/// A parsed `--grid`: the values of each key (defaults for the keys not given).
#[derive(Clone, Debug, PartialEq)]
pub struct Grid {
    pub cache: Vec<usize>,
    pub line: Vec<usize>,
    pub ways: Vec<usize>,
    /// `(count, slots)`.
    pub queues: Vec<(usize, usize)>,
    pub hash_shift: Vec<u32>,
    pub bins: Vec<u32>,
    pub layout: Vec<LayoutSpec>,
    pub pruning: Vec<Pruning>,
}

fn bytes_value(key: &str, v: &str) -> Result<usize> {
    let t = v.to_ascii_lowercase();
    let (num, mul) = if let Some(n) = t.strip_suffix('k') {
        (n, 1024)
    } else if let Some(n) = t.strip_suffix('m') {
        (n, 1024 * 1024)
    } else {
        (t.as_str(), 1)
    };
    let n: usize = num
        .parse()
        .with_context(|| format!("--grid: {key}: `{v}` is not a byte count (e.g. 256, 16k, 1m)"))?;
    n.checked_mul(mul)
        .filter(|&b| b > 0)
        .with_context(|| format!("--grid: {key}: `{v}` must be a positive byte count"))
}

fn int_value<T: std::str::FromStr>(key: &str, v: &str, what: &str) -> Result<T> {
    v.parse()
        .map_err(|_| anyhow::anyhow!("--grid: {key}: `{v}` is not {what}"))
}

impl Grid {
    /// `key=v1,v2;key=v3,...` over [`KEYS`]: `cache` and `line` byte counts (`16k`, `1m`),
    /// `ways`, `queues` as `COUNTxSLOTS`, `hash_shift`, `bins` (direction bins per axis),
    /// `layout` (`heap`, `blocked` = one block per line, `blocked:L`, `bottom`, `bottom:L`: the
    /// same aligned to the bottom of the tree), `pruning` (`plane`,
    /// `cell`, `best_first`). Keys not given take the defaults of [`DEFAULT_GRID`] (and the
    /// gatherer's `HASH_SHIFT`). Errors name the key and the value.
    pub fn parse(spec: &str) -> Result<Grid> {
        let mut g = Grid {
            cache: vec![16 * 1024],
            line: vec![64],
            ways: vec![4],
            queues: vec![(pm_model::params::FG_QUEUES, pm_model::params::QUEUE_SLOTS)],
            hash_shift: vec![pm_model::params::HASH_SHIFT],
            bins: vec![8],
            layout: vec![LayoutSpec::Fixed(ImageLayout::Heap)],
            pruning: vec![Pruning::Plane],
        };
        let mut seen: Vec<&str> = Vec::new();
        if spec.trim().is_empty() {
            bail!("--grid: the spec is empty; expected key=v1,v2;key=v3,... over {KEYS:?}");
        }
        for token in spec.split(';') {
            let t = token.trim();
            if t.is_empty() {
                bail!("--grid: an empty token (a stray `;`?) in `{spec}`");
            }
            let Some((key, vals)) = t.split_once('=') else {
                bail!("--grid: token `{t}` has no `=`; expected key=v1,v2,...");
            };
            let key = key.trim();
            let Some(&k) = KEYS.iter().find(|&&k| k == key) else {
                bail!("--grid: unknown key `{key}` in `{t}`; the keys are {KEYS:?}");
            };
            if seen.contains(&k) {
                bail!("--grid: key `{k}` is given twice");
            }
            seen.push(k);
            let vs: Vec<&str> = vals.split(',').map(str::trim).collect();
            if vs.iter().any(|v| v.is_empty()) {
                bail!("--grid: {k}: an empty value in `{vals}`");
            }
            match k {
                "cache" => g.cache = vs.iter().map(|v| bytes_value(k, v)).collect::<Result<_>>()?,
                "line" => g.line = vs.iter().map(|v| bytes_value(k, v)).collect::<Result<_>>()?,
                "ways" => {
                    g.ways = vs
                        .iter()
                        .map(|v| int_value(k, v, "a number of ways"))
                        .collect::<Result<_>>()?
                }
                "queues" => {
                    g.queues = vs
                        .iter()
                        .map(|v| {
                            let (c, s) = v.split_once('x').with_context(|| {
                                format!("--grid: queues: `{v}` is not COUNTxSLOTS (e.g. 17x128)")
                            })?;
                            let c: usize = int_value(k, c, "a queue count")?;
                            let s: usize = int_value(k, s, "a slot count")?;
                            if c == 0 || s == 0 {
                                bail!("--grid: queues: `{v}`: count and slots must be at least 1");
                            }
                            Ok((c, s))
                        })
                        .collect::<Result<_>>()?
                }
                "hash_shift" => {
                    g.hash_shift = vs
                        .iter()
                        .map(|v| {
                            let s: u32 = int_value(k, v, "a shift (0 to 16)")?;
                            if s > 16 {
                                bail!("--grid: hash_shift: `{v}` must be 0 to 16");
                            }
                            Ok(s)
                        })
                        .collect::<Result<_>>()?
                }
                "bins" => {
                    g.bins = vs
                        .iter()
                        .map(|v| {
                            let b: u32 = int_value(k, v, "a number of bins per axis")?;
                            if b == 0 {
                                bail!("--grid: bins: `{v}` must be at least 1");
                            }
                            Ok(b)
                        })
                        .collect::<Result<_>>()?
                }
                "layout" => {
                    g.layout = vs
                        .iter()
                        .map(|v| match *v {
                            "heap" => Ok(LayoutSpec::Fixed(ImageLayout::Heap)),
                            "blocked" => Ok(LayoutSpec::PerLine),
                            "bottom" => Ok(LayoutSpec::Bottom(None)),
                            _ if v.starts_with("bottom:") => {
                                let l = v["bottom:".len()..]
                                    .parse::<u32>()
                                    .ok()
                                    .filter(|l| (1..=12).contains(l))
                                    .with_context(|| {
                                        format!("--grid: layout: `{v}`: bottom:LEVELS takes 1 to 12 levels")
                                    })?;
                                Ok(LayoutSpec::Bottom(Some(l)))
                            }
                            _ => {
                                let l = v
                                    .strip_prefix("blocked:")
                                    .and_then(|l| l.parse::<u32>().ok())
                                    .with_context(|| {
                                        format!(
                                            "--grid: layout: `{v}` is not heap, blocked, blocked:LEVELS, bottom or bottom:LEVELS"
                                        )
                                    })?;
                                let l = ImageLayout::Blocked { levels: l }
                                    .validate()
                                    .map_err(|e| anyhow::anyhow!("--grid: layout: `{v}`: {e}"))?;
                                Ok(LayoutSpec::Fixed(l))
                            }
                        })
                        .collect::<Result<_>>()?
                }
                "pruning" => {
                    g.pruning = vs
                        .iter()
                        .map(|v| match *v {
                            "plane" => Ok(Pruning::Plane),
                            "cell" => Ok(Pruning::Cell),
                            "best_first" => Ok(Pruning::BestFirst),
                            _ => bail!("--grid: pruning: `{v}` is not plane, cell or best_first"),
                        })
                        .collect::<Result<_>>()?
                }
                _ => unreachable!("every key of KEYS is matched"),
            }
        }
        // Every cache geometry must be one the gatherer's cache can have.
        for &bytes in &g.cache {
            for &line in &g.line {
                for &ways in &g.ways {
                    let c = CacheConfig {
                        bytes,
                        line_bytes: line,
                        ways,
                    };
                    c.sets().map_err(|e| {
                        anyhow::anyhow!(
                            "--grid: cache={bytes} line={line} ways={ways} is not a possible cache: {e}"
                        )
                    })?;
                }
            }
        }
        Ok(g)
    }

    /// Points of the grid.
    pub fn len(&self) -> usize {
        self.cache.len()
            * self.line.len()
            * self.ways.len()
            * self.queues.len()
            * self.hash_shift.len()
            * self.bins.len()
            * self.layout.len()
            * self.pruning.len()
    }

    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }
}

/// One CSV row: a grid point and one order's figures.
#[derive(Clone, Debug, PartialEq)]
pub struct Row {
    pub pruning: Pruning,
    pub queues: QueueGeometry,
    pub bins: u32,
    pub layout: ImageLayout,
    pub cache: CacheConfig,
    pub order: Order,
    pub gathers: u64,
    pub records_read: u64,
    pub bytes_fetched: u64,
    pub fetched_vs_request: f64,
    pub fetched_vs_hilbert: f64,
    pub compulsory_bytes: u64,
    pub hit_rate: f64,
    pub laid_out_image_bytes: u64,
}

pub const CSV_HEADER: &str = "pruning,queues,slots,hash_shift,bins,layout,cache_bytes,line_bytes,ways,order,gathers,records_per_gather,bytes_fetched,fetched_vs_request,fetched_vs_hilbert,compulsory_bytes,hit_rate,image_bytes";

fn pruning_name(p: Pruning) -> &'static str {
    match p {
        Pruning::Plane => "plane",
        Pruning::Cell => "cell",
        Pruning::BestFirst => "best_first",
    }
}

impl Row {
    pub fn csv(&self) -> String {
        format!(
            "{},{},{},{},{},{},{},{},{},{},{},{:.3},{},{:.6},{:.6},{},{:.6},{}",
            pruning_name(self.pruning),
            self.queues.count,
            self.queues.slots,
            self.queues.hash_shift,
            self.bins,
            self.layout.name(),
            self.cache.bytes,
            self.cache.line_bytes,
            self.cache.ways,
            self.order.name(),
            self.gathers,
            self.records_read as f64 / self.gathers.max(1) as f64,
            self.bytes_fetched,
            self.fetched_vs_request,
            self.fetched_vs_hilbert,
            self.compulsory_bytes,
            self.hit_rate,
            self.laid_out_image_bytes
        )
    }
}

fn rows_of(r: &BandwidthReport, bins: u32) -> Vec<Row> {
    r.orders
        .iter()
        .map(|o| Row {
            pruning: r.pruning,
            queues: r.queue_geometry,
            bins,
            layout: r.image_layout,
            cache: r.cache,
            order: o.order,
            gathers: o.gathers,
            records_read: o.records_read,
            bytes_fetched: o.bytes_fetched,
            fetched_vs_request: o.fetched_vs_request,
            fetched_vs_hilbert: o.fetched_vs_hilbert,
            compulsory_bytes: r.compulsory_bytes,
            hit_rate: o.hit_rate,
            laid_out_image_bytes: r.laid_out_image_bytes,
        })
        .collect()
}

/// Runs the grid over one frame's gathers. Points sharing the traversal bound, the queues and
/// the bins share their traces (one pass per order feeds every layout and cache). `progress`
/// gets a line per pass.
pub fn run_grid(
    image: &[u8],
    queries: &[FgQuery],
    k: usize,
    max_radius: f64,
    frame: FrameLayout,
    grid: &Grid,
    progress: &dyn Fn(&str),
) -> Result<Vec<Row>> {
    let map = MapView::parse(image)?;
    let mut sinks = Vec::new();
    for &layout in &grid.layout {
        for &line in &grid.line {
            for &ways in &grid.ways {
                for &bytes in &grid.cache {
                    let l = layout.at(line, map.len());
                    let s = Sink {
                        layout: l,
                        cache: CacheConfig {
                            bytes,
                            line_bytes: line,
                            ways,
                        },
                    };
                    if !sinks.contains(&s) {
                        sinks.push(s);
                    }
                }
            }
        }
    }
    let groups = grid.pruning.len() * grid.queues.len() * grid.hash_shift.len() * grid.bins.len();
    let mut rows = Vec::new();
    let mut done = 0;
    for &pruning in &grid.pruning {
        for &(count, slots) in &grid.queues {
            for &hash_shift in &grid.hash_shift {
                for &bins in &grid.bins {
                    done += 1;
                    progress(&format!(
                        "pass {done}/{groups}: pruning {}, queues {count}x{slots}, hash_shift {hash_shift}, bins {bins}: {} orders x {} gathers into {} caches",
                        pruning_name(pruning),
                        Order::ALL.len(),
                        queries.iter().filter(|q| q.hit.is_some()).count(),
                        sinks.len()
                    ));
                    let opts = StudyOptions {
                        queues: QueueGeometry {
                            count,
                            slots,
                            hash_shift,
                        },
                        pruning,
                    };
                    let lay = FrameLayout {
                        direction_bins: bins,
                        ..frame
                    };
                    let reports =
                        analyse_many(queries, &map, k, max_radius, lay, &opts, &sinks, &|_| {})?;
                    for r in &reports {
                        rows.extend(rows_of(r, bins));
                    }
                }
            }
        }
    }
    Ok(rows)
}

/// Writes the rows as CSV (atomically: a temporary file, then renamed).
pub fn write_csv(rows: &[Row], path: &Path) -> Result<()> {
    let tmp = path.with_extension("csv.tmp");
    {
        let mut f = std::io::BufWriter::new(
            std::fs::File::create(&tmp).with_context(|| format!("creating {}", tmp.display()))?,
        );
        writeln!(f, "{CSV_HEADER}")?;
        for r in rows {
            writeln!(f, "{}", r.csv())?;
        }
        f.flush()?;
    }
    std::fs::rename(&tmp, path).with_context(|| format!("writing {}", path.display()))?;
    Ok(())
}

/// The chart: bytes fetched per frame (log) against cache bytes (log), for the first values
/// of every key but `cache` and `layout`: one curve per order and layout (colour by order,
/// solid for the heap image, dashed for the others), the `hilbert` bound thick, the
/// compulsory bytes of each layout a black line.
pub fn plot(rows: &[Row], path: &Path, title: &str) -> Result<()> {
    use plotters::prelude::*;
    let text = crate::study::sweep::font();
    if !text {
        eprintln!(
            "bandwidth: no system font found: {} has no text",
            path.display()
        );
    }
    let pe = |e: &dyn std::fmt::Display| anyhow::anyhow!("plotting {}: {e}", path.display());
    let Some(first) = rows.first() else {
        bail!("bandwidth: nothing to plot");
    };
    let sel: Vec<&Row> = rows
        .iter()
        .filter(|r| {
            r.pruning == first.pruning
                && r.queues == first.queues
                && r.bins == first.bins
                && r.cache.line_bytes == first.cache.line_bytes
                && r.cache.ways == first.cache.ways
        })
        .collect();
    let mut layouts: Vec<ImageLayout> = sel.iter().map(|r| r.layout).collect();
    layouts.dedup();
    let mut uniq = Vec::new();
    for l in layouts {
        if !uniq.contains(&l) {
            uniq.push(l);
        }
    }
    let layouts = uniq;
    // x: log2 of the cache bytes (the grid's sizes are powers of two; ticks at each).
    let lg = |b: usize| (b as f64).log2();
    let (xlo, xhi) = sel.iter().fold((f64::MAX, f64::MIN), |(a, b), r| {
        (a.min(lg(r.cache.bytes)), b.max(lg(r.cache.bytes)))
    });
    let ys = sel
        .iter()
        .flat_map(|r| [r.bytes_fetched as f64, r.compulsory_bytes as f64]);
    let (ylo, yhi) = ys.fold((f64::MAX, f64::MIN), |(a, b), y| (a.min(y), b.max(y)));
    let (xlo, xhi) = (xlo - 0.3, (xhi + 0.3).max(xlo + 1.0));
    // Room below the curves for the legend.
    let (ylo, yhi) = ((ylo / 40.0).max(1.0), (yhi * 1.5).max(ylo * 2.0 + 2.0));
    let root = crate::study::chart::canvas(path, (1100, 720))?;
    let mut chart = crate::study::chart::builder(&root, text, title, 20, 80)
        .build_cartesian_2d(xlo..xhi, (ylo..yhi).log_scale())
        .map_err(|e| pe(&e))?;
    let mut mesh = chart.configure_mesh();
    if text {
        let ticks = ((xhi.floor() - xlo.ceil()) as usize + 1).max(2);
        mesh.x_desc(format!(
            "cache bytes ({} B lines, {} ways; log)",
            first.cache.line_bytes, first.cache.ways
        ))
        .y_desc("photon-map bytes fetched per frame (log)")
        .x_labels(ticks)
        .x_label_formatter(&|v| {
            let b = 2f64.powf(v.round());
            if b >= 1024.0 * 1024.0 {
                format!("{:.0} MiB", b / 1048576.0)
            } else if b >= 1024.0 {
                format!("{:.0} KiB", b / 1024.0)
            } else {
                format!("{b:.0} B")
            }
        })
        .y_label_formatter(&|v| format!("{:.1e}", v));
    } else {
        mesh.x_labels(0).y_labels(0);
    }
    mesh.draw().map_err(|e| pe(&e))?;
    for (li, &layout) in layouts.iter().enumerate() {
        for (oi, &order) in Order::ALL.iter().enumerate() {
            let mut pts: Vec<(f64, f64)> = sel
                .iter()
                .filter(|r| r.layout == layout && r.order == order)
                .map(|r| (lg(r.cache.bytes), r.bytes_fetched as f64))
                .collect();
            pts.sort_by(|a, b| a.0.total_cmp(&b.0));
            let color = Palette99::pick(oi).to_rgba();
            let width = if order == Order::Hilbert { 4 } else { 2 };
            let label = format!("{} / {}", order.name(), layout.name());
            let style = color.stroke_width(width);
            let series = if li == 0 {
                chart
                    .draw_series(LineSeries::new(pts.clone(), style))
                    .map_err(|e| pe(&e))?
            } else {
                chart
                    .draw_series(DashedLineSeries::new(pts.clone(), 10, 6, style))
                    .map_err(|e| pe(&e))?
            };
            if text {
                series
                    .label(label)
                    .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], style));
            }
            chart
                .draw_series(pts.iter().map(|&p| Circle::new(p, 3, color.filled())))
                .map_err(|e| pe(&e))?;
        }
        let mut comp: Vec<(f64, f64)> = sel
            .iter()
            .filter(|r| r.layout == layout && r.order == Order::Request)
            .map(|r| (lg(r.cache.bytes), r.compulsory_bytes as f64))
            .collect();
        comp.sort_by(|a, b| a.0.total_cmp(&b.0));
        let style = BLACK.stroke_width(if li == 0 { 2 } else { 1 });
        let s = chart
            .draw_series(DashedLineSeries::new(comp, 4, 4, style))
            .map_err(|e| pe(&e))?;
        if text {
            s.label(format!("compulsory / {}", layout.name()))
                .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], style));
        }
    }
    if text {
        chart
            .configure_series_labels()
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK)
            .label_font(("sans-serif", 12))
            .position(SeriesLabelPosition::LowerLeft)
            .draw()
            .map_err(|e| pe(&e))?;
    }
    root.present().map_err(|e| pe(&e))?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn grid_parses_with_defaults_and_names_the_bad_field() {
        let g = Grid::parse(DEFAULT_GRID).unwrap();
        assert_eq!(g.cache.len(), 7);
        assert_eq!(g.len(), 14);
        assert_eq!(g.queues, vec![(17, 128)]);
        let g = Grid::parse("cache=256k;queues=17x128,8x64;layout=blocked:3;pruning=best_first")
            .unwrap();
        assert_eq!(g.cache, vec![256 * 1024]);
        assert_eq!(g.queues, vec![(17, 128), (8, 64)]);
        assert_eq!(
            g.layout,
            vec![LayoutSpec::Fixed(ImageLayout::Blocked { levels: 3 })]
        );
        let err = |s: &str| format!("{:#}", Grid::parse(s).unwrap_err());
        for (spec, want) in [
            ("cache=16q", "cache"),
            ("lines=64", "unknown key `lines`"),
            ("queues=17", "COUNTxSLOTS"),
            ("queues=0x4", "queues"),
            ("layout=vEB", "layout"),
            ("layout=blocked:13", "layout"),
            ("pruning=fast", "pruning"),
            ("bins=0", "bins"),
            ("ways=3", "ways=3"),
            ("cache=16k;cache=32k", "twice"),
            ("cache=", "cache"),
            ("", "empty"),
            ("hash_shift=17", "hash_shift"),
        ] {
            let e = err(spec);
            assert!(e.contains(want), "{spec}: {e}");
        }
    }
}
