//! The model's waveform, written with the `vcd` crate in the same hierarchy and with the same
//! signal names as Verilator's trace of the RTL (`TOP.<port>` and `TOP.<top>.<port>`, internal
//! signals below `TOP.<top>`), and the same times ([`WaveClock`]: one clock period per cycle in
//! picoseconds, the rising edge at half a period), so the two files can be opened side by side in
//! GTKWave or Surfer and read in the run's own time (200 MHz: 5 ns per cycle).

use pm_model::sim::{CycleModel, PortDir};
use std::fs::File;
use std::io::BufWriter;
use std::path::Path;
use vcd::{IdCode, ReferenceIndex, TimescaleUnit, Value, VarType};

/// Verilator's way of naming a vector: `name [msb:0]`; scalars have no index.
fn index(width: usize) -> Option<ReferenceIndex> {
    (width > 1).then(|| ReferenceIndex::Range(width as i32 - 1, 0))
}

/// The clock a waveform's times follow: both files have timescale 1 ps; cycle `c` starts at
/// `c * period` with the clock low, and its rising edge is at `c * period + period / 2`. The
/// period is `1e6 / MHz` picoseconds rounded to an even number (an integer edge time).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct WaveClock {
    period_ps: u64,
}

impl WaveClock {
    /// The clock of every co-simulation unless `--clock-mhz` says otherwise (docs/frame.md).
    pub const DEFAULT_MHZ: f64 = 200.0;

    /// The clock of `mhz` (`--clock-mhz`): from 1 kHz up to 500 GHz, where the period is
    /// still at least 2 ps.
    pub fn from_mhz(mhz: f64) -> Result<Self, crate::error::Error> {
        if !(mhz.is_finite() && (0.001..=500_000.0).contains(&mhz)) {
            return Err(crate::error::Error::flag(
                "--clock-mhz",
                format!("{mhz}: give a clock between 0.001 and 500000 MHz"),
            ));
        }
        let half = (1e6 / mhz / 2.0).round().max(1.0) as u64;
        Ok(WaveClock {
            period_ps: 2 * half,
        })
    }

    pub fn period_ps(self) -> u64 {
        self.period_ps
    }

    /// Time of cycle `c` with the clock low (inputs applied, outputs sampled).
    pub fn low(self, c: u64) -> u64 {
        c * self.period_ps
    }

    /// Time of cycle `c`'s rising edge.
    pub fn high(self, c: u64) -> u64 {
        c * self.period_ps + self.period_ps / 2
    }
}

impl Default for WaveClock {
    fn default() -> Self {
        WaveClock { period_ps: 5000 }
    }
}

/// Check at the start of a run that waveforms can be written into `dir`: create it and a
/// probe file in it, so a mismatch found later does not fail on the folder.
pub fn check_dir(dir: &Path) -> anyhow::Result<()> {
    Ok(crate::error::writable_dir(
        dir,
        "writing in the waveform folder",
    )?)
}

pub struct ModelVcd {
    path: std::path::PathBuf,
    clock: WaveClock,
    w: vcd::Writer<BufWriter<File>>,
    clk: IdCode,
    /// (id, buffer is input?, word offset, width) per port.
    ports: Vec<(IdCode, bool, usize, usize)>,
    internals: Vec<(IdCode, usize)>,
    last: Vec<Option<Vec<Value>>>,
}

fn bits(words: &[u32], width: usize) -> Vec<Value> {
    (0..width)
        .rev()
        .map(|b| {
            if words[b / 32] >> (b % 32) & 1 == 1 {
                Value::V1
            } else {
                Value::V0
            }
        })
        .collect()
}

impl ModelVcd {
    pub fn create(path: &Path, model: &dyn CycleModel, clock: WaveClock) -> anyhow::Result<Self> {
        use anyhow::Context;
        Self::create_in(path, model, clock).with_context(|| format!("writing {}", path.display()))
    }

