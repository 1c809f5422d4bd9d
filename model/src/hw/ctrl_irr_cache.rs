//! Cycle model of `rtl/pm_ctrl_irr_cache.sv`, the controller's irradiance cache (seed section
//! 7.3.3: "the octree data structure can therefore be replaced by a simple unordered list"):
//! the tile's record list in a registered-read memory and the lookup of one pixel against it,
//! two passes over the list (the weight sum, then the normalised weights with a restoring
//! divider between them), emitting one link per usable record and an end marker saying
//! whether the pixel became a record (and final-gathers). The arithmetic is
//! [`crate::controller::datapath::ic_lookup`]'s. Stimulus
//! `testbench/src/stim/ctrl_irr_cache.rs`, test `testbench/tests/ctrl_irr_cache.rs`.

use crate::controller::datapath::{
    dist_q2, ic_ratio_q16, isqrt, link_weight, EPS_CAP, INV_TOTAL_BITS,
};
use crate::gatherer::datapath::{dir_q14, dot_q14};
use crate::num::{Fp16, QDir, QPos};
use crate::params::TILE_PIXELS;
use crate::sim::{CycleModel, Port, PortHandle, PortMap};

/// Records the list holds (one per pixel of a tile).
pub const RECORDS: usize = TILE_PIXELS;
/// Bits of a stored record (the RTL's `slot_t`): pixel 8, radius 16, Q1.14 normal 3 x 16,
/// position code 48.
pub const SLOT_BITS: usize = 8 + 16 + 3 * 16 + 48;
/// Quotient bits of `floor(2^40 / total)`.
pub const DIV_BITS: u32 = INV_TOTAL_BITS + 1;

/// FSM states, in the RTL's encoding order.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum State {
    #[default]
    Idle,
    /// Pass 1, read cycle / compute cycle.
    SumRd,
    SumEv,
    Div,
    /// Pass 2.
    LinkRd,
    LinkEv,
    Link,
    End,
}

/// One stored record: position code, Q1.14 normal, radius, pixel.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Slot {
    pub x: QPos,
    pub n: [i32; 3],
    pub r: u16,
    pub pixel: u8,
}

/// A deliberate model fault, for proving that the lockstep catches it where it first shows.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum IrrMutation {
    /// The first usable record of the run's pass 2 gives no link.
    DropLink,
    /// Bit `b` of the first link's weight is flipped.
    FlipWeightBit(u32),
}

/// The block's registers and memory.
#[derive(Clone, Debug)]
pub struct IrrCache {
    pub mutation: Option<IrrMutation>,
    mutated: bool,
    pub state: State,
    mem: Vec<Slot>,
    rdata: Slot,
    count: usize,
    idx: usize,
    qx: QPos,
    qn: [i32; 3],
    qr: u16,
    qpixel: u8,
    total: u64,
    rem: u64,
    quo: u64,
    dbit: u32,
    inv: u64,
    pub out_last: bool,
    pub out_fg: bool,
    pub out_rec: u8,
    pub out_w: u16,
}

/// One cycle's inputs.
#[derive(Clone, Copy, Debug, Default)]
pub struct IrrCacheIn {
    pub enable: bool,
    pub eps_max: u32,
    pub kinv: u64,
    pub clear: bool,
    pub q_valid: bool,
    pub q_pixel: u8,
    pub q_x: QPos,
    pub q_n: QDir,
    pub q_r: u16,
    pub out_ready: bool,
}

/// `eps` of the query against a stored record (`ic_error_q16` with stored Q1.14 normals).
fn eps(qx: QPos, qn: [i32; 3], s: &Slot) -> u32 {
    let a = ic_ratio_q16(dist_q2(qx, s.x), Fp16::from_bits(s.r));
    let om = (16384 - dot_q14(qn, s.n)).max(0) as u64;
    (a + isqrt(om << 18) as u32).min(EPS_CAP)
}

/// `ic_weight_q16`.
fn weight(e: u32, kinv: u64) -> u32 {
    65536 - ((u64::from(e) * kinv + (1 << 15)) >> 16).min(65536) as u32
}

impl Default for IrrCache {
    fn default() -> Self {
        Self::new()
    }
}

