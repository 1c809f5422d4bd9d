//! The generic lockstep runner: each cycle the same inputs go to the Verilated RTL and to the
//! Rust cycle model, and every output port is compared bit for bit. At the first difference
//! (or the first SVA failure) the run stops with a [`Mismatch`] report.

use crate::error::Error;
use crate::harness::report::{self, Mismatch};
use crate::harness::vcd::{ModelVcd, WaveClock};
use crate::verilated::{Rtl, TopFns};
use pm_model::sim::{CycleModel, PortDir, PortHandle, PortMap};
use std::collections::VecDeque;
use std::path::{Path, PathBuf};

/// Drives a design's inputs. Deterministic: the same seed gives the same inputs, given the same
/// outputs (a stimulus may react to them, e.g. to hold a word while `ready` is low).
pub trait Stimulus {
    /// Fill `inp` for `cycle`; `prev_out` holds the outputs sampled in the previous cycle.
    fn drive(&mut self, cycle: u64, prev_out: &[u32], inp: &mut [u32]);
    /// Stop the run before `Options::cycles` (checked after every cycle): the stimulus is done,
    /// or its watchdog saw no progress. The reason goes into [`Outcome::stopped`].
    fn finished(&self) -> Option<String> {
        None
    }
    /// The tile the stimulus is driving in this cycle (its first packet sent, its last
    /// result not yet taken), for waveforms of a tile range; `None` if it has no tiles.
    fn tile(&self) -> Option<u64> {
        None
    }
}

/// Waveform recording.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum VcdMode {
    /// No waveforms.
    Off,
    /// Every cycle, into `DIR/rtl.vcd` and `DIR/model.vcd`.
    Full(PathBuf),
    /// Only the last `cycles` before a mismatch (nothing is written if the run passes): the
    /// model's from a ring buffer, the RTL's by replaying the run with tracing switched on
    /// for the window alone.
    Window(PathBuf, u64),
    /// The cycles of `span` into `DIR/rtl.vcd` and `DIR/model.vcd` whether the run passes or
    /// not, and on a mismatch the last `window` cycles before it into `DIR/mismatch/`.
    Span {
        dir: PathBuf,
        span: WaveSpan,
        window: u64,
    },
}

/// What a [`VcdMode::Span`] records: cycles `a..b`, or the cycles in which the stimulus
/// drives a tile of `a..b` ([`Stimulus::tile`]), both half-open.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum WaveSpan {
    Cycles(std::ops::Range<u64>),
    Tiles(std::ops::Range<u64>),
}

impl WaveSpan {
    /// Whether cycle `cycle`, with the stimulus on `tile`, is in the span.
    pub fn contains(&self, cycle: u64, tile: Option<u64>) -> bool {
        match self {
            WaveSpan::Cycles(r) => r.contains(&cycle),
            WaveSpan::Tiles(r) => tile.is_some_and(|t| r.contains(&t)),
        }
    }

    /// No cycle after `cycle` (driving `tile`) can be in the span.
    fn over(&self, cycle: u64, tile: Option<u64>) -> bool {
        match self {
            WaveSpan::Cycles(r) => cycle + 1 >= r.end,
            WaveSpan::Tiles(r) => tile.is_some_and(|t| t >= r.end),
        }
    }
}

/// Parse `A..B` (half-open, A < B) of `--wave-cycles` / `--wave-tiles`.
pub fn parse_span(flag: &'static str, s: &str) -> Result<std::ops::Range<u64>, Error> {
    let bad = |why: &str| Error::flag(flag, format!("`{s}`: {why}"));
    let (a, b) = s
        .split_once("..")
        .ok_or_else(|| bad("give a half-open range A..B, e.g. 1000..3000"))?;
    let a: u64 = a.trim().parse().map_err(|_| bad("A is not a number"))?;
    let b: u64 = b.trim().parse().map_err(|_| bad("B is not a number"))?;
    if a >= b {
        return Err(bad("the range is empty (A must be less than B)"));
    }
    Ok(a..b)
}

/// Fault injection into the model's outputs, to prove the checker.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Injection {
    pub cycle: u64,
    pub port: String,
    pub bit: usize,
}

