//! Cycle model of `rtl/pm_ctrl_fg_dir.sv`, the controller's final-gather direction unit (seed
//! section 7.3.3): register for register the RTL's FSM (two restoring square roots while the
//! sine ROM is read 8 times, the frame cycle, two 20-step CORDIC vectorings), whose result is
//! [`crate::controller::datapath::fg_direction`]. Stimulus `testbench/src/stim/ctrl_fg_dir.rs`,
//! test `testbench/tests/ctrl_fg_dir.rs`.

use crate::controller::datapath::{atan_table, kinv, CORDIC_ITERS, KINV_FRAC};
use crate::gatherer::datapath::{mul_q14, sin_rom};
use crate::num::QDir;
use crate::sim::{CycleModel, PortMap};

/// Square-root iterations (one result bit per cycle, 29-bit radicands).
pub const SQRT_ITERS: u32 = 15;
/// Clock edges from the input handshake's (included) to the first with `out_valid_o` high:
/// accept, square roots, frame, CORDIC, magnitude, CORDIC.
pub const LATENCY: u64 = 1 + SQRT_ITERS as u64 + 1 + CORDIC_ITERS as u64 + 1 + CORDIC_ITERS as u64;

/// FSM states, in the RTL's encoding order.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum State {
    #[default]
    Idle,
    Sqrt,
    Frame,
    Phi,
    Mag,
    Theta,
    Done,
}

/// The unit's registers.
#[derive(Clone, Debug, Default)]
pub struct FgDir {
    pub state: State,
    cnt: u32,
    nt: u16,
    np: u16,
    v: u32,
    srem: u32,
    crem: u32,
    sroot: u32,
    croot: u32,
    bit: u32,
    rom: u32,
    rom_neg: bool,
    f: [i32; 4],
    sc: [i32; 4],
    x: i32,
    y: i32,
    z: i32,
    z0: i32,
    dz: i32,
    zero: bool,
    pub theta: u16,
    pub phi: u16,
}

/// One cycle's inputs.
#[derive(Clone, Copy, Debug, Default)]
pub struct FgDirIn {
    pub in_valid: bool,
    pub n: QDir,
    pub u: u32,
    pub v: u32,
    pub out_ready: bool,
}

const HALF: i32 = 1 << 23;
const QUARTER: i32 = 1 << 22;

fn interp(a: i32, b: i32, f: u32) -> i32 {
    // 16-bit wrap of the RTL's a + t[15:0].
    (a + (((b - a) * f as i32 + 1024) >> 11)) as i16 as i32
}

impl FgDir {
    pub fn in_ready(&self) -> bool {
        self.state == State::Idle
    }
    pub fn out_valid(&self) -> bool {
        self.state == State::Done
    }
    pub fn out(&self) -> QDir {
        QDir {
            theta: self.theta,
            phi: self.phi,
        }
    }

    /// The ROM angle read in sqrt cycle `cnt`.
    fn rom_angle(&self) -> u32 {
        let at = u32::from(self.nt >> 4);
        let ap = u32::from(self.np >> 3);
        let iv = self.v >> 11;
        let a = match self.cnt {
            0 => at,
            1 => at + 2048,
            2 => ap,
            3 => ap + 2048,
            4 => iv,
            5 => iv + 1,
            6 => iv + 2048,
            _ => iv + 2049,
        };
        a & 0x1fff
    }

    fn rom_val(&self) -> i32 {
        if self.rom_neg {
            -(self.rom as i32)
        } else {
            self.rom as i32
        }
    }

