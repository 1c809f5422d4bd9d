//! What the two recording-driven co-simulations (`pmsim cosim gatherer`, `pmsim cosim
//! controller`) are both given: the scene and its recording, the run's seed and watchdog, the
//! waveforms and a checker-proving injection. Not a seed concept; partners: `cosim/gatherer.rs`,
//! `cosim/controller.rs`, `src/cli/cosim.rs` (the flags), `harness/repro.rs` (the repro line).

use crate::harness::lockstep::{Injection, Options};
use crate::harness::repro::CommandLine;
use crate::harness::vcd::WaveArgs;
use std::path::{Path, PathBuf};

/// The flags `cosim gatherer` and `cosim controller` share.
#[derive(Clone, Debug)]
pub struct Recorded {
    pub scene: PathBuf,
    /// `[run]` overrides for the render that records the streams (`--set KEY=VALUE`).
    pub set: Vec<String>,
    /// An existing recording (`--streams DIR`) instead of a fresh render.
    pub streams: Option<PathBuf>,
    /// Image size of the render that records the streams (`None`: the command's default).
    pub size: Option<String>,
    /// Only the first N tiles.
    pub tiles: Option<usize>,
    pub seed: u64,
    pub waves: WaveArgs,
    /// Cycles without progress before the watchdog stops the run.
    pub watchdog: u64,
    /// A bit of the model's outputs flipped (`--inject-flip`), to prove the checker.
    pub inject: Option<Injection>,
}

/// The watchdog's default (`--watchdog`), left out of repro lines.
pub const WATCHDOG: u64 = 50_000;

impl Recorded {
    /// The repro line of `pmsim cosim UNIT` up to its own flags (`unit_flags`), then the waves.
    pub fn command_line(
        &self,
        unit: &str,
        unit_flags: impl FnOnce(CommandLine) -> CommandLine,
    ) -> CommandLine {
        let c = CommandLine::pmsim(&["cosim", unit])
            .path(&self.scene)
            .opt_some("--streams", self.streams.as_ref().map(|d| d.display()))
            .opt_some("--size", self.size.as_deref())
            .opts("--set", &self.set)
            .opt_some("--tiles", self.tiles)
            .opt("--seed", self.seed)
            .opt_ne("--watchdog", self.watchdog, WATCHDOG)
            .opt_some("--inject-flip", self.inject.as_ref());
        self.waves.repro(unit_flags(c))
    }

    /// The harness's options for `pmsim cosim UNIT`: the waveforms (by default the window
    /// before a mismatch, into `out/cosim/UNIT/waves`), the injection, the clock and the repro
    /// line. A folder the user named is checked now; the default one is made when a mismatch
    /// needs it (a refused run leaves nothing behind).
    pub fn options(&self, unit: &str, repro: &CommandLine) -> anyhow::Result<Options> {
        let vcd = self
            .waves
            .mode(&Path::new("out/cosim").join(unit).join("waves"))?;
        if let Some(d) = &self.waves.dir {
            crate::harness::vcd::check_dir(d)?;
        }
        Ok(Options {
            vcd,
            inject: self.inject.clone(),
            repro: repro.to_string(),
            clock: self.waves.clock()?,
            fst: self.waves.fst,
            ..Options::default()
        })
    }
}