impl Injection {
    /// `CYCLE:PORT:BIT` of `--inject-flip`.
    pub fn parse(s: &str) -> Result<Self, Error> {
        let bad = |why: &str| Error::flag("--inject-flip", format!("`{s}`: {why}"));
        let parts: Vec<&str> = s.split(':').collect();
        let [cycle, port, bit] = parts[..] else {
            return Err(bad("give CYCLE:PORT:BIT, e.g. 1200:ray_o:3"));
        };
        Ok(Injection {
            cycle: cycle.parse().map_err(|_| bad("CYCLE is not a number"))?,
            port: port.to_string(),
            bit: bit.parse().map_err(|_| bad("BIT is not a number"))?,
        })
    }
}

impl std::fmt::Display for Injection {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}:{}:{}", self.cycle, self.port, self.bit)
    }
}

/// Options of one lockstep run.
#[derive(Clone, Debug)]
pub struct Options {
    pub cycles: u64,
    /// Transactions shown in a mismatch report.
    pub history: usize,
    pub vcd: VcdMode,
    pub inject: Option<Injection>,
    /// The command line that reproduces this run, for the report.
    pub repro: String,
    /// The clock the waveforms' times follow.
    pub clock: WaveClock,
    /// Waveforms as FST (`--fst`): the VCDs are rewritten when they are complete.
    pub fst: bool,
}

impl Default for Options {
    fn default() -> Self {
        Options {
            cycles: 100_000,
            history: 16,
            vcd: VcdMode::Off,
            inject: None,
            repro: String::new(),
            clock: WaveClock::default(),
            fst: false,
        }
    }
}

/// What a run ended with.
#[derive(Debug)]
pub struct Outcome {
    pub cycles: u64,
    pub mismatch: Option<Box<Mismatch>>,
    /// Files written (waveforms).
    pub files: Vec<PathBuf>,
    /// Why the mismatch's waveforms could not be written (the report is kept either way).
    pub vcd_error: Option<String>,
    /// The cycle of [`Options::inject`] was reached and the bit flipped.
    pub injected: bool,
    /// Completed handshakes per qualified port group (`valid && ready`), for summaries.
    pub transactions: Vec<(String, u64)>,
    /// Why the stimulus ended the run early, if it did ([`Stimulus::finished`]).
    pub stopped: Option<String>,
}

impl Outcome {
    pub fn passed(&self) -> bool {
        self.mismatch.is_none()
    }
}

/// One recorded cycle.
#[derive(Clone, Debug)]
pub struct Record {
    pub cycle: u64,
    pub inp: Vec<u32>,
    pub model: Vec<u32>,
    pub rtl: Vec<u32>,
    /// Model outputs just after the clock edge (same inputs), for the waveform.
    pub model_post: Vec<u32>,
    pub trace_post: Vec<u64>,
}

impl Record {
    fn empty() -> Self {
        Record {
            cycle: 0,
            inp: Vec::new(),
            model: Vec::new(),
            rtl: Vec::new(),
            model_post: Vec::new(),
            trace_post: Vec::new(),
        }
    }

    fn fill(
        &mut self,
        cycle: u64,
        inp: &[u32],
        model: &[u32],
        rtl: &[u32],
        post: Option<(&Vec<u32>, &Vec<u64>)>,
    ) {
        fn set<T: Copy>(dst: &mut Vec<T>, src: &[T]) {
            dst.clear();
            dst.extend_from_slice(src);
        }
        self.cycle = cycle;
        set(&mut self.inp, inp);
        set(&mut self.model, model);
        set(&mut self.rtl, rtl);
        match post {
            Some((p, t)) => {
                set(&mut self.model_post, p);
                set(&mut self.trace_post, t);
            }
            None => {
                self.model_post.clear();
                self.trace_post.clear();
            }
        }
    }
}

/// What a test reads back from its stimulus after a run: the harness owns the stimulus (and
/// may build a second one to replay a mismatch's waveform window), so [`observe`] wraps the
/// factory and keeps `snap` of each stimulus as it is dropped. The main run's stimulus is
/// dropped last, when [`run`] returns, so the cell then holds its final state.
pub type Observation<T> = std::rc::Rc<std::cell::RefCell<Option<T>>>;