impl IrrCache {
    pub fn new() -> Self {
        IrrCache {
            mutation: None,
            mutated: false,
            state: State::Idle,
            mem: vec![Slot::default(); RECORDS],
            rdata: Slot::default(),
            count: 0,
            idx: 0,
            qx: QPos::default(),
            qn: [0; 3],
            qr: 0,
            qpixel: 0,
            total: 0,
            rem: 0,
            quo: 0,
            dbit: 0,
            inv: 0,
            out_last: false,
            out_fg: false,
            out_rec: 0,
            out_w: 0,
        }
    }

    /// Reset: the registers; the memory keeps its contents (the RTL does not reset it).
    pub fn reset(&mut self) {
        let mem = std::mem::take(&mut self.mem);
        let (m, done) = (self.mutation, self.mutated);
        *self = IrrCache::new();
        self.mem = mem;
        self.mutation = m;
        self.mutated = done;
    }

    pub fn q_ready(&self) -> bool {
        self.state == State::Idle
    }
    pub fn out_valid(&self) -> bool {
        matches!(self.state, State::Link | State::End)
    }
    pub fn count(&self) -> usize {
        self.count
    }

    /// The read address presented this cycle (registered read).
    fn raddr(&self) -> usize {
        self.idx
    }

    pub fn tick(&mut self, i: &IrrCacheIn) {
        let rnext = self.mem[self.raddr() % RECORDS];
        let kinv = i.kinv & ((1 << 33) - 1);
        let emax = i.eps_max & 0xf_ffff;
        match self.state {
            State::Idle => {
                if i.clear {
                    self.count = 0;
                } else if i.q_valid {
                    self.qx = i.q_x;
                    self.qn = dir_q14(i.q_n);
                    self.qr = i.q_r;
                    self.qpixel = i.q_pixel;
                    self.total = 0;
                    self.idx = 0;
                    self.state = if i.enable && self.count > 0 {
                        State::SumRd
                    } else {
                        State::End
                    };
                    self.out_fg = true;
                    self.out_last = true;
                    if i.enable && self.count == 0 {
                        self.insert();
                    }
                }
            }
            State::SumRd => self.state = State::SumEv,
            State::SumEv => {
                let e = eps(self.qx, self.qn, &self.rdata);
                if e < emax {
                    self.total += u64::from(weight(e, kinv));
                }
                self.idx += 1;
                if self.idx == self.count {
                    self.idx = 0;
                    if self.total == 0 {
                        self.insert();
                        self.out_fg = true;
                        self.out_last = true;
                        self.state = State::End;
                    } else {
                        self.rem = 1 << INV_TOTAL_BITS;
                        self.quo = 0;
                        self.dbit = DIV_BITS;
                        self.state = State::Div;
                    }
                } else {
                    self.state = State::SumRd;
                }
            }
            State::Div => {
                let b = self.dbit - 1;
                let d = u128::from(self.total) << b;
                if u128::from(self.rem) >= d {
                    self.rem -= d as u64;
                    self.quo |= 1 << b;
                }
                self.dbit = b;
                if b == 0 {
                    self.inv = self.quo;
                    self.state = State::LinkRd;
                }
            }
            State::LinkRd => self.state = State::LinkEv,
            State::LinkEv => {
                let e = eps(self.qx, self.qn, &self.rdata);
                let last = self.idx + 1 == self.count;
                let mut usable = e < emax;
                let mut flip = 0;
                if usable && !self.mutated {
                    match self.mutation {
                        Some(IrrMutation::DropLink) => {
                            usable = false;
                            self.mutated = true;
                        }
                        Some(IrrMutation::FlipWeightBit(b)) => {
                            flip = 1 << b;
                            self.mutated = true;
                        }
                        None => {}
                    }
                }
                if usable {
                    self.out_rec = self.rdata.pixel;
                    self.out_w = link_weight(weight(e, kinv), self.inv).to_bits() ^ flip;
                    self.out_last = false;
                    self.state = State::Link;
                } else {
                    self.advance(last);
                }
            }
            State::Link => {
                if i.out_ready {
                    let last = self.idx + 1 == self.count;
                    self.advance(last);
                }
            }
            State::End => {
                if i.out_ready {
                    self.state = State::Idle;
                }
            }
        }
        self.rdata = rnext;
    }

    fn advance(&mut self, last: bool) {
        if last {
            self.out_fg = false;
            self.out_last = true;
            self.state = State::End;
        } else {
            self.idx += 1;
            self.state = State::LinkRd;
        }
    }

