//! Cycle model of `rtl/pm_ctrl_req_issue.sv`, the controller's request issue (seed section
//! 7.3.3; docs/controller.md, tile flow step 2): per hit pixel of the central table, the
//! caustic request and then the importance-sampling/Ravg request (Table 7.4), one held
//! register, valid/ready on both sides. The fields are copied from the pixel's Table 7.2
//! packet by the packet catalogue's layouts (one source of truth), with the golden model's
//! round-trip rules ([`req_w_acc`], [`req_omega_o`]); the functional side is
//! `render/link.rs` (`Link::caustic`, `Link::is_ravg`). Stimulus
//! `testbench/src/stim/ctrl_req_issue.rs`, test `testbench/tests/ctrl_req_issue.rs`.

use crate::controller::packets::{CausticRequest, GatherRequest, IsRavgRequest};
use crate::num::QDir;
use crate::packet::{layout, Family, PacketLayout};
use crate::params::Params;
use crate::ray_caster::packets::EyeResult;
use crate::sim::{get_bits, set_bits, CycleModel, PortMap, TraceSignal};

/// Width of a Table 7.2 packet.
pub fn eye_w() -> usize {
    super::ctrl_tile_store::eye_w()
}

/// Width of the pg_req bus (Table 7.4).
pub fn req_w() -> usize {
    // Computed once: the models call it every cycle.
    static W: std::sync::OnceLock<usize> = std::sync::OnceLock::new();
    *W.get_or_init(|| GatherRequest::bus_width(&Params::HARDWARE))
}

crate::ports! {
    /// Ports of `pm_ctrl_req_issue`.
    pub struct ReqIssuePorts {
        rst_ni: input(1),
        cfg_caustic_i: input(1),
        cfg_is_i: input(1),
        px_valid_i: input(1),
        px_ready_o: output(1),
        px_i: input(eye_w()).handshake("px_valid_i", Some("px_ready_o")),
        req_valid_o: output(1),
        req_ready_i: input(1),
        req_o: output(req_w()).handshake("req_valid_o", Some("req_ready_i")),
    }
}

/// The request's `w_acc` channel for the pixel's: the golden model decodes the packet's
/// binary16 and encodes it again with its saturating encoder, so +inf leaves as 65504.
pub fn req_w_acc(bits: u16) -> u16 {
    if bits == 0x7c00 {
        0x7bff
    } else {
        bits
    }
}

/// The request's `omega_o` for the pixel's: decoded and encoded again by the golden model,
/// which is the identity except on the pole, where the encoder writes phi 0.
pub fn req_omega_o(d: QDir) -> QDir {
    if d.theta == 0 {
        QDir { theta: 0, phi: 0 }
    } else {
        d
    }
}

/// A deliberate model fault, for proving that the lockstep catches it where it first shows.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ReqIssueMutation {
    /// The IS/Ravg request goes before the caustic one.
    SwapOrder,
}

/// Field offsets of the packets involved (from the catalogue).
#[derive(Clone, Debug)]
struct Layouts {
    eye: PacketLayout,
    caus: PacketLayout,
    is: PacketLayout,
}

fn at(l: &PacketLayout, name: &str) -> (usize, usize) {
    let f = l
        .field(name)
        .unwrap_or_else(|| panic!("{}: no field {name}", l.name));
    (f.offset, f.width)
}

/// The block's registers.
#[derive(Clone, Debug)]
pub struct CtrlReqIssue {
    pub p: ReqIssuePorts,
    /// The held pixel's Table 7.2 bits.
    held: Vec<u32>,
    pub caus: bool,
    pub is: bool,
    pub mutation: Option<ReqIssueMutation>,
    l: Layouts,
}

impl Default for CtrlReqIssue {
    fn default() -> Self {
        Self::new()
    }
}

impl CtrlReqIssue {
    pub fn new() -> Self {
        let p = &Params::HARDWARE;
        CtrlReqIssue {
            p: ReqIssuePorts::new(),
            held: vec![0; eye_w().div_ceil(32)],
            caus: false,
            is: false,
            mutation: None,
            l: Layouts {
                eye: layout::<EyeResult>(p),
                caus: layout::<CausticRequest>(p),
                is: layout::<IsRavgRequest>(p),
            },
        }
    }

    fn reset(&mut self) {
        self.held.fill(0);
        self.caus = false;
        self.is = false;
    }

    fn busy(&self) -> bool {
        self.caus || self.is
    }

    fn px_ready(&self, req_ready: bool) -> bool {
        !self.busy() || (req_ready && (self.caus ^ self.is))
    }

    /// The caustic request goes first (unless mutated).
    fn caustic_now(&self) -> bool {
        match self.mutation {
            Some(ReqIssueMutation::SwapOrder) => self.caus && !self.is,
            None => self.caus,
        }
    }