/// `make` as a factory for [`run`], and the cell that holds `snap` of the run's stimulus once
/// the run is over (`None` if no stimulus was built).
pub fn observe<S, T>(
    make: impl Fn() -> S + 'static,
    snap: fn(&S) -> T,
) -> (impl Fn() -> Box<dyn Stimulus>, Observation<T>)
where
    S: Stimulus + 'static,
    T: 'static,
{
    struct Observed<S, T> {
        stim: S,
        snap: fn(&S) -> T,
        cell: Observation<T>,
    }
    impl<S: Stimulus, T> Stimulus for Observed<S, T> {
        fn drive(&mut self, cycle: u64, prev_out: &[u32], inp: &mut [u32]) {
            self.stim.drive(cycle, prev_out, inp);
        }
        fn finished(&self) -> Option<String> {
            self.stim.finished()
        }
    }
    impl<S, T> Drop for Observed<S, T> {
        fn drop(&mut self) {
            *self.cell.borrow_mut() = Some((self.snap)(&self.stim));
        }
    }
    let cell: Observation<T> = Default::default();
    let c2 = cell.clone();
    let factory = move || {
        Box::new(Observed {
            stim: make(),
            snap,
            cell: c2.clone(),
        }) as Box<dyn Stimulus>
    };
    (factory, cell)
}

/// Cycles kept for reports when no VCD window asks for more.
const REPORT_RING: u64 = 4096;

