//! Cycle model of `rtl/pm_ctrl_irr_cache.sv`, the controller's irradiance cache (seed section
//! 7.3.3: "the octree data structure can therefore be replaced by a simple unordered list"):
//! the tile's record list in SRAM and the lookup of one pixel against it. Pass 1 streams the
//! list through a seven-stage error pipeline, one record per cycle, summing the usable
//! records' weights and keeping them (pixel, weight) in a link buffer; a long divider (four
//! quotient bits per cycle) gives the reciprocal of the sum; pass 2 reads the link buffer and
//! emits one link per usable record with its normalised weight, then an end marker saying
//! whether the pixel became a record (and final-gathers). Register for register as the RTL
//! (the same stage registers, the same square-root steps per stage). The arithmetic is
//! [`crate::controller::datapath::ic_lookup`]'s. Stimulus `testbench/src/stim/ctrl_irr_cache.rs`,
//! test `testbench/tests/ctrl_irr_cache.rs`.

use crate::controller::datapath::{link_weight, rinv_lut, EPS_CAP};
use crate::gatherer::datapath::{dir_q14, dot_q14};
use crate::num::{QDir, QPos};
use crate::params::TILE_PIXELS;
use crate::sim::{CycleModel, PortMap};

/// Records the list holds (one per pixel of a tile).
pub const RECORDS: usize = TILE_PIXELS;
/// Bits of a stored record (the RTL's `slot_t`): pixel 8, radius 16, Q1.14 normal 3 x 16,
/// position code 48.
pub const SLOT_BITS: usize = 8 + 16 + 3 * 16 + 48;
/// Bits of a link buffer entry (the RTL's `link_t`): pixel 8, Q16.16 weight 17.
pub const LINK_BITS: usize = 8 + 17;
/// Divider cycles: the 44 dividend bits of `2^40`, four per cycle.
pub const DIV_CYCLES: u32 = 11;
/// Stages of the error pipeline after the record read (S1..S7).
pub const PIPE_STAGES: usize = 7;

/// FSM states, in the RTL's encoding order.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum State {
    #[default]
    Idle,
    /// Pass 1: one record read per cycle.
    Sum,
    /// Pass 1: waiting for the pipeline to empty.
    Drain,
    Div,
    /// Pass 2: the first link loaded from the link buffer.
    LinkEv,
    /// Pass 2: a link held until taken.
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
    /// The first usable record of positive weight is not put into the link buffer (its
    /// weight still counts in the total): one link fewer.
    DropLink,
    /// Bit `b` of the first link's weight is flipped.
    FlipWeightBit(u32),
}

/// A restoring square root's state (`rem`, `root`), 38-bit.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
struct Sq {
    rem: u64,
    root: u64,
}

/// Steps `first .. first + n` of the 19-step restoring square root of a 38-bit value (the
/// RTL's `sq_steps`; step `i` tests `2^(36 - 2 i)`).
fn sq_steps(mut s: Sq, first: u32, n: u32) -> Sq {
    for i in first..first + n {
        let b = 1u64 << (36 - 2 * i);
        if s.rem >= s.root + b {
            s.rem -= s.root + b;
            s.root = (s.root >> 1) + b;
        } else {
            s.root >>= 1;
        }
    }
    s
}

/// Stage S1: squared distance, `max(16384 - n.n_j, 0)`, RINV, radius exponent.
#[derive(Clone, Copy, Debug, Default)]
struct S1 {
    v: bool,
    dd: u64,
    om: u64,
    rinv: u64,
    ex: u32,
    pixel: u8,
}

/// Stages S2..S4: the two square roots in progress.
#[derive(Clone, Copy, Debug, Default)]
struct SSq {
    v: bool,
    xs: Sq,
    ns: Sq,
    rinv: u64,
    ex: u32,
    pixel: u8,
}

/// Stage S5: distance times RINV, the normal term.
#[derive(Clone, Copy, Debug, Default)]
struct S5 {
    v: bool,
    prod: u64,
    b: u64,
    ex: u32,
    pixel: u8,
}

/// Stage S6: the error, Q16.16.
#[derive(Clone, Copy, Debug, Default)]
struct S6 {
    v: bool,
    e: u32,
    pixel: u8,
}