    /// The rising clock edge.
    pub fn tick(&mut self, i: &FgDirIn) {
        // The ROM's registered read happens every cycle.
        let a = self.rom_angle();
        let r = a & 0x7ff;
        let idx = if a >> 11 & 1 == 1 { 2048 - r } else { r };
        let rom_next = sin_rom()[idx as usize] as u32;
        let rom_neg_next = a >> 12 & 1 == 1;
        let mut n = self.clone();
        match self.state {
            State::Idle => {
                if i.in_valid {
                    n.nt = i.n.theta;
                    n.np = i.n.phi;
                    n.v = i.v & 0xff_ffff;
                    let u = (i.u & 0xff_ffff) << 4;
                    n.srem = u;
                    n.crem = (1 << 28) - u;
                    n.sroot = 0;
                    n.croot = 0;
                    n.bit = 1 << 28;
                    n.cnt = 0;
                    n.state = State::Sqrt;
                }
            }
            State::Sqrt => {
                let step = |rem: u32, root: u32| {
                    if rem >= root + self.bit {
                        (rem - (root + self.bit), (root >> 1) + self.bit)
                    } else {
                        (rem, root >> 1)
                    }
                };
                (n.srem, n.sroot) = step(self.srem, self.sroot);
                (n.crem, n.croot) = step(self.crem, self.croot);
                n.bit = self.bit >> 2;
                let v = self.rom_val();
                match self.cnt {
                    1..=4 => n.f[self.cnt as usize - 1] = v,
                    5..=8 => n.sc[self.cnt as usize - 5] = v,
                    _ => {}
                }
                n.cnt = self.cnt + 1;
                if self.cnt == SQRT_ITERS - 1 {
                    n.state = State::Frame;
                }
            }
            State::Frame => {
                let [st, ct, sp, cp] = self.f;
                let fr = self.v & 0x7ff;
                let sinv = interp(self.sc[0], self.sc[1], fr);
                let cosv = interp(self.sc[2], self.sc[3], fr);
                let sin_t = self.sroot as i32;
                let l = [
                    i64::from(mul_q14(sin_t, cosv)),
                    i64::from(mul_q14(sin_t, sinv)),
                    i64::from(self.croot),
                ];
                let t = [mul_q14(ct, cp), mul_q14(ct, sp), -st];
                let b = [-sp, cp, 0];
                let nn = [mul_q14(st, cp), mul_q14(st, sp), ct];
                let d: Vec<i64> = (0..3)
                    .map(|k| {
                        (i64::from(t[k]) * l[0]
                            + i64::from(b[k]) * l[1]
                            + i64::from(nn[k]) * l[2]
                            + 128)
                            >> 8
                    })
                    .collect();
                n.dz = d[2] as i32;
                n.zero = d[0] == 0 && d[1] == 0;
                if d[0] < 0 {
                    n.x = (-d[0]) as i32;
                    n.y = (-d[1]) as i32;
                    n.z0 = HALF;
                } else {
                    n.x = d[0] as i32;
                    n.y = d[1] as i32;
                    n.z0 = 0;
                }
                n.z = 0;
                n.cnt = 0;
                n.state = State::Phi;
            }
            State::Phi | State::Theta => {
                let (xs, ys) = (self.x >> self.cnt, self.y >> self.cnt);
                let at = atan_table()[self.cnt as usize] as i32;
                if self.y >= 0 {
                    n.x = self.x + ys;
                    n.y = self.y - xs;
                    n.z = self.z + at;
                } else {
                    n.x = self.x - ys;
                    n.y = self.y + xs;
                    n.z = self.z - at;
                }
                n.cnt = self.cnt + 1;
                if self.cnt as usize == CORDIC_ITERS - 1 {
                    n.cnt = 0;
                    if self.state == State::Phi {
                        n.state = State::Mag;
                    } else {
                        let th = (self.z0 + n.z + 64) >> 7;
                        n.theta = th.clamp(0, 65535) as u16;
                        n.state = State::Done;
                    }
                }
            }
            State::Mag => {
                let (m, zn) = if self.zero {
                    (0i64, 0i32)
                } else {
                    let m = (i64::from(self.x) * i64::from(kinv()) + (1 << (KINV_FRAC - 1)))
                        >> KINV_FRAC;
                    let zn = (self.z0 + self.z) & 0xff_ffff;
                    (m, (zn + 128) >> 8)
                };
                n.phi = zn as u16;
                if self.dz < 0 {
                    n.x = m as i32;
                    n.y = -self.dz;
                    n.z0 = QUARTER;
                } else {
                    n.x = self.dz;
                    n.y = m as i32;
                    n.z0 = 0;
                }
                n.z = 0;
                n.state = State::Theta;
            }
            State::Done => {
                if i.out_ready {
                    n.state = State::Idle;
                }
            }
        }
        n.rom = rom_next;
        n.rom_neg = rom_neg_next;
        *self = n;
    }

