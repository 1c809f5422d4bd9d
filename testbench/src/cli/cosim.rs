//! `pmsim cosim`: a unit's RTL and cycle model in lockstep on a render's recorded packet
//! streams; `gatherer` is the photon gatherer top (`rtl/pm_photon_gatherer.sv`, or
//! `rtl/pm_photon_gatherer_double.sv` with `--double`), run by `pm_testbench::cosim::gatherer`;
//! `controller` is the controller top (`rtl/pm_controller.sv`, stage 3: irradiance caching and
//! importance sampling on or off), run by `pm_testbench::cosim::controller`.

use anyhow::Result;
#[cfg(pm_rtl)]
use pm_model::hw::controller::ControllerMutation;
#[cfg(pm_rtl)]
use pm_testbench::cosim::controller::parse_mutation;
#[cfg(pm_rtl)]
use pm_testbench::cosim::controller::{cosim_controller, CosimArgs as CtrlArgs};
#[cfg(pm_rtl)]
use pm_testbench::cosim::frame::{cosim_frame, FrameArgs};
#[cfg(pm_rtl)]
use pm_testbench::cosim::gatherer::{cosim_gatherer, CosimArgs};
#[cfg(pm_rtl)]
use pm_testbench::harness::lockstep::{parse_span, Injection};
#[cfg(pm_rtl)]
use pm_testbench::harness::vcd::WaveArgs;
use std::path::PathBuf;
use std::process::ExitCode;

/// What `pmsim cosim` runs.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum Unit {
    Gatherer,
    Controller,
    /// A whole frame through the controller and gatherer RTL (docs/frame.md).
    Frame,
}