/// Stage S7: usable, weight.
#[derive(Clone, Copy, Debug, Default)]
struct S7 {
    v: bool,
    usable: bool,
    w: u32,
    pixel: u8,
}

/// The block's registers and memories.
#[derive(Clone, Debug)]
pub struct IrrCache {
    pub mutation: Option<IrrMutation>,
    mutated: bool,
    pub state: State,
    mem: Vec<Slot>,
    rdata: Slot,
    lbuf: Vec<(u8, u32)>,
    lb_rdata: (u8, u32),
    count: usize,
    idx: usize,
    lcount: usize,
    lidx: usize,
    rv: bool,
    s1: S1,
    s2: SSq,
    s3: SSq,
    s4: SSq,
    s5: S5,
    s6: S6,
    s7: S7,
    qx: QPos,
    qn: [i32; 3],
    qr: u16,
    qpixel: u8,
    total: u64,
    rem: u64,
    quo: u64,
    dc: u32,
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
            lbuf: vec![(0, 0); RECORDS],
            lb_rdata: (0, 0),
            count: 0,
            idx: 0,
            lcount: 0,
            lidx: 0,
            rv: false,
            s1: S1::default(),
            s2: SSq::default(),
            s3: SSq::default(),
            s4: SSq::default(),
            s5: S5::default(),
            s6: S6::default(),
            s7: S7::default(),
            qx: QPos::default(),
            qn: [0; 3],
            qr: 0,
            qpixel: 0,
            total: 0,
            rem: 0,
            quo: 0,
            dc: 0,
            inv: 0,
            out_last: false,
            out_fg: false,
            out_rec: 0,
            out_w: 0,
        }
    }

    /// Reset: the registers; the memories and their read registers keep their contents (the
    /// RTL does not reset them).
    pub fn reset(&mut self) {
        let mem = std::mem::take(&mut self.mem);
        let lbuf = std::mem::take(&mut self.lbuf);
        let (rdata, lb_rdata) = (self.rdata, self.lb_rdata);
        let (m, done) = (self.mutation, self.mutated);
        *self = IrrCache::new();
        self.mem = mem;
        self.lbuf = lbuf;
        self.rdata = rdata;
        self.lb_rdata = lb_rdata;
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

    fn busy(&self) -> bool {
        self.rv
            || self.s1.v
            || self.s2.v
            || self.s3.v
            || self.s4.v
            || self.s5.v
            || self.s6.v
            || self.s7.v
    }

    /// The error pipeline's next stage registers (from this cycle's ones).
    fn pipe_next(&self, kinv: u64, emax: u32) -> (S1, SSq, SSq, SSq, S5, S6, S7) {
        let r = &self.rdata;
        let d = |p: u16, q: u16| {
            let t = i64::from(p) - i64::from(q);
            (t * t) as u64
        };
        let dot = dot_q14(self.qn, r.n);
        let s1 = S1 {
            v: self.rv,
            dd: d(self.qx.x, r.x.x) + d(self.qx.y, r.x.y) + d(self.qx.z, r.x.z),
            om: (16384 - dot).max(0) as u64 & 0xf_ffff,
            rinv: u64::from(rinv_lut()[usize::from(r.r & 0x3ff)]),
            ex: u32::from(r.r >> 10 & 0x1f),
            pixel: r.pixel,
        };
        let p = &self.s1;
        let s2 = SSq {
            v: p.v,
            xs: sq_steps(
                Sq {
                    rem: p.dd << 4,
                    root: 0,
                },
                0,
                7,
            ),
            ns: sq_steps(
                Sq {
                    rem: p.om << 18,
                    root: 0,
                },
                0,
                7,
            ),
            rinv: p.rinv,
            ex: p.ex,
            pixel: p.pixel,
        };
        let s3 = SSq {
            xs: sq_steps(self.s2.xs, 7, 6),
            ns: sq_steps(self.s2.ns, 7, 6),
            ..self.s2
        };
        let s4 = SSq {
            xs: sq_steps(self.s3.xs, 13, 6),
            ns: sq_steps(self.s3.ns, 13, 6),
            ..self.s3
        };
        let p = &self.s4;
        let s5 = S5 {
            v: p.v,
            prod: (p.xs.root & 0x7_ffff) * p.rinv,
            b: p.ns.root & 0x7_ffff,
            ex: p.ex,
            pixel: p.pixel,
        };
        let p = &self.s5;
        // 17 + (ex - 15); the radius is a normal binary16, so 3..=32.
        let sh = (p.ex + 2) & 0x3f;
        let a = ((p.prod + (1u64 << (sh.wrapping_sub(1) & 0x3f))) & ((1 << 36) - 1)) >> sh;
        let sum = a.min(u64::from(EPS_CAP)) + p.b;
        let s6 = S6 {
            v: p.v,
            e: sum.min(u64::from(EPS_CAP)) as u32,
            pixel: p.pixel,
        };
        let p = &self.s6;
        let s7 = S7 {
            v: p.v,
            usable: p.e < emax,
            w: weight(p.e, kinv),
            pixel: p.pixel,
        };
        (s1, s2, s3, s4, s5, s6, s7)
    }

    /// The binary16 weight of a link buffer entry, with the first-link mutation.
    fn link_out(&mut self, e: (u8, u32)) {
        let mut flip = 0;
        if let (Some(IrrMutation::FlipWeightBit(b)), false) = (self.mutation, self.mutated) {
            flip = 1 << b;
            self.mutated = true;
        }
        self.out_rec = e.0;
        self.out_w = link_weight(e.1, self.inv).to_bits() ^ flip;
    }

    pub fn tick(&mut self, i: &IrrCacheIn) {
        let kinv = i.kinv & ((1 << 33) - 1);
        let emax = i.eps_max & 0xf_ffff;
        let (s1, s2, s3, s4, s5, s6, s7) = self.pipe_next(kinv, emax);
        let busy = self.busy();
        let mut re = false;
        let raddr = self.idx % RECORDS;
        let mut lb_raddr = self.lidx;
        let mut lb_we = None;
        let mut insert = false;
        // Pass 1's tail: a usable record into the total and the link buffer.
        if self.s7.v && self.s7.usable {
            self.total += u64::from(self.s7.w);
            let drop =
                self.mutation == Some(IrrMutation::DropLink) && !self.mutated && self.s7.w > 0;
            if drop {
                self.mutated = true;
            } else {
                lb_we = Some((self.lcount, (self.s7.pixel, self.s7.w)));
                self.lcount += 1;
            }
        }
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
                    self.lcount = 0;
                    self.idx = 0;
                    self.out_fg = true;
                    self.out_last = true;
                    if i.enable && self.count > 0 {
                        self.state = State::Sum;
                    } else {
                        self.state = State::End;
                        insert = i.enable;
                    }
                }
            }
            State::Sum => {
                re = true;
                self.idx += 1;
                if self.idx == self.count {
                    self.state = State::Drain;
                }
            }
            State::Drain => {
                if !busy {
                    if self.total == 0 {
                        insert = true;
                        self.out_fg = true;
                        self.out_last = true;
                        self.state = State::End;
                    } else {
                        self.rem = 0;
                        self.quo = 0;
                        self.dc = 0;
                        self.state = State::Div;
                    }
                }
            }
            State::Div => {
                let t = self.total;
                for k in 0..4 {
                    let r = self.rem << 1 | u64::from(self.dc == 0 && k == 3);
                    let ge = r >= t;
                    self.quo = (self.quo << 1 | u64::from(ge)) & ((1 << 44) - 1);
                    self.rem = if ge { r - t } else { r };
                }
                self.lidx = 0;
                lb_raddr = 0;
                if self.dc == DIV_CYCLES - 1 {
                    self.inv = self.quo & ((1 << 41) - 1);
                    self.state = State::LinkEv;
                }
                self.dc += 1;
            }
            State::LinkEv => {
                self.link_out(self.lb_rdata);
                self.out_last = false;
                self.state = State::Link;
                lb_raddr = self.lidx + 1;
            }
            State::Link => {
                if i.out_ready {
                    if self.lidx + 1 == self.lcount {
                        self.out_fg = false;
                        self.out_last = true;
                        self.state = State::End;
                    } else {
                        self.link_out(self.lb_rdata);
                        self.lidx += 1;
                    }
                }
                lb_raddr = self.lidx + 1;
            }
            State::End => {
                if i.out_ready {
                    self.state = State::Idle;
                }
            }
        }
        // The memories (read-first) and the pipeline registers.
        if re {
            self.rdata = self.mem[raddr];
        }
        self.lb_rdata = self.lbuf[lb_raddr % RECORDS];
        if let Some((a, e)) = lb_we {
            self.lbuf[a % RECORDS] = e;
        }
        if insert && self.count < RECORDS {
            self.mem[self.count] = Slot {
                x: self.qx,
                n: self.qn,
                r: self.qr,
                pixel: self.qpixel,
            };
            self.count += 1;
        }
        self.rv = re;
        (self.s1, self.s2, self.s3, self.s4) = (s1, s2, s3, s4);
        (self.s5, self.s6, self.s7) = (s5, s6, s7);
    }
}