    pub fn reset(&mut self) {
        *self = FgDir::default();
    }
}

/// The unit as a top of its own (`pm_ctrl_fg_dir`).
#[derive(Clone, Debug)]
pub struct CtrlFgDir {
    pub h: FgDirPorts,
    pub unit: FgDir,
}

crate::ports! {
    /// Ports of `pm_ctrl_fg_dir`, shared by the model and the stimulus.
    pub struct FgDirPorts {
        rst_ni: input(1),
        in_valid_i: input(1),
        in_ready_o: output(1),
        n_theta_i: input(16).handshake("in_valid_i", Some("in_ready_o")),
        n_phi_i: input(16).handshake("in_valid_i", Some("in_ready_o")),
        u_i: input(24).handshake("in_valid_i", Some("in_ready_o")),
        v_i: input(24).handshake("in_valid_i", Some("in_ready_o")),
        out_valid_o: output(1),
        out_ready_i: input(1),
        theta_o: output(16).handshake("out_valid_o", Some("out_ready_i")),
        phi_o: output(16).handshake("out_valid_o", Some("out_ready_i")),
    }
}

impl Default for CtrlFgDir {
    fn default() -> Self {
        Self::new()
    }
}

impl CtrlFgDir {
    pub fn new() -> Self {
        CtrlFgDir {
            h: FgDirPorts::new(),
            unit: FgDir::default(),
        }
    }

    fn inputs(&self, inp: &[u32]) -> FgDirIn {
        let h = &self.h;
        FgDirIn {
            in_valid: h.in_valid_i.get(inp) == 1,
            n: QDir {
                theta: h.n_theta_i.get(inp) as u16,
                phi: h.n_phi_i.get(inp) as u16,
            },
            u: h.u_i.get(inp) as u32,
            v: h.v_i.get(inp) as u32,
            out_ready: h.out_ready_i.get(inp) == 1,
        }
    }
}

impl CycleModel for CtrlFgDir {
    fn top(&self) -> &str {
        "pm_ctrl_fg_dir"
    }
    fn ports(&self) -> &PortMap {
        &self.h.map
    }
    fn eval(&mut self, inp: &[u32], out: &mut [u32]) {
        if self.h.rst_ni.get(inp) == 0 {
            self.unit.reset();
        }
        let h = &self.h;
        let u = &self.unit;
        h.in_ready_o.set(out, u64::from(u.in_ready()));
        h.out_valid_o.set(out, u64::from(u.out_valid()));
        h.theta_o.set(out, u64::from(u.theta));
        h.phi_o.set(out, u64::from(u.phi));
    }
    fn tick(&mut self, inp: &[u32]) {
        if self.h.rst_ni.get(inp) == 0 {
            self.unit.reset();
            return;
        }
        let i = self.inputs(inp);
        self.unit.tick(&i);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::controller::datapath::fg_direction;

    /// The registers compute the datapath's definition, with the stated latency.
    #[test]
    fn unit_computes_the_datapath_direction() {
        let mut s = 1u64;
        for k in 0..3000u64 {
            s = crate::sampling::mix64(s ^ k);
            let n = QDir {
                theta: s as u16,
                phi: (s >> 16) as u16,
            };
            let (u, v) = ((s >> 32) as u32 & 0xff_ffff, (s >> 8) as u32 & 0xff_ffff);
            let (u, v) = match k {
                0 => (0, 0),
                1 => (0xff_ffff, 0xff_ffff),
                _ => (u, v),
            };
            let mut d = FgDir::default();
            let i = FgDirIn {
                in_valid: true,
                n,
                u,
                v,
                out_ready: true,
            };
            d.tick(&i);
            let mut c = 0;
            while !d.out_valid() {
                d.tick(&FgDirIn::default());
                c += 1;
                assert!(c < 100);
            }
            assert_eq!(c + 1, LATENCY);
            assert_eq!(d.out(), fg_direction(n, u, v), "n {n:?} u {u} v {v}");
        }
    }
}