/// Co-simulate a unit's RTL and model in lockstep on a render's recorded packet streams.
/// `gatherer`: the photon gatherer top on `rc_to_pg` and `ctrl_to_pg`, a tile end after each
/// tile; prints per-tile cycles, hit rate, bytes per gather, queue occupancy, a summary,
/// and the reordering-vs-one-FIFO figures. `controller`: the controller top on `rc_to_ctrl`
/// with the recorded `pg_to_ctrl` results as answers (out of order, seeded delays), every
/// output checked against the model, the recording and the golden image; default size 32x32;
/// irradiance caching and importance sampling as the scene sets them (stage 3; full tiles and
/// one pixel sample only). `frame`: the golden render first (recorded into OUT/golden), then
/// every tile through `pm_controller` and `pm_photon_gatherer`, each in lockstep with its
/// model, with a behavioural ray caster and DRAM between them; writes OUT/image.exr, image.png
/// and stats.json, and ends with `frame WxH: T tiles, C cycles, M mismatches, image identical:
/// yes|no`; default size 32x32.
#[derive(clap::Args)]
pub struct Args {
    #[arg(value_enum)]
    pub unit: Unit,
    /// The scene to render (with --record) for its streams.
    pub scene: PathBuf,
    /// Use an existing recording instead of rendering (checked against docs/streams.md; the
    /// scene argument, --set and --size then do not apply and --set/--size are refused).
    #[arg(long, value_name = "DIR")]
    pub streams: Option<PathBuf>,
    /// Image size of the render (16x16 is one tile: a few minutes per queue configuration
    /// with the scene's N_FG, about 1 minute with `--set final_gather_rays=16`); default 16x16.
    #[arg(long, value_name = "WxH")]
    pub size: Option<String>,
    /// Override a [run] key of the render that records the streams (repeatable).
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub set: Vec<String>,
    /// Only the first N tiles.
    #[arg(long)]
    pub tiles: Option<usize>,
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// The waveform folder (DIR/rtl.vcd and DIR/model.vcd; frame: DIR/group-K/<unit>/). The
    /// 2000 cycles before a mismatch are always written, by default into out/cosim/<unit>/waves
    /// (frame: OUT/waves). With --wave-cycles or --wave-tiles, those cycles are written whether
    /// the run passes or not (and a mismatch's window into DIR/mismatch/); frame: --vcd alone
    /// traces every cycle of the --group-only group.
    #[arg(long, value_name = "DIR")]
    pub vcd: Option<PathBuf>,
    /// As --vcd, the files as FST (DIR/rtl.fst, DIR/model.fst): smaller, and opened faster by
    /// GTKWave and Surfer.
    #[arg(long, value_name = "DIR", conflicts_with = "vcd")]
    pub fst: Option<PathBuf>,
    /// Waveforms of cycles A..B (half-open) of the run (frame: of the --group-only group).
    #[arg(long, value_name = "A..B")]
    pub wave_cycles: Option<String>,
    /// Waveforms of the cycles in which tiles A..B (half-open) are driven (frame: the groups
    /// holding them, whole).
    #[arg(long, value_name = "A..B")]
    pub wave_tiles: Option<String>,
    /// Flip one bit of a model output to prove the checker: CYCLE:PORT:BIT (gatherer,
    /// controller).
    #[arg(long, value_name = "CYCLE:PORT:BIT")]
    pub inject_flip: Option<String>,
    /// A deliberate fault in the controller's cycle model, to prove the checker (controller,
    /// frame): wacc-bit, hash-dim, cell-pick, drop-link, link-weight-bit.
    #[arg(long, value_name = "FAULT")]
    pub mutate_controller: Option<String>,
    /// Cycles without progress before the watchdog stops the run.
    #[arg(long, default_value_t = 50_000)]
    pub watchdog: u64,
    /// Skip the second run with one FIFO instead of the hashed queues.
    #[arg(long)]
    pub no_fifo_compare: bool,
    /// Use the processor test double (pm_pg_proc_double) instead of pm_pg_processor.
    #[arg(long)]
    pub double: bool,
    /// At most N final gathers and N controller requests per tile.
    #[arg(long, value_name = "N")]
    pub max_requests: Option<usize>,
    /// frame: output folder (image, stats.json, the golden render's recording).
    #[arg(long, value_name = "DIR", default_value = "out/cosim/frame")]
    pub out: PathBuf,
    /// frame: threads, each running groups of tiles on its own Verilated models (default: the
    /// cores available). The bits and every cycle count are the same for any N.
    #[arg(long, value_name = "N")]
    pub jobs: Option<usize>,
    /// frame: tiles per group (even); each group runs from reset (default: 2, or for a frame of
    /// more than 32 tiles the smallest even N that makes at most 16 groups).
    #[arg(long, value_name = "N")]
    pub group: Option<u32>,
    /// frame: run only group K (what a failing group's repro line names).
    #[arg(long, value_name = "K")]
    pub group_only: Option<usize>,
    /// frame: run every N-th group from group I (`I/N`, 0 <= I < N): a partial frame in --out
    /// for `pmsim merge` (a Slurm array runs one shard per task: scripts/slurm/).
    #[arg(long, value_name = "I/N")]
    pub shard: Option<String>,
    /// The clock, MHz: the frame time (frame) and the waveforms' times (a cycle is one period,
    /// timescale 1 ps).
    #[arg(long, value_name = "F", default_value_t = 200.0)]
    pub clock_mhz: f64,
}

#[cfg(pm_rtl)]
impl Args {
    fn waves(&self) -> Result<WaveArgs> {
        let span = |flag, s: &Option<String>| s.as_deref().map(|s| parse_span(flag, s)).transpose();
        Ok(WaveArgs {
            dir: self.vcd.clone().or_else(|| self.fst.clone()),
            cycles: span("--wave-cycles", &self.wave_cycles)?,
            tiles: span("--wave-tiles", &self.wave_tiles)?,
            clock_mhz: self.clock_mhz,
            fst: self.fst.is_some(),
        })
    }

