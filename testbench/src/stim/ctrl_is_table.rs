//! Stimulus of `rtl/pm_ctrl_is_table.sv` (cycle model `pm_model::hw::ctrl_is_table`, test
//! `tests/ctrl_is_table.rs`): energy tables (random cells, or adversarial: all empty, one hot,
//! NaN / inf / negative / subnormal cells, cells at 65504, every cell equal), a few samples per
//! table at random and extreme uniforms (`0`, `2^24 - 1`), a new table offered while samples
//! are pending, a consumer with free / slow / stalled phases, and a scoreboard against
//! `controller::datapath::{HwTable, w_ic}`.

use super::common::{ReadyPattern, RESET_CYCLES};
use crate::harness::lockstep::Stimulus;
use pm_model::controller::datapath::{w_ic, CtrlConfig, HwTable};
use pm_model::hw::ctrl_is_table::IsTablePorts;
use pm_model::num::Fp16;
use pm_model::sim::{set_bits, PortMap};
use rand::{Rng, SeedableRng};
use rand_pcg::Pcg64;
use std::collections::VecDeque;

/// Configuration of [`IsTableStim`].
#[derive(Clone, Debug)]
pub struct IsTableStimCfg {
    pub seed: u64,
    pub tables: u64,
    pub samples_per_table: u32,
    pub adversarial: bool,
    pub cfg: CtrlConfig,
    pub drain: ReadyPattern,
}

impl IsTableStimCfg {
    pub fn new(seed: u64, tables: u64, cfg: CtrlConfig) -> Self {
        IsTableStimCfg {
            seed,
            tables,
            samples_per_table: 6,
            adversarial: false,
            cfg,
            drain: ReadyPattern::new(300, 2),
        }
    }
}

/// Tables and samples for `pm_ctrl_is_table`, with the check of its answers.
pub struct IsTableStim {
    c: IsTableStimCfg,
    cells: usize,
    rng: Pcg64,
    h: IsTablePorts,
    load: Option<Vec<Fp16>>,
    smp: Option<u32>,
    table: Option<HwTable>,
    samples_left: u32,
    drove: (bool, bool, bool),
    expect: VecDeque<(u8, u16)>,
    idle_cycles: u64,
    pub tables_sent: u64,
    pub samples_sent: u64,
    pub received: u64,
    pub wrong: Vec<String>,
}

impl IsTableStim {
    pub fn new(ports: &PortMap, cells: usize, c: IsTableStimCfg) -> Self {
        IsTableStim {
            rng: Pcg64::seed_from_u64(c.seed),
            h: IsTablePorts::bind(ports),
            cells,
            load: None,
            smp: None,
            table: None,
            samples_left: 0,
            drove: (false, false, false),
            expect: VecDeque::new(),
            idle_cycles: 0,
            tables_sent: 0,
            samples_sent: 0,
            received: 0,
            wrong: Vec::new(),
            c,
        }
    }

    fn cell(&mut self) -> Fp16 {
        let r = &mut self.rng;
        if !self.c.adversarial {
            return Fp16::from_bits(r.random_range(0..0x7c00));
        }
        Fp16::from_bits(match r.random_range(0..8) {
            0 => 0,
            1 => 0x7e00,
            2 => 0x7c00,
            3 => 0x8000 | r.random_range(0..0x7c00u16),
            4 => r.random_range(1..0x400),
            5 => 0x7bff,
            _ => r.random_range(0x3000..0x5000),
        })
    }

    fn table(&mut self) -> Vec<Fp16> {
        let n = self.cells;
        if !self.c.adversarial {
            return (0..n).map(|_| self.cell()).collect();
        }
        match self.rng.random_range(0..5) {
            0 => vec![Fp16::ZERO; n],
            1 => {
                let hot = self.rng.random_range(0..n);
                (0..n)
                    .map(|i| if i == hot { Fp16::ONE } else { Fp16::ZERO })
                    .collect()
            }
            2 => vec![Fp16::from_bits(self.rng.random_range(0..0x7c00)); n],
            _ => (0..n).map(|_| self.cell()).collect(),
        }
    }
}

impl Stimulus for IsTableStim {
    fn drive(&mut self, cycle: u64, prev_out: &[u32], inp: &mut [u32]) {
        let h = self.h.clone();
        h.rst_ni.set(inp, (cycle >= RESET_CYCLES) as u64);
        h.cfg_floor_i.set(inp, self.c.cfg.floor_q8.into());
        h.cfg_kw_i.set(inp, self.c.cfg.kw);
        self.idle_cycles += 1;
        if cycle > RESET_CYCLES {
            let (lv, sv, rr) = self.drove;
            if lv && h.load_ready_o.get(prev_out) == 1 {
                let cells = self.load.take().expect("a table was on offer");
                self.table = Some(HwTable::new(&cells, self.c.cfg.floor_q8));
                self.samples_left = self.c.samples_per_table;
                self.tables_sent += 1;
                self.idle_cycles = 0;
            } else if sv && h.smp_ready_o.get(prev_out) == 1 {
                let u = self.smp.take().expect("a sample was on offer");
                let t = self.table.as_ref().expect("a table was loaded");
                let c = t.pick(u);
                self.expect
                    .push_back((c as u8, w_ic(Some((t, c)), &self.c.cfg).to_bits()));
                self.samples_sent += 1;
                self.idle_cycles = 0;
            }
            if rr && h.res_valid_o.get(prev_out) == 1 {
                let got = (h.cell_o.get(prev_out) as u8, h.w_ic_o.get(prev_out) as u16);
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
        if cycle >= RESET_CYCLES && self.load.is_none() && self.smp.is_none() {
            if self.samples_left > 0 {
                self.samples_left -= 1;
                let u = match self.rng.random_range(0..8) {
                    0 => 0,
                    1 => (1 << 24) - 1,
                    _ => self.rng.random_range(0..1 << 24),
                };
                self.smp = Some(u);
                // Now and then a new table is offered beside the sample (the load wins).
                if self.c.adversarial
                    && self.tables_sent < self.c.tables
                    && self.rng.random_range(0..16) == 0
                {
                    let t = self.table();
                    self.load = Some(t);
                }
            } else if self.tables_sent < self.c.tables {
                let t = self.table();
                self.load = Some(t);
            }
        }
        let on = cycle >= RESET_CYCLES;
        h.load_valid_i.set(inp, (on && self.load.is_some()) as u64);
        if let Some(t) = &self.load {
            let w = h.cells_i.words_mut(inp);
            for (k, c) in t.iter().enumerate() {
                set_bits(w, 16 * k, 16, c.to_bits().into());
            }
        }
        h.smp_valid_i.set(inp, (on && self.smp.is_some()) as u64);
        if let Some(u) = self.smp {
            h.u_i.set(inp, u.into());
        }
        let ready = on && self.c.drain.next(&mut self.rng);
        h.res_ready_i.set(inp, ready as u64);
        self.drove = (on && self.load.is_some(), on && self.smp.is_some(), ready);
    }

    fn finished(&self) -> Option<String> {
        if self.tables_sent == self.c.tables
            && self.samples_left == 0
            && self.smp.is_none()
            && self.received == self.samples_sent
        {
            return Some(format!(
                "{} tables, {} samples answered",
                self.tables_sent, self.received
            ));
        }
        (self.idle_cycles > 20 * self.c.drain.max_stall + 10_000).then(|| {
            format!(
                "watchdog: no handshake for {} cycles ({} of {} samples answered)",
                self.idle_cycles, self.received, self.samples_sent
            )
        })
    }
}