    fn insert(&mut self) {
        if self.count < RECORDS {
            self.mem[self.count] = Slot {
                x: self.qx,
                n: self.qn,
                r: self.qr,
                pixel: self.qpixel,
            };
            self.count += 1;
        }
    }
}

/// The block as a top of its own (`pm_ctrl_irr_cache`).
pub struct CtrlIrrCache {
    ports: PortMap,
    pub h: IrrCachePorts,
    pub unit: IrrCache,
}

/// Handles of `pm_ctrl_irr_cache`'s ports, shared by the model and the stimulus.
#[derive(Clone, Copy, Debug)]
pub struct IrrCachePorts {
    pub rst_n: PortHandle,
    pub enable: PortHandle,
    pub eps_max: PortHandle,
    pub kinv: PortHandle,
    pub clear: PortHandle,
    pub q_valid: PortHandle,
    pub q_ready: PortHandle,
    pub q_pixel: PortHandle,
    pub q_x: PortHandle,
    pub q_n: PortHandle,
    pub q_r: PortHandle,
    pub out_valid: PortHandle,
    pub out_ready: PortHandle,
    pub out_last: PortHandle,
    pub out_fg: PortHandle,
    pub out_rec: PortHandle,
    pub out_w: PortHandle,
}

/// The port list of `pm_ctrl_irr_cache`, in declaration order.
pub fn port_map() -> PortMap {
    let q = |p: Port| p.handshake("q_valid_i", Some("q_ready_o"));
    let o = |p: Port| p.handshake("out_valid_o", Some("out_ready_i"));
    PortMap::new(vec![
        Port::input("rst_ni", 1),
        Port::input("cfg_enable_i", 1),
        Port::input("cfg_eps_max_i", 20),
        Port::input("cfg_kinv_i", 33),
        Port::input("clear_i", 1),
        Port::input("q_valid_i", 1),
        Port::output("q_ready_o", 1),
        q(Port::input("q_pixel_i", 8)),
        q(Port::input("q_x_i", 48)),
        q(Port::input("q_n_i", 32)),
        q(Port::input("q_r_i", 16)),
        Port::output("out_valid_o", 1),
        Port::input("out_ready_i", 1),
        o(Port::output("out_last_o", 1)),
        o(Port::output("out_fg_o", 1)),
        o(Port::output("out_rec_o", 8)),
        o(Port::output("out_w_o", 16)),
    ])
}

impl IrrCachePorts {
    pub fn new(m: &PortMap) -> Self {
        IrrCachePorts {
            rst_n: m.handle("rst_ni"),
            enable: m.handle("cfg_enable_i"),
            eps_max: m.handle("cfg_eps_max_i"),
            kinv: m.handle("cfg_kinv_i"),
            clear: m.handle("clear_i"),
            q_valid: m.handle("q_valid_i"),
            q_ready: m.handle("q_ready_o"),
            q_pixel: m.handle("q_pixel_i"),
            q_x: m.handle("q_x_i"),
            q_n: m.handle("q_n_i"),
            q_r: m.handle("q_r_i"),
            out_valid: m.handle("out_valid_o"),
            out_ready: m.handle("out_ready_i"),
            out_last: m.handle("out_last_o"),
            out_fg: m.handle("out_fg_o"),
            out_rec: m.handle("out_rec_o"),
            out_w: m.handle("out_w_o"),
        }
    }
}

/// `{z, y, x}` of a position code as the 48-bit port carries it (x in the low bits).
pub fn pack_pos(p: QPos) -> u64 {
    u64::from(p.x) | u64::from(p.y) << 16 | u64::from(p.z) << 32
}

/// `{phi, theta}` of a direction code as the 32-bit port carries it (theta in the low bits).
pub fn pack_dir(d: QDir) -> u64 {
    u64::from(d.theta) | u64::from(d.phi) << 16
}

impl Default for CtrlIrrCache {
    fn default() -> Self {
        Self::new()
    }
}

impl CtrlIrrCache {
    pub fn new() -> Self {
        let ports = port_map();
        CtrlIrrCache {
            h: IrrCachePorts::new(&ports),
            ports,
            unit: IrrCache::new(),
        }
    }
}