/// Run `model` against `fns` for `opts.cycles` cycles. `make_stim` must build the same stimulus
/// each time it is called (the RTL's window waveform replays the run).
pub fn run(
    model: &mut dyn CycleModel,
    fns: &'static TopFns,
    make_stim: &dyn Fn() -> Box<dyn Stimulus>,
    opts: &Options,
) -> anyhow::Result<Outcome> {
    Rtl::check_ports(fns, model.ports())?;
    // A folder written during the run is checked before it. A mismatch window's folder is
    // made when the window is written, after the report (the commands check a folder the user
    // named at their start).
    if let VcdMode::Full(dir) | VcdMode::Span { dir, .. } = &opts.vcd {
        crate::harness::vcd::check_dir(dir)?;
    }
    let traced = matches!(opts.vcd, VcdMode::Full(_) | VcdMode::Span { .. });
    let mut rtl = Rtl::new(fns, traced);
    let mut model_vcd = None;
    let mut files = Vec::new();
    // A span's files are opened at its first cycle and closed after its last.
    let mut span_state = SpanState::Before;
    if let VcdMode::Full(dir) = &opts.vcd {
        let r = dir.join("rtl.vcd");
        rtl.vcd_open(&r, opts.clock)?;
        let m = dir.join("model.vcd");
        model_vcd = Some(ModelVcd::create(&m, model, opts.clock)?);
        files.extend([r, m]);
    }
    let ring_len = match &opts.vcd {
        VcdMode::Window(_, n) | VcdMode::Span { window: n, .. } => (*n).max(REPORT_RING),
        _ => REPORT_RING,
    };
    let record_post = !matches!(opts.vcd, VcdMode::Off);

    let pm = model.ports().clone();
    let (iw, ow) = (pm.in_words(), pm.out_words());
    let mut stim = make_stim();
    let mut inp = vec![0u32; iw];
    let mut out_m = vec![0u32; ow];
    let mut out_r = vec![0u32; ow];
    let mut prev = vec![0u32; ow];
    let mut post = vec![0u32; ow];
    let mut trace = Vec::new();
    let mut ring: VecDeque<Record> = VecDeque::with_capacity(ring_len.min(1 << 16) as usize);
    let inject = opts
        .inject
        .as_ref()
        .map(|i| check_injection(&pm, i))
        .transpose()?;
    let mut injected = false;

    let mut hs = Handshakes::new(&pm);
    for cycle in 0..opts.cycles {
        stim.drive(cycle, &prev, &mut inp);
        if let VcdMode::Span { dir, span, .. } = &opts.vcd {
            if span_state == SpanState::Before && span.contains(cycle, stim.tile()) {
                let r = dir.join("rtl.vcd");
                rtl.vcd_open(&r, opts.clock)?;
                let m = dir.join("model.vcd");
                model_vcd = Some(ModelVcd::create(&m, model, opts.clock)?);
                files.extend([r, m]);
                span_state = SpanState::In;
            }
        }
        model.eval(&inp, &mut out_m);
        if let Some((c, word, bit)) = inject {
            if c == cycle {
                out_m[word + bit / 32] ^= 1 << (bit % 32);
                injected = true;
            }
        }
        rtl.cycle(&inp, &mut out_r);
        model.tick(&inp);
        if record_post {
            model.eval(&inp, &mut post);
            trace.clear();
            model.trace_values(&mut trace);
            if let Some(v) = &mut model_vcd {
                v.cycle(cycle, &inp, &out_m, &post, &trace)?;
            }
        }
        // Reuse the oldest record's buffers: no allocation per cycle once the ring is full.
        let mut rec = if ring.len() as u64 == ring_len {
            ring.pop_front().unwrap_or_else(Record::empty)
        } else {
            Record::empty()
        };
        rec.fill(
            cycle,
            &inp,
            &out_m,
            &out_r,
            record_post.then_some((&post, &trace)),
        );
        ring.push_back(rec);
        let sva = rtl.got_error();
        if out_m != out_r || sva {
            rtl.vcd_close();
            // One Verilated instance at a time (the window replay makes another).
            drop(rtl);
            // The report first: nothing that can fail (waveform writing) may lose it.
            let m = report::build(model, &ring, cycle, sva, opts);
            let mut vcd_error = None;
            if let Some(v) = model_vcd.take() {
                if let Err(e) = v.finish() {
                    vcd_error = Some(format!("{e:#}"));
                }
            }
            let window = match &opts.vcd {
                VcdMode::Window(dir, n) => Some((dir.clone(), *n)),
                VcdMode::Span { dir, window, .. } if *window > 0 => {
                    Some((dir.join("mismatch"), *window))
                }
                _ => None,
            };
            if let Some((dir, n)) = window {
                match write_window(model, fns, make_stim, &ring, cycle, n, &dir, opts.clock) {
                    Ok(f) => files.extend(f),
                    Err(e) => vcd_error = Some(format!("{e:#}")),
                }
            }
            let files = match crate::harness::fst::as_asked(files, opts.fst) {
                Ok(f) => f,
                Err(e) => {
                    vcd_error = Some(format!("{e:#}"));
                    Vec::new()
                }
            };
            return Ok(Outcome {
                cycles: cycle + 1,
                mismatch: Some(Box::new(m)),
                files,
                vcd_error,
                injected,
                transactions: hs.totals(),
                stopped: None,
            });
        }
        hs.count(&inp, &out_m);
        std::mem::swap(&mut prev, &mut out_m);
        if let VcdMode::Span { span, .. } = &opts.vcd {
            if span_state == SpanState::In && span.over(cycle, stim.tile()) {
                rtl.vcd_close();
                if let Some(v) = model_vcd.take() {
                    v.finish()?;
                }
                span_state = SpanState::After;
            }
        }
        if let Some(reason) = stim.finished() {
            rtl.vcd_close();
            if let Some(v) = model_vcd.take() {
                v.finish()?;
            }
            return Ok(Outcome {
                cycles: cycle + 1,
                mismatch: None,
                files: crate::harness::fst::as_asked(files, opts.fst)?,
                vcd_error: None,
                injected,
                transactions: hs.totals(),
                stopped: Some(reason),
            });
        }
    }
    rtl.vcd_close();
    if let Some(v) = model_vcd.take() {
        v.finish()?;
    }
    Ok(Outcome {
        cycles: opts.cycles,
        mismatch: None,
        files: crate::harness::fst::as_asked(files, opts.fst)?,
        vcd_error: None,
        injected,
        transactions: hs.totals(),
        stopped: None,
    })
}

/// Where a run is relative to its [`WaveSpan`].
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum SpanState {
    Before,
    In,
    After,
}