/// The block as a top of its own (`pm_ctrl_irr_cache`).
pub struct CtrlIrrCache {
    pub h: IrrCachePorts,
    pub unit: IrrCache,
}

crate::ports! {
    /// Ports of `pm_ctrl_irr_cache`, shared by the model and the stimulus.
    pub struct IrrCachePorts {
        rst_ni: input(1),
        cfg_enable_i: input(1),
        cfg_eps_max_i: input(20),
        cfg_kinv_i: input(33),
        clear_i: input(1),
        q_valid_i: input(1),
        q_ready_o: output(1),
        q_pixel_i: input(8).handshake("q_valid_i", Some("q_ready_o")),
        q_x_i: input(48).handshake("q_valid_i", Some("q_ready_o")),
        q_n_i: input(32).handshake("q_valid_i", Some("q_ready_o")),
        q_r_i: input(16).handshake("q_valid_i", Some("q_ready_o")),
        out_valid_o: output(1),
        out_ready_i: input(1),
        out_last_o: output(1).handshake("out_valid_o", Some("out_ready_i")),
        out_fg_o: output(1).handshake("out_valid_o", Some("out_ready_i")),
        out_rec_o: output(8).handshake("out_valid_o", Some("out_ready_i")),
        out_w_o: output(16).handshake("out_valid_o", Some("out_ready_i")),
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
        CtrlIrrCache {
            h: IrrCachePorts::new(),
            unit: IrrCache::new(),
        }
    }
}