impl CycleModel for CtrlIrrCache {
    fn top(&self) -> &str {
        "pm_ctrl_irr_cache"
    }
    fn ports(&self) -> &PortMap {
        &self.ports
    }
    fn eval(&mut self, inp: &[u32], out: &mut [u32]) {
        if self.h.rst_n.get(inp) == 0 {
            self.unit.reset();
        }
        let (h, u) = (&self.h, &self.unit);
        h.q_ready.set(out, u64::from(u.q_ready()));
        h.out_valid.set(out, u64::from(u.out_valid()));
        h.out_last.set(out, u64::from(u.out_last));
        h.out_fg.set(out, u64::from(u.out_fg));
        h.out_rec.set(out, u64::from(u.out_rec));
        h.out_w.set(out, u64::from(u.out_w));
    }
    fn tick(&mut self, inp: &[u32]) {
        if self.h.rst_n.get(inp) == 0 {
            self.unit.reset();
            return;
        }
        let h = &self.h;
        let x = h.q_x.get(inp);
        let n = h.q_n.get(inp);
        let i = IrrCacheIn {
            enable: h.enable.get(inp) == 1,
            eps_max: h.eps_max.get(inp) as u32,
            kinv: h.kinv.get(inp),
            clear: h.clear.get(inp) == 1,
            q_valid: h.q_valid.get(inp) == 1,
            q_pixel: h.q_pixel.get(inp) as u8,
            q_x: QPos {
                x: x as u16,
                y: (x >> 16) as u16,
                z: (x >> 32) as u16,
            },
            q_n: QDir {
                theta: n as u16,
                phi: (n >> 16) as u16,
            },
            q_r: h.q_r.get(inp) as u16,
            out_ready: h.out_ready.get(inp) == 1,
        };
        self.unit.tick(&i);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::controller::datapath::{ic_lookup, CtrlConfig, HwRecord};
    use crate::params::Params;

    /// A tile's pixels through the unit give the datapath's links and records.
    #[test]
    fn unit_computes_the_datapath_lookup() {
        let cfg = CtrlConfig::new(0.2, 0.1, 2.0, 0.1, 64, &Params::HARDWARE).unwrap();
        let mut s = 3u64;
        let (mut links, mut records) = (0, 0);
        for tile in 0..6u64 {
            let mut u = IrrCache::new();
            let mut recs: Vec<HwRecord> = Vec::new();
            let mut i = IrrCacheIn {
                enable: true,
                eps_max: cfg.eps_max_q16,
                kinv: cfg.eps_kinv,
                clear: true,
                out_ready: true,
                ..IrrCacheIn::default()
            };
            u.tick(&i);
            i.clear = false;
            for p in 0..64u8 {
                s = crate::sampling::mix64(s ^ u64::from(p) ^ tile << 20);
                let spread = [40u64, 400, 4000, 40000][tile as usize % 4];
                let x = QPos {
                    x: (30000 + s % spread) as u16,
                    y: (30000 + (s >> 16) % spread) as u16,
                    z: 30000,
                };
                let n = QDir {
                    theta: 0x3000 + (s >> 32) as u16 % 0x800,
                    phi: (s >> 48) as u16 % 0x400,
                };
                let r = Fp16::from_f64(0.001 + (s >> 40 & 0xff) as f64 * 1e-4);
                let want = ic_lookup(x, n, &recs, &cfg);
                i.q_valid = true;
                i.q_pixel = p;
                i.q_x = x;
                i.q_n = n;
                i.q_r = r.to_bits();
                u.tick(&i);
                i.q_valid = false;
                let mut got = Vec::new();
                let mut guard = 0;
                loop {
                    guard += 1;
                    assert!(guard < 10_000);
                    if u.out_valid() {
                        if u.out_last {
                            assert_eq!(u.out_fg, want.is_empty());
                            u.tick(&i);
                            break;
                        }
                        got.push((u.out_rec, u.out_w));
                    }
                    u.tick(&i);
                }
                let want_links: Vec<(u8, u16)> = want
                    .iter()
                    .map(|&(k, w)| (recs[k].pixel, w.to_bits()))
                    .collect();
                assert_eq!(got, want_links, "tile {tile} pixel {p}");
                links += got.len();
                records += usize::from(want.is_empty());
                if want.is_empty() {
                    recs.push(HwRecord { pixel: p, x, n, r });
                }
                assert_eq!(u.count(), recs.len());
            }
        }
        // Both outcomes are exercised: pixels that link, pixels that become records.
        assert!(
            links > 100 && records > 20,
            "{links} links, {records} records"
        );
    }
}