/// The (cycle, output word, bit) of an injection: the port must be an output of the design
/// (the flip is applied to the model's outputs, in the output buffer's word range) and the
/// bit inside it.
pub fn check_injection(pm: &PortMap, i: &Injection) -> anyhow::Result<(u64, usize, usize)> {
    let Some(idx) = pm.index(&i.port) else {
        return Err(Error::flag(
            "--inject-flip",
            format!("the design has no port `{}`", i.port),
        )
        .into());
    };
    let p = &pm.ports()[idx];
    if p.dir != PortDir::Out {
        return Err(Error::flag(
            "--inject-flip",
            format!(
                "`{}` is an input; only the model's outputs can be flipped",
                i.port
            ),
        )
        .into());
    }
    if i.bit >= p.width {
        return Err(Error::flag(
            "--inject-flip",
            format!(
                "port {} has {} bits, bit {} does not exist",
                i.port, p.width, i.bit
            ),
        )
        .into());
    }
    Ok((i.cycle, pm.range(idx).start, i.bit))
}

/// A 1-bit signal: (it is an input, its handle).
type Signal = (bool, PortHandle);

/// One handshake: label, valid, ready (if any), completed transfers.
type Group = (String, Signal, Option<Signal>, u64);

/// Counts `valid && ready` per distinct handshake of a design.
struct Handshakes {
    groups: Vec<Group>,
}

impl Handshakes {
    fn new(pm: &PortMap) -> Self {
        let at = |name: &str| {
            pm.index(name)
                .map(|i| (pm.ports()[i].dir == PortDir::In, pm.handle(name)))
        };
        let mut groups: Vec<Group> = Vec::new();
        for p in pm.ports() {
            let Some(v) = &p.valid else { continue };
            let label = match &p.ready {
                Some(r) => format!("{v}/{r}"),
                None => v.clone(),
            };
            if groups.iter().any(|g| g.0 == label) {
                continue;
            }
            if let Some(vh) = at(v) {
                let rh = p.ready.as_deref().and_then(at);
                groups.push((label, vh, rh, 0));
            }
        }
        Handshakes { groups }
    }

    #[inline]
    fn count(&mut self, inp: &[u32], out: &[u32]) {
        for g in &mut self.groups {
            let get = |(is_in, h): (bool, PortHandle)| h.get(if is_in { inp } else { out }) != 0;
            if get(g.1) && g.2.is_none_or(get) {
                g.3 += 1;
            }
        }
    }

    fn totals(&self) -> Vec<(String, u64)> {
        self.groups.iter().map(|g| (g.0.clone(), g.3)).collect()
    }
}

/// Write the window's waveforms: the model's from the ring buffer, the RTL's by replaying the
/// whole run on a traceable instance and dumping only the window's cycles.
#[allow(clippy::too_many_arguments)]
fn write_window(
    model: &dyn CycleModel,
    fns: &'static TopFns,
    make_stim: &dyn Fn() -> Box<dyn Stimulus>,
    ring: &VecDeque<Record>,
    fail: u64,
    window: u64,
    dir: &Path,
    clock: WaveClock,
) -> anyhow::Result<Vec<PathBuf>> {
    std::fs::create_dir_all(dir).map_err(Error::path("creating", dir))?;
    let first = fail.saturating_sub(window.saturating_sub(1));
    let m = dir.join("model.vcd");
    let mut v = ModelVcd::create(&m, model, clock)?;
    for r in ring.iter().filter(|r| r.cycle >= first) {
        v.cycle(r.cycle, &r.inp, &r.model, &r.model_post, &r.trace_post)?;
    }
    v.finish()?;

    let r = dir.join("rtl.vcd");
    let mut rtl = Rtl::new(fns, true);
    let mut stim = make_stim();
    let pm = model.ports();
    let mut inp = vec![0u32; pm.in_words()];
    let mut out = vec![0u32; pm.out_words()];
    let mut prev = vec![0u32; pm.out_words()];
    for cycle in 0..=fail {
        if cycle == first {
            rtl.vcd_open(&r, clock)?;
        }
        stim.drive(cycle, &prev, &mut inp);
        rtl.cycle(&inp, &mut out);
        // The stimulus saw the model's outputs in the real run; they equal the RTL's up to
        // the failing cycle, so the replay drives the same inputs.
        // The ring holds consecutive cycles: index it directly.
        let ring_first = ring.front().map_or(u64::MAX, |r| r.cycle);
        match cycle
            .checked_sub(ring_first)
            .and_then(|i| ring.get(i as usize))
        {
            Some(rec) => prev.copy_from_slice(&rec.model),
            None => prev.copy_from_slice(&out),
        }
    }
    rtl.vcd_close();
    Ok(vec![r, m])
}