impl CycleModel for CtrlIrrCache {
    fn top(&self) -> &str {
        "pm_ctrl_irr_cache"
    }
    fn ports(&self) -> &PortMap {
        &self.h.map
    }
    fn eval(&mut self, inp: &[u32], out: &mut [u32]) {
        if self.h.rst_ni.get(inp) == 0 {
            self.unit.reset();
        }
        let (h, u) = (&self.h, &self.unit);
        h.q_ready_o.set(out, u64::from(u.q_ready()));
        h.out_valid_o.set(out, u64::from(u.out_valid()));
        h.out_last_o.set(out, u64::from(u.out_last));
        h.out_fg_o.set(out, u64::from(u.out_fg));
        h.out_rec_o.set(out, u64::from(u.out_rec));
        h.out_w_o.set(out, u64::from(u.out_w));
    }
    fn tick(&mut self, inp: &[u32]) {
        if self.h.rst_ni.get(inp) == 0 {
            self.unit.reset();
            return;
        }
        let h = &self.h;
        let x = h.q_x_i.get(inp);
        let n = h.q_n_i.get(inp);
        let i = IrrCacheIn {
            enable: h.cfg_enable_i.get(inp) == 1,
            eps_max: h.cfg_eps_max_i.get(inp) as u32,
            kinv: h.cfg_kinv_i.get(inp),
            clear: h.clear_i.get(inp) == 1,
            q_valid: h.q_valid_i.get(inp) == 1,
            q_pixel: h.q_pixel_i.get(inp) as u8,
            q_x: QPos {
                x: x as u16,
                y: (x >> 16) as u16,
                z: (x >> 32) as u16,
            },
            q_n: QDir {
                theta: n as u16,
                phi: (n >> 16) as u16,
            },
            q_r: h.q_r_i.get(inp) as u16,
            out_ready: h.out_ready_i.get(inp) == 1,
        };
        self.unit.tick(&i);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::controller::datapath::{ic_lookup, CtrlConfig, HwRecord};
    use crate::num::Fp16;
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
