//! Cycle model of `rtl/pm_ctrl_is_table.sv`, the controller's combined importance-sampling
//! table (seed section 7.3.3, "the energy table is prepared into a combined p.d.f. table
//! suitable for generating final gather ray directions"): it loads one IS/Ravg answer's
//! `C_J` energy cells (Table 7.6), builds the integer table of
//! [`crate::controller::datapath::HwTable`] one cell per cycle in three passes (cell units and
//! their maximum; the block shift and the sum; the weights and their total), then answers
//! samples: the cell a 24-bit uniform picks (one cell per cycle) and its `W_IC` (a restoring
//! divider, one quotient bit per cycle, then `fix16`), as
//! [`crate::controller::datapath::w_ic`]. Stimulus `testbench/src/stim/ctrl_is_table.rs`, test
//! `testbench/tests/ctrl_is_table.rs`.

use crate::controller::datapath::{cell_units, fp16_from_fixed, CELL_BITS, KW_FRAC};
use crate::num::Fp16;
use crate::params::Params;
use crate::sim::{get_bits, CycleModel, PortKind, PortMap};

/// Quotient bits of the `T 2^16 / q_c` divider (the ratio is below `2 C_J 2^16 <= 2^25`).
pub const DIV_BITS: u32 = 26;

/// FSM states, in the RTL's encoding order.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum State {
    #[default]
    Empty,
    Max,
    Sum,
    Weights,
    Ready,
    Pick,
    Div,
    Out,
}

/// The block's registers.
#[derive(Clone, Debug)]
pub struct IsTable {
    c: usize,
    pub state: State,
    cnt: usize,
    cells: Vec<u16>,
    e: Vec<u64>,
    q: Vec<u64>,
    max: u64,
    shift: u32,
    sum: u64,
    total: u64,
    ut: u128,
    cum: u128,
    pick: usize,
    rem: u64,
    quo: u64,
    dbit: u32,
    pub cell: u8,
    pub w_ic: u16,
}

/// One cycle's inputs.
#[derive(Clone, Debug, Default)]
pub struct IsTableIn {
    pub floor_q8: u32,
    pub kw: u64,
    pub load_valid: bool,
    pub cells: Vec<u16>,
    pub smp_valid: bool,
    pub u: u32,
    pub res_ready: bool,
}

impl IsTable {
    pub fn new(c: usize) -> Self {
        IsTable {
            c,
            state: State::Empty,
            cnt: 0,
            cells: vec![0; c],
            e: vec![0; c],
            q: vec![0; c],
            max: 0,
            shift: 0,
            sum: 0,
            total: 0,
            ut: 0,
            cum: 0,
            pick: 0,
            rem: 0,
            quo: 0,
            dbit: 0,
            cell: 0,
            w_ic: 0,
        }
    }
    pub fn reset(&mut self) {
        *self = IsTable::new(self.c);
    }
    /// A new table is taken when none is being built or sampled.
    pub fn load_ready(&self) -> bool {
        matches!(self.state, State::Empty | State::Ready)
    }
    /// Samples are taken in `Ready` while no load is offered (a load has priority).
    pub fn smp_ready(&self, load_valid: bool) -> bool {
        self.state == State::Ready && !load_valid
    }
    pub fn res_valid(&self) -> bool {
        self.state == State::Out
    }

    pub fn tick(&mut self, i: &IsTableIn) {
        let c = self.c;
        let last = self.cnt == c - 1;
        match self.state {
            State::Empty | State::Ready => {
                if i.load_valid {
                    self.cells.copy_from_slice(&i.cells[..c]);
                    self.cnt = 0;
                    self.max = 0;
                    self.state = State::Max;
                } else if self.state == State::Ready && i.smp_valid {
                    self.ut = u128::from(i.u & 0xff_ffff) * u128::from(self.total);
                    self.cum = 0;
                    self.cnt = 0;
                    self.state = State::Pick;
                }
            }
            State::Max => {
                let e = cell_units(Fp16::from_bits(self.cells[self.cnt]));
                self.e[self.cnt] = e;
                self.max = self.max.max(e);
                self.cnt += 1;
                if last {
                    self.shift = (64 - self.max.leading_zeros()).saturating_sub(CELL_BITS);
                    self.sum = 0;
                    self.cnt = 0;
                    self.state = State::Sum;
                }
            }
            State::Sum => {
                let e = self.e[self.cnt] >> self.shift;
                self.e[self.cnt] = e;
                self.sum += e;
                self.cnt += 1;
                if last {
                    self.total = 0;
                    self.cnt = 0;
                    self.state = State::Weights;
                }
            }
            State::Weights => {
                let q = if self.sum == 0 {
                    1
                } else {
                    (256 + 2 * u64::from(i.floor_q8 & 0xfff)) * self.sum
                        + 256 * c as u64 * self.e[self.cnt]
                };
                self.q[self.cnt] = q;
                self.total += q;
                self.cnt += 1;
                if last {
                    self.cnt = 0;
                    self.state = State::Ready;
                }
            }
            State::Pick => {
                let cum = self.cum + u128::from(self.q[self.cnt]);
                self.cum = cum;
                self.cnt += 1;
                if self.ut < cum << 24 || last {
                    self.pick = self.cnt - 1;
                    self.rem = self.total << 16;
                    self.quo = 0;
                    self.dbit = DIV_BITS;
                    self.state = State::Div;
                }
            }
            State::Div => {
                let b = self.dbit - 1;
                let d = u128::from(self.q[self.pick]) << b;
                if u128::from(self.rem) >= d {
                    self.rem -= d as u64;
                    self.quo |= 1 << b;
                }
                self.dbit = b;
                if b == 0 {
                    self.cell = self.pick as u8;
                    let kw = i.kw & ((1 << 34) - 1);
                    self.w_ic = fp16_from_fixed(self.quo * kw, 16 + KW_FRAC).to_bits();
                    self.state = State::Out;
                }
            }
            State::Out => {
                if i.res_ready {
                    self.state = State::Ready;
                }
            }
        }
    }
}