/// Cycles per second of the RTL alone, the model alone and both in lockstep, each over
/// `cycles` cycles of the same stimulus.
#[derive(Clone, Copy, Debug)]
pub struct Speeds {
    pub rtl: f64,
    pub model: f64,
    pub lockstep: f64,
}

/// Measure [`Speeds`] (a benchmark, not a test: it asserts nothing about time).
pub fn measure(
    make_model: &dyn Fn() -> Box<dyn CycleModel>,
    fns: &'static TopFns,
    make_stim: &dyn Fn() -> Box<dyn Stimulus>,
    cycles: u64,
) -> anyhow::Result<Speeds> {
    use std::time::Instant;
    let mut model = make_model();
    Rtl::check_ports(fns, model.ports())?;
    let pm = model.ports().clone();
    let (iw, ow) = (pm.in_words(), pm.out_words());
    let mut inp = vec![0u32; iw];
    let mut out = vec![0u32; ow];
    let mut out2 = vec![0u32; ow];

    let mut rtl = Rtl::new(fns, false);
    let mut stim = make_stim();
    let t = Instant::now();
    for c in 0..cycles {
        stim.drive(c, &out2, &mut inp);
        rtl.cycle(&inp, &mut out);
        std::mem::swap(&mut out, &mut out2);
    }
    let rtl_s = cycles as f64 / t.elapsed().as_secs_f64();
    drop(rtl);

    let mut stim = make_stim();
    let t = Instant::now();
    for c in 0..cycles {
        stim.drive(c, &out2, &mut inp);
        model.eval(&inp, &mut out);
        model.tick(&inp);
        std::mem::swap(&mut out, &mut out2);
    }
    let model_s = cycles as f64 / t.elapsed().as_secs_f64();

    let opts = Options {
        cycles,
        ..Options::default()
    };
    let mut model = make_model();
    let t = Instant::now();
    let o = run(model.as_mut(), fns, make_stim, &opts)?;
    let lock_s = o.cycles as f64 / t.elapsed().as_secs_f64();
    if let Some(m) = o.mismatch {
        anyhow::bail!("lockstep mismatch during the benchmark:\n{m}");
    }
    Ok(Speeds {
        rtl: rtl_s,
        model: model_s,
        lockstep: lock_s,
    })
}

/// One design in lockstep inside a loop its caller owns: a frame's units connected by a bus
/// (`crate::cosim::frame`), where no single [`Stimulus`] drives one design. The caller fills
/// [`Pair::inp`] each cycle; [`Pair::step`] runs the model and the RTL for the cycle with those
/// inputs, compares every output port and keeps the last cycles for the report; [`Pair::out`]
/// then holds the cycle's outputs (the model's, equal to the RTL's while the run passes).
pub struct Pair<M: CycleModel> {
    pub model: M,
    rtl: Rtl,
    pub inp: Vec<u32>,
    pub out: Vec<u32>,
    out_r: Vec<u32>,
    ring: VecDeque<Record>,
    hs: Handshakes,
    /// Full waveforms: the model's writer and its post-edge buffers.
    vcd: Option<(ModelVcd, Vec<u32>, Vec<u64>)>,
    vcd_error: Option<anyhow::Error>,
    /// Waveforms to open at the span's first cycle and close after its last.
    trace_at: Option<(std::ops::Range<u64>, [PathBuf; 2])>,
    clock: WaveClock,
}

