//! Stimulus of `rtl/pm_ctrl_fg_dir.sv` (cycle model `pm_model::hw::ctrl_fg_dir`, test
//! `tests/ctrl_fg_dir.rs`): direction jobs (random, or adversarial: normals at the poles and on
//! the axes, samples at `u = 0`, `u = 1 - 2^-24`, `v` on sine-ROM entries and quadrant
//! boundaries), a consumer with free / slow / stalled phases, and a scoreboard that checks
//! every result against `controller::datapath::fg_direction`.

use super::common::{ReadyPattern, RESET_CYCLES};
use crate::harness::lockstep::Stimulus;
use pm_model::controller::datapath::fg_direction;
use pm_model::hw::ctrl_fg_dir::FgDirPorts;
use pm_model::num::QDir;
use pm_model::sim::PortMap;
use rand::{Rng, SeedableRng};
use rand_pcg::Pcg64;
use std::collections::VecDeque;

/// Configuration of [`FgDirStim`].
#[derive(Clone, Debug)]
pub struct FgDirStimCfg {
    pub seed: u64,
    /// Jobs to send.
    pub jobs: u64,
    /// Per-cycle chance (in 1/256) of offering a job when none is on offer.
    pub rate: u32,
    pub adversarial: bool,
    pub drain: ReadyPattern,
}

impl FgDirStimCfg {
    pub fn new(seed: u64, jobs: u64) -> Self {
        FgDirStimCfg {
            seed,
            jobs,
            rate: 128,
            adversarial: false,
            drain: ReadyPattern::new(500, 2),
        }
    }
}

/// Jobs for `pm_ctrl_fg_dir` and the check of its results.
pub struct FgDirStim {
    cfg: FgDirStimCfg,
    rng: Pcg64,
    h: FgDirPorts,
    held: Option<(QDir, u32, u32)>,
    drove_valid: bool,
    drove_ready: bool,
    expect: VecDeque<QDir>,
    idle_cycles: u64,
    pub sent: u64,
    pub received: u64,
    /// Results that differ from the datapath's definition (the first few are kept).
    pub wrong: Vec<String>,
}

impl FgDirStim {
    pub fn new(ports: &PortMap, cfg: FgDirStimCfg) -> Self {
        FgDirStim {
            rng: Pcg64::seed_from_u64(cfg.seed),
            h: FgDirPorts::bind(ports),
            held: None,
            drove_valid: false,
            drove_ready: false,
            expect: VecDeque::new(),
            idle_cycles: 0,
            sent: 0,
            received: 0,
            wrong: Vec::new(),
            cfg,
        }
    }

    fn job(&mut self) -> (QDir, u32, u32) {
        let r = &mut self.rng;
        if !self.cfg.adversarial || r.random_range(0..4) == 0 {
            return (
                QDir {
                    theta: r.random(),
                    phi: r.random(),
                },
                r.random_range(0..1 << 24),
                r.random_range(0..1 << 24),
            );
        }
        let edges16 = [
            0u16, 1, 15, 16, 0x4000, 0x7fff, 0x8000, 0xc000, 0xfff0, 0xffff,
        ];
        let n = QDir {
            theta: edges16[r.random_range(0..edges16.len())],
            phi: edges16[r.random_range(0..edges16.len())],
        };
        let edge24 = |r: &mut Pcg64| -> u32 {
            match r.random_range(0..6) {
                0 => 0,
                1 => (1 << 24) - 1,
                2 => r.random_range(0..8192) << 11,
                // Either side of a quadrant boundary (0 - 1 wraps to the top of the range).
                3 => {
                    ((r.random_range(0..4u32) << 22) + r.random_range(0..3u32)).wrapping_sub(1)
                        & 0xff_ffff
                }
                4 => r.random_range(0..16),
                _ => (1 << 24) - 1 - r.random_range(0..16),
            }
        };
        let u = edge24(r);
        let v = edge24(r) & 0xff_ffff;
        (n, u, v)
    }
}

impl Stimulus for FgDirStim {
    fn drive(&mut self, cycle: u64, prev_out: &[u32], inp: &mut [u32]) {
        let h = self.h.clone();
        h.rst_ni.set(inp, (cycle >= RESET_CYCLES) as u64);
        self.idle_cycles += 1;
        if cycle > RESET_CYCLES {
            if self.drove_valid && h.in_ready_o.get(prev_out) == 1 {
                let (n, u, v) = self.held.take().expect("a job was on offer");
                self.expect.push_back(fg_direction(n, u, v));
                self.sent += 1;
                self.idle_cycles = 0;
            }
            if self.drove_ready && h.out_valid_o.get(prev_out) == 1 {
                let got = QDir {
                    theta: h.theta_o.get(prev_out) as u16,
                    phi: h.phi_o.get(prev_out) as u16,
                };
                match self.expect.pop_front() {
                    Some(want) if want == got => {}
                    want => {
                        if self.wrong.len() < 8 {
                            self.wrong
                                .push(format!("cycle {cycle}: got {got:?}, expected {want:?}"));
                        }
                    }
                }
                self.received += 1;
                self.idle_cycles = 0;
            }
        }
        if cycle >= RESET_CYCLES
            && self.held.is_none()
            && self.sent < self.cfg.jobs
            && self.rng.random_range(0..256) < self.cfg.rate
        {
            self.held = Some(self.job());
        }
        self.drove_valid = cycle >= RESET_CYCLES && self.held.is_some();
        h.in_valid_i.set(inp, self.drove_valid as u64);
        if let Some((n, u, v)) = self.held {
            h.n_theta_i.set(inp, n.theta.into());
            h.n_phi_i.set(inp, n.phi.into());
            h.u_i.set(inp, u.into());
            h.v_i.set(inp, v.into());
        }
        self.drove_ready = cycle >= RESET_CYCLES && self.cfg.drain.next(&mut self.rng);
        h.out_ready_i.set(inp, self.drove_ready as u64);
    }

    fn finished(&self) -> Option<String> {
        if self.received == self.cfg.jobs {
            return Some(format!("all {} directions received", self.received));
        }
        // The consumer's stall phases may follow one another: a generous multiple of the
        // longest one.
        (self.idle_cycles > 20 * self.cfg.drain.max_stall + 10_000).then(|| {
            format!(
                "watchdog: no handshake for {} cycles ({} of {} directions received)",
                self.idle_cycles, self.received, self.cfg.jobs
            )
        })
    }
}