/// The block as a top of its own (`pm_ctrl_is_table`).
#[derive(Clone, Debug)]
pub struct CtrlIsTable {
    pub h: IsTablePorts,
    pub unit: IsTable,
}

crate::ports! {
    /// Ports of `pm_ctrl_is_table` for `params`' `C_J`, shared by the model and the stimulus.
    pub struct IsTablePorts(params: &Params) {
        rst_ni: input(1),
        cfg_floor_i: input(12),
        load_valid_i: input(1),
        load_ready_o: output(1),
        cells_i: input(16 * params.c_j()).kind(PortKind::Fp16).handshake("load_valid_i", Some("load_ready_o")),
        cfg_kw_i: input(34),
        smp_valid_i: input(1),
        smp_ready_o: output(1),
        u_i: input(24).handshake("smp_valid_i", Some("smp_ready_o")),
        res_valid_o: output(1),
        res_ready_i: input(1),
        cell_o: output(8).handshake("res_valid_o", Some("res_ready_i")),
        w_ic_o: output(16).kind(PortKind::Fp16).handshake("res_valid_o", Some("res_ready_i")),
    }
}

impl CtrlIsTable {
    pub fn new(params: &Params) -> Self {
        CtrlIsTable {
            h: IsTablePorts::new(params),
            unit: IsTable::new(params.c_j()),
        }
    }
}

impl CycleModel for CtrlIsTable {
    fn top(&self) -> &str {
        "pm_ctrl_is_table"
    }
    fn ports(&self) -> &PortMap {
        &self.h.map
    }
    fn eval(&mut self, inp: &[u32], out: &mut [u32]) {
        if self.h.rst_ni.get(inp) == 0 {
            self.unit.reset();
        }
        let (h, u) = (&self.h, &self.unit);
        h.load_ready_o.set(out, u64::from(u.load_ready()));
        h.smp_ready_o
            .set(out, u64::from(u.smp_ready(h.load_valid_i.get(inp) == 1)));
        h.res_valid_o.set(out, u64::from(u.res_valid()));
        h.cell_o.set(out, u64::from(u.cell));
        h.w_ic_o.set(out, u64::from(u.w_ic));
    }
    fn tick(&mut self, inp: &[u32]) {
        if self.h.rst_ni.get(inp) == 0 {
            self.unit.reset();
            return;
        }
        let h = &self.h;
        let w = h.cells_i.words(inp);
        let i = IsTableIn {
            floor_q8: h.cfg_floor_i.get(inp) as u32,
            kw: h.cfg_kw_i.get(inp),
            load_valid: h.load_valid_i.get(inp) == 1,
            cells: (0..self.unit.c)
                .map(|k| get_bits(w, 16 * k, 16) as u16)
                .collect(),
            smp_valid: h.smp_valid_i.get(inp) == 1,
            u: h.u_i.get(inp) as u32,
            res_ready: h.res_ready_i.get(inp) == 1,
        };
        self.unit.tick(&i);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::controller::datapath::{w_ic, CtrlConfig, HwTable};

    #[test]
    fn unit_builds_the_datapath_table_and_samples_it() {
        let p = Params::HARDWARE;
        let cfg = CtrlConfig::new(0.05, 0.1, 2.0, 0.1, 64, &p).unwrap();
        let mut s = 5u64;
        for k in 0..300u64 {
            s = crate::sampling::mix64(s ^ k);
            let cells: Vec<Fp16> = (0..p.c_j())
                .map(|i| {
                    let r = crate::sampling::mix64(s ^ i as u64);
                    match (k % 4, r % 5) {
                        (0, _) => Fp16::ZERO,
                        (1, 0) => Fp16::NAN,
                        (_, 1) => Fp16::from_bits(r as u16 & 0x7fff),
                        _ => Fp16::from_bits((r >> 16) as u16 & 0x5fff),
                    }
                })
                .collect();
            let want = HwTable::new(&cells, cfg.floor_q8);
            let mut t = IsTable::new(p.c_j());
            let mut i = IsTableIn {
                floor_q8: cfg.floor_q8,
                kw: cfg.kw,
                load_valid: true,
                cells: cells.iter().map(|c| c.to_bits()).collect(),
                ..IsTableIn::default()
            };
            t.tick(&i);
            i.load_valid = false;
            while !t.smp_ready(false) {
                t.tick(&i);
            }
            assert_eq!((&t.q, t.total), (&want.q, want.total));
            for j in 0..8u64 {
                let u = (crate::sampling::mix64(s ^ j << 40) >> 40) as u32;
                i.smp_valid = true;
                i.u = u;
                t.tick(&i);
                i.smp_valid = false;
                while !t.res_valid() {
                    t.tick(&i);
                }
                let c = want.pick(u);
                assert_eq!(t.cell as usize, c);
                assert_eq!(t.w_ic, w_ic(Some((&want, c)), &cfg).to_bits());
                i.res_ready = true;
                t.tick(&i);
                i.res_ready = false;
            }
        }
    }
}