impl<M: CycleModel> Pair<M> {
    /// `model` beside a new instance of `fns` (ports checked against each other).
    pub fn new(model: M, fns: &'static TopFns) -> anyhow::Result<Self> {
        Rtl::check_ports(fns, model.ports())?;
        let pm = model.ports();
        let (iw, ow) = (pm.in_words(), pm.out_words());
        let hs = Handshakes::new(pm);
        Ok(Pair {
            rtl: Rtl::new(fns, false),
            inp: vec![0; iw],
            out: vec![0; ow],
            out_r: vec![0; ow],
            ring: VecDeque::with_capacity(REPORT_RING as usize),
            hs,
            vcd: None,
            vcd_error: None,
            trace_at: None,
            clock: WaveClock::default(),
            model,
        })
    }

    /// As [`Pair::new`], with the waveforms of the cycles of `span` into `dir/rtl.vcd`
    /// (Verilator) and `dir/model.vcd` (the same names and hierarchy, times after `clock`);
    /// returns the two paths too. The files are created when the span's first cycle is stepped
    /// and closed after its last (or by [`Pair::finish`]).
    pub fn traced(
        model: M,
        fns: &'static TopFns,
        dir: &Path,
        span: std::ops::Range<u64>,
        clock: WaveClock,
    ) -> anyhow::Result<(Self, [PathBuf; 2])> {
        crate::harness::vcd::check_dir(dir)?;
        let mut p = Self::new(model, fns)?;
        p.rtl = Rtl::new(fns, true);
        let files = [dir.join("rtl.vcd"), dir.join("model.vcd")];
        p.trace_at = Some((span, files.clone()));
        p.clock = clock;
        Ok((p, files))
    }

    fn open_waves(&mut self, files: &[PathBuf; 2]) -> anyhow::Result<()> {
        self.rtl.vcd_open(&files[0], self.clock)?;
        let v = ModelVcd::create(&files[1], &self.model, self.clock)?;
        self.vcd = Some((v, vec![0; self.out.len()], Vec::new()));
        Ok(())
    }

    /// Close the waveforms (if any), flushing both files.
    pub fn finish(&mut self) -> anyhow::Result<()> {
        self.rtl.vcd_close();
        if let Some((v, _, _)) = self.vcd.take() {
            v.finish()?;
        }
        match self.vcd_error.take() {
            Some(e) => Err(e.context("the model's waveform stopped")),
            None => Ok(()),
        }
    }

    /// One cycle with [`Pair::inp`]; the mismatch report (its repro line from `opts`) if an
    /// output differs or an RTL assertion fired.
    pub fn step(&mut self, cycle: u64, opts: &Options) -> Option<Box<Mismatch>> {
        if let Some((span, files)) = &self.trace_at {
            if span.start == cycle {
                let files = files.clone();
                if let Err(e) = self.open_waves(&files) {
                    self.vcd_error = Some(e);
                }
            } else if span.end == cycle {
                self.trace_at = None;
                self.rtl.vcd_close();
                if let Some((v, _, _)) = self.vcd.take() {
                    if let Err(e) = v.finish() {
                        self.vcd_error = Some(e);
                    }
                }
            }
        }
        self.model.eval(&self.inp, &mut self.out);
        self.rtl.cycle(&self.inp, &mut self.out_r);
        self.model.tick(&self.inp);
        if let Some((v, post, trace)) = &mut self.vcd {
            self.model.eval(&self.inp, post);
            trace.clear();
            self.model.trace_values(trace);
            // A waveform that cannot be written is not a mismatch: the waves stop, and
            // `finish` reports why.
            if let Err(e) = v.cycle(cycle, &self.inp, &self.out, post, trace) {
                self.vcd = None;
                self.vcd_error = Some(e);
            }
        }
        let mut rec = if self.ring.len() as u64 == REPORT_RING {
            self.ring.pop_front().unwrap_or_else(Record::empty)
        } else {
            Record::empty()
        };
        rec.fill(cycle, &self.inp, &self.out, &self.out_r, None);
        self.ring.push_back(rec);
        let sva = self.rtl.got_error();
        if self.out != self.out_r || sva {
            return Some(Box::new(report::build(
                &self.model,
                &self.ring,
                cycle,
                sva,
                opts,
            )));
        }
        self.hs.count(&self.inp, &self.out);
        None
    }

    /// Completed handshakes per port group so far.
    pub fn transactions(&self) -> Vec<(String, u64)> {
        self.hs.totals()
    }
}