    fn create_in(path: &Path, model: &dyn CycleModel, clock: WaveClock) -> anyhow::Result<Self> {
        // The caller's context names the path.
        let f = File::create(path)?;
        let mut w = vcd::Writer::new(BufWriter::new(f));
        w.timescale(1, TimescaleUnit::PS)?;
        w.add_module("TOP")?;
        let clk = w.add_wire(1, "clk_i")?;
        let pm = model.ports();
        let mut ports = Vec::new();
        for (i, p) in pm.ports().iter().enumerate() {
            let id = w.add_var(VarType::Wire, p.width as u32, &p.name, index(p.width))?;
            ports.push((id, p.dir == PortDir::In, pm.range(i).start, p.width));
        }
        w.add_module(model.top())?;
        w.var_def(VarType::Wire, 1, clk, "clk_i", None)?;
        for (p, (id, ..)) in pm.ports().iter().zip(&ports) {
            w.var_def(VarType::Wire, p.width as u32, *id, &p.name, index(p.width))?;
        }
        // Internal signals, nested by their dotted path (u_fifo.count_q).
        let mut internals = Vec::new();
        for s in model.trace_signals() {
            let parts: Vec<&str> = s.path.split('.').collect();
            let (leaf, scopes) = parts.split_last().unwrap_or((&"", &[]));
            for sc in scopes {
                w.add_module(sc)?;
            }
            internals.push((
                w.add_var(VarType::Wire, s.width as u32, leaf, index(s.width))?,
                s.width,
            ));
            for _ in scopes {
                w.upscope()?;
            }
        }
        w.upscope()?;
        w.upscope()?;
        w.enddefinitions()?;
        let n = ports.len() + internals.len();
        Ok(ModelVcd {
            path: path.to_path_buf(),
            clock,
            w,
            clk,
            ports,
            internals,
            last: vec![None; n],
        })
    }

    fn change(&mut self, slot: usize, id: IdCode, v: Vec<Value>) -> std::io::Result<()> {
        if self.last[slot].as_ref() == Some(&v) {
            return Ok(());
        }
        if v.len() == 1 {
            self.w.change_scalar(id, v[0])?;
        } else {
            self.w.change_vector(id, v.iter().copied())?;
        }
        self.last[slot] = Some(v);
        Ok(())
    }

    /// Record one cycle: inputs and outputs with the clock low at `clock.low(cycle)`, the clock
    /// high and the post-edge outputs and internals at `clock.high(cycle)`.
    pub fn cycle(
        &mut self,
        cycle: u64,
        inp: &[u32],
        out_pre: &[u32],
        out_post: &[u32],
        internals_post: &[u64],
    ) -> anyhow::Result<()> {
        use anyhow::Context;
        self.cycle_in(cycle, inp, out_pre, out_post, internals_post)
            .with_context(|| format!("writing {}", self.path.display()))
    }

    fn cycle_in(
        &mut self,
        cycle: u64,
        inp: &[u32],
        out_pre: &[u32],
        out_post: &[u32],
        internals_post: &[u64],
    ) -> anyhow::Result<()> {
        self.w.timestamp(self.clock.low(cycle))?;
        self.w.change_scalar(self.clk, Value::V0)?;
        for i in 0..self.ports.len() {
            let (id, is_in, off, width) = self.ports[i];
            let buf = if is_in { inp } else { out_pre };
            self.change(i, id, bits(&buf[off..], width))?;
        }
        self.w.timestamp(self.clock.high(cycle))?;
        self.w.change_scalar(self.clk, Value::V1)?;
        for i in 0..self.ports.len() {
            let (id, is_in, off, width) = self.ports[i];
            if !is_in && !out_post.is_empty() {
                self.change(i, id, bits(&out_post[off..], width))?;
            }
        }
        let np = self.ports.len();
        for (k, v) in internals_post.iter().enumerate() {
            let Some(&(id, width)) = self.internals.get(k) else {
                break;
            };
            let words = [*v as u32, (*v >> 32) as u32];
            self.change(np + k, id, bits(&words, width))?;
        }
        Ok(())
    }

    pub fn finish(mut self) -> anyhow::Result<()> {
        let p = self.path.clone();
        self.w
            .flush()
            .map_err(crate::error::Error::path("writing", p))?;
        Ok(())
    }
}