    /// The flags `cosim gatherer` and `cosim controller` share.
    fn recorded(&self) -> Result<pm_testbench::cosim::recorded::Recorded> {
        Ok(pm_testbench::cosim::recorded::Recorded {
            scene: self.scene.clone(),
            set: self.set.clone(),
            streams: self.streams.clone(),
            size: self.size.clone(),
            tiles: self.tiles,
            seed: self.seed,
            waves: self.waves()?,
            watchdog: self.watchdog,
            inject: self.inject()?,
        })
    }

    fn mutation(&self) -> Result<Option<ControllerMutation>> {
        Ok(self
            .mutate_controller
            .as_deref()
            .map(parse_mutation)
            .transpose()?)
    }

    fn inject(&self) -> Result<Option<Injection>> {
        Ok(self
            .inject_flip
            .as_deref()
            .map(Injection::parse)
            .transpose()?)
    }
}

#[cfg(not(pm_rtl))]
pub fn run(_: &Args) -> Result<ExitCode> {
    Err(super::needs_verilator("cosim"))
}

#[cfg(pm_rtl)]
pub fn run(a: &Args) -> Result<ExitCode> {
    match a.unit {
        Unit::Controller => {
            if a.double || a.no_fifo_compare || a.max_requests.is_some() {
                return Err(pm_testbench::error::Error::flag(
                    "--double/--no-fifo-compare/--max-requests",
                    "apply to `cosim gatherer` only",
                )
                .into());
            }
            cosim_controller(&CtrlArgs {
                rec: a.recorded()?,
                mutation: a.mutation()?,
            })
        }
        Unit::Frame => {
            if a.double || a.no_fifo_compare || a.max_requests.is_some() || a.streams.is_some() {
                return Err(pm_testbench::error::Error::flag(
                    "--double/--no-fifo-compare/--max-requests/--streams",
                    "do not apply to `cosim frame` (it renders its own streams)",
                )
                .into());
            }
            if a.inject_flip.is_some() {
                return Err(pm_testbench::error::Error::flag(
                    "--inject-flip",
                    "not in `cosim frame` (two units): --mutate-controller FAULT proves its \
                     checker",
                )
                .into());
            }
            if a.tiles.is_some() {
                return Err(pm_testbench::error::Error::flag(
                    "--tiles",
                    "not in `cosim frame`: --group-only K runs one group, --shard I/N a part",
                )
                .into());
            }
            cosim_frame(&FrameArgs {
                scene: a.scene.clone(),
                set: a.set.clone(),
                size: a.size.clone(),
                out: a.out.clone(),
                jobs: a.jobs,
                group: a.group,
                seed: a.seed,
                waves: a.waves()?,
                watchdog: a.watchdog,
                group_only: a.group_only,
                shard: a
                    .shard
                    .as_deref()
                    .map(pm_testbench::cosim::frame::parse_shard)
                    .transpose()?,
                ctrl_mutation: a.mutation()?,
            })
        }
        Unit::Gatherer if a.mutate_controller.is_some() => Err(pm_testbench::error::Error::flag(
            "--mutate-controller",
            "applies to `cosim controller` and `cosim frame`",
        )
        .into()),
        Unit::Gatherer => cosim_gatherer(&CosimArgs {
            rec: a.recorded()?,
            compare_fifo: !a.no_fifo_compare,
            double: a.double,
            max_requests: a.max_requests,
        }),
    }
}

#[cfg(all(test, pm_rtl))]
mod tests {
    /// The flag's default is the one the repro lines leave out.
    #[test]
    fn the_watchdog_default_is_the_libraries() {
        use clap::Parser;
        #[derive(clap::Parser)]
        struct Cmd {
            #[command(flatten)]
            a: super::Args,
        }
        let c = Cmd::parse_from(["cosim", "gatherer", "scene.toml"]);
        assert_eq!(c.a.watchdog, pm_testbench::cosim::recorded::WATCHDOG);
    }
}