    /// The request on `req_o`.
    pub fn request(&self) -> Vec<u32> {
        let mut o = vec![0u32; req_w().div_ceil(32)];
        let h = &self.held;
        let e = &self.l.eye;
        let copy = |o: &mut Vec<u32>, dst: &PacketLayout, name: &str| {
            let (so, w) = at(e, name);
            let (d, dw) = at(dst, name);
            debug_assert_eq!(w, dw);
            let mut k = 0;
            while k < w {
                let n = (w - k).min(64);
                set_bits(o, d + k, n, get_bits(h, so + k, n));
                k += n;
            }
        };
        let caustic = self.caustic_now();
        let dst = if caustic { &self.l.caus } else { &self.l.is };
        set_bits(&mut o, 0, 1, get_bits(h, 0, 1));
        set_bits(&mut o, at(dst, "type").0, 1, u64::from(!caustic));
        copy(&mut o, dst, "xo_yo");
        copy(&mut o, dst, "x");
        if caustic {
            copy(&mut o, dst, "f_p");
            let (wo, _) = at(e, "w_acc");
            let (wd, _) = at(dst, "w_acc");
            for c in 0..3 {
                let v = get_bits(h, wo + 16 * c, 16) as u16;
                set_bits(&mut o, wd + 16 * c, 16, u64::from(req_w_acc(v)));
            }
            let (so, _) = at(e, "omega_o");
            let (d, _) = at(dst, "omega_o");
            let om = req_omega_o(QDir {
                theta: get_bits(h, so, 16) as u16,
                phi: get_bits(h, so + 16, 16) as u16,
            });
            set_bits(&mut o, d, 16, u64::from(om.theta));
            set_bits(&mut o, d + 16, 16, u64::from(om.phi));
        } else {
            copy(&mut o, dst, "n");
        }
        o
    }
}

impl CycleModel for CtrlReqIssue {
    fn top(&self) -> &str {
        "pm_ctrl_req_issue"
    }
    fn ports(&self) -> &PortMap {
        &self.p.map
    }
    fn eval(&mut self, inp: &[u32], out: &mut [u32]) {
        if !self.p.rst_ni.bit(inp) {
            self.reset();
        }
        let p = &self.p;
        p.px_ready_o
            .set(out, u64::from(self.px_ready(p.req_ready_i.bit(inp))));
        p.req_valid_o.set(out, u64::from(self.busy()));
        let r = self.request();
        p.req_o.words_mut(out).copy_from_slice(&r);
    }
    fn tick(&mut self, inp: &[u32]) {
        if !self.p.rst_ni.bit(inp) {
            self.reset();
            return;
        }
        let p = self.p.clone();
        let req_ready = p.req_ready_i.bit(inp);
        let px_fire = p.px_valid_i.bit(inp) && self.px_ready(req_ready);
        if self.busy() && req_ready {
            if self.caustic_now() {
                self.caus = false;
            } else {
                self.is = false;
            }
        }
        if px_fire {
            let w = p.px_i.words(inp);
            self.held.copy_from_slice(w);
            let hit = get_bits(w, at(&self.l.eye, "flags").0, 1) == 1;
            self.caus = p.cfg_caustic_i.bit(inp) && hit;
            self.is = p.cfg_is_i.bit(inp) && hit;
        }
    }
    fn trace_signals(&self) -> Vec<TraceSignal> {
        let s = |p: &str| TraceSignal {
            path: p.to_string(),
            width: 1,
        };
        vec![s("caus_q"), s("is_q")]
    }
    fn trace_values(&self, values: &mut Vec<u64>) {
        values.clear();
        values.extend([u64::from(self.caus), u64::from(self.is)]);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The round-trip rules are the golden model's: `QDir::encode(d.decode())` and the
    /// saturating binary16 encoder, over every theta code (a few phi each) and every phi code
    /// (a few theta each), and every binary16 weight.
    #[test]
    fn round_trip_rules_match_the_golden_encoders() {
        let check = |d: QDir| {
            let back = QDir::encode(d.decode()).unwrap();
            assert_eq!(req_omega_o(d), back, "{d:?}");
        };
        for theta in 0..=u16::MAX {
            for phi in [0u16, 1, 0x3fff, 0x4000, 0x8000, 0xc001, 0xffff, theta] {
                check(QDir { theta, phi });
            }
        }
        for phi in 0..=u16::MAX {
            for theta in [0u16, 1, 2, 0x8000, 0xfffe, 0xffff, phi] {
                check(QDir { theta, phi });
            }
        }
        for b in 0..0x7c01u16 {
            let x = crate::num::Fp16::from_bits(b);
            let back = crate::render::rgb16(glam::DVec3::splat(x.to_f64()));
            assert_eq!(req_w_acc(b), back.r.to_bits(), "{b:#x}");
        }
    }
}