/// The waveforms a co-simulation is asked for (`--vcd DIR` or `--fst DIR`, `--wave-cycles A..B`,
/// `--wave-tiles A..B`, `--clock-mhz F`; the same flags on every `pmsim cosim` command). The
/// window of [`WAVE_WINDOW`] cycles before a mismatch is always written (into `dir`, or the
/// command's default folder, or with a span `dir/mismatch/`); a span is written whether the run
/// passes or not.
#[derive(Clone, Debug, PartialEq)]
pub struct WaveArgs {
    pub dir: Option<std::path::PathBuf>,
    pub cycles: Option<std::ops::Range<u64>>,
    pub tiles: Option<std::ops::Range<u64>>,
    pub clock_mhz: f64,
    /// FST instead of VCD (`--fst DIR` for `--vcd DIR`; `harness/fst.rs`).
    pub fst: bool,
}

/// Cycles of waveforms written before a mismatch.
pub const WAVE_WINDOW: u64 = 2000;

impl Default for WaveArgs {
    fn default() -> Self {
        WaveArgs {
            dir: None,
            cycles: None,
            tiles: None,
            clock_mhz: WaveClock::DEFAULT_MHZ,
            fst: false,
        }
    }
}

impl WaveArgs {
    pub fn clock(&self) -> Result<WaveClock, crate::error::Error> {
        WaveClock::from_mhz(self.clock_mhz)
    }

    /// The span asked for, if any (both kinds at once are refused).
    pub fn span(&self) -> Result<Option<crate::harness::lockstep::WaveSpan>, crate::error::Error> {
        use crate::harness::lockstep::WaveSpan;
        match (&self.cycles, &self.tiles) {
            (Some(_), Some(_)) => Err(crate::error::Error::flag(
                "--wave-cycles/--wave-tiles",
                "give a cycle range or a tile range, not both",
            )),
            (Some(c), None) => Ok(Some(WaveSpan::Cycles(c.clone()))),
            (None, Some(t)) => Ok(Some(WaveSpan::Tiles(t.clone()))),
            (None, None) => Ok(None),
        }
    }

    /// The harness's mode: the span if one is asked for, else the window before a mismatch;
    /// in `dir`, else `default_dir`.
    pub fn mode(
        &self,
        default_dir: &Path,
    ) -> Result<crate::harness::lockstep::VcdMode, crate::error::Error> {
        use crate::harness::lockstep::VcdMode;
        let dir = self
            .dir
            .clone()
            .unwrap_or_else(|| default_dir.to_path_buf());
        Ok(match self.span()? {
            Some(span) => VcdMode::Span {
                dir,
                span,
                window: WAVE_WINDOW,
            },
            None => VcdMode::Window(dir, WAVE_WINDOW),
        })
    }

    /// The flags of a repro line.
    pub fn repro(
        &self,
        c: crate::harness::repro::CommandLine,
    ) -> crate::harness::repro::CommandLine {
        let range = |r: &std::ops::Range<u64>| format!("{}..{}", r.start, r.end);
        let folder = if self.fst { "--fst" } else { "--vcd" };
        c.opt_some(folder, self.dir.as_ref().map(|d| d.display()))
            .opt_some("--wave-cycles", self.cycles.as_ref().map(range))
            .opt_some("--wave-tiles", self.tiles.as_ref().map(range))
            .opt_ne("--clock-mhz", self.clock_mhz, WaveClock::DEFAULT_MHZ)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_clock_period_follows_the_frequency() {
        assert_eq!(WaveClock::default().period_ps(), 5000);
        assert_eq!(WaveClock::from_mhz(200.0).unwrap(), WaveClock::default());
        let c = WaveClock::from_mhz(1000.0).unwrap();
        assert_eq!((c.low(3), c.high(3)), (3000, 3500));
        // 300 MHz: 3333.3 ps, rounded to an even 3334 so the edge is an integer.
        assert_eq!(WaveClock::from_mhz(300.0).unwrap().period_ps(), 3334);
        for bad in [0.0, -5.0, f64::NAN, f64::INFINITY, 1e9] {
            let e = WaveClock::from_mhz(bad).unwrap_err().to_string();
            assert!(e.contains("--clock-mhz"), "{e}");
        }
    }
}
