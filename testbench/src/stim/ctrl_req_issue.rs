//! Stimulus of `rtl/pm_ctrl_req_issue.sv` (cycle model `pm_model::hw::ctrl_req_issue`, test
//! `tests/ctrl_req_issue.rs`): central-table pixels as Table 7.2 packets (some without a hit,
//! some with an infinite `W_acc` channel or a viewing direction on the pole), fed in bursts
//! and gaps, the gatherer's `ready` with free / slow / stalled phases, the caustic and IS/Ravg
//! switches in every combination. The scoreboard builds each Table 7.4 request as the golden
//! model does (`render/link.rs`: the packet decoded, the request encoded from the decoded
//! values) and compares it with the bus word.

use super::common::{Producer, ReadyPattern, RESET_CYCLES};
use super::ctrl_tile_store::{random_eye, words_of};
use crate::harness::lockstep::Stimulus;
use pm_model::controller::packets::{CausticRequest, GatherRequest, IsRavgRequest};
use pm_model::hw::ctrl_req_issue::ReqIssuePorts;
use pm_model::num::{Fp16, QDir};
use pm_model::packet::{Family, PixelOffset};
use pm_model::params::Params;
use pm_model::ray_caster::packets::EyeResult;
use pm_model::render::rgb16;
use pm_model::sim::PortMap;
use rand::{Rng, SeedableRng};
use rand_pcg::Pcg64;
use std::collections::VecDeque;

/// Configuration of [`ReqIssueStim`].
#[derive(Clone, Debug)]
pub struct ReqIssueStimCfg {
    pub seed: u64,
    pub pixels: u32,
    pub caustic: bool,
    pub is: bool,
    /// No hit with chance 1/`miss_every` (0: every pixel hits).
    pub miss_every: u32,
    pub drain: ReadyPattern,
    /// Break the protocol at the first refused pixel from this cycle on: change the word on
    /// offer (the RTL's `m_px_stable` must fire).
    pub violate_from: Option<u64>,
}

impl ReqIssueStimCfg {
    pub fn new(seed: u64, pixels: u32) -> Self {
        ReqIssueStimCfg {
            seed,
            pixels,
            caustic: true,
            is: true,
            miss_every: 4,
            drain: ReadyPattern::new(300, 2),
            violate_from: None,
        }
    }
}

/// The Table 7.4 requests the golden model sends for pixel `e`, as bus words.
pub fn golden_requests(e: &EyeResult, caustic: bool, is: bool) -> Vec<Vec<u32>> {
    let params = &Params::HARDWARE;
    let mut out = Vec::new();
    if !e.hit {
        return out;
    }
    let w = |r: GatherRequest| {
        r.encode(params)
            .expect("requests encode")
            .as_raw_slice()
            .to_vec()
    };
    if caustic {
        let w_acc = glam::DVec3::new(e.w_acc.r.to_f64(), e.w_acc.g.to_f64(), e.w_acc.b.to_f64());
        out.push(w(GatherRequest::Caustic(CausticRequest {
            tag: e.tag,
            ofs: e.ofs,
            x: e.x,
            omega_o: QDir::encode(e.omega_o.decode()).expect("a decoded direction encodes"),
            w_acc: rgb16(w_acc),
            f_p: e.f_p,
        })));
    }
    if is {
        out.push(w(GatherRequest::IsRavg(IsRavgRequest {
            tag: e.tag,
            ofs: e.ofs,
            x: e.x,
            n: e.n,
        })));
    }
    out
}

/// Pixels into `pm_ctrl_req_issue`, requests out and checked.
pub struct ReqIssueStim {
    c: ReqIssueStimCfg,
    rng: Pcg64,
    h: ReqIssuePorts,
    px: Producer,
    sent_pixels: u32,
    expect: VecDeque<Vec<u32>>,
    pending: Option<EyeResult>,
    drove_ready: bool,
    burst: u32,
    /// Replaying a recording: the pixels' Table 7.2 words still to send.
    replay: Option<VecDeque<Vec<u32>>>,
    idle_cycles: u64,
    pub requests: u64,
    pub caustic: u64,
    /// The cycle whose input broke the protocol, if it was.
    pub violated: Option<u64>,
    pub wrong: Vec<String>,
}

impl ReqIssueStim {
    pub fn new(ports: &PortMap, c: ReqIssueStimCfg) -> Self {
        let h = ReqIssuePorts::new();
        debug_assert_eq!(&*h.map, ports);
        ReqIssueStim {
            px: Producer::on(h.px_valid_i, h.px_ready_o, Some(h.px_i)),
            h,
            rng: Pcg64::seed_from_u64(c.seed),
            sent_pixels: 0,
            expect: VecDeque::new(),
            pending: None,
            drove_ready: false,
            burst: 0,
            replay: None,
            idle_cycles: 0,
            requests: 0,
            caustic: 0,
            violated: None,
            wrong: Vec::new(),
            c,
        }
    }

    /// Replay recorded pixels (Table 7.2 words, in order) and expect the recorded requests
    /// (`ctrl_to_pg` bus words, in order).
    pub fn replay(
        ports: &PortMap,
        mut c: ReqIssueStimCfg,
        pixels: Vec<Vec<u32>>,
        requests: Vec<Vec<u32>>,
    ) -> Self {
        c.pixels = pixels.len() as u32;
        let mut s = Self::new(ports, c);
        s.replay = Some(pixels.into());
        s.expect = requests.into();
        s
    }

    fn pixel(&mut self) -> EyeResult {
        let k = self.sent_pixels;
        let ofs = PixelOffset {
            xo: (k % 16) as u8,
            yo: (k / 16 % 16) as u8,
        };
        let tag = k / 256 % 2 == 1;
        let r = &mut self.rng;
        let mut e = random_eye(r, tag, ofs, self.c.miss_every);
        match r.random_range(0..6) {
            0 => e.omega_o.theta = 0,
            1 => e.w_acc.g = Fp16::from_bits(0x7c00),
            _ => {}
        }
        e
    }
}

impl Stimulus for ReqIssueStim {
    fn drive(&mut self, cycle: u64, prev_out: &[u32], inp: &mut [u32]) {
        let h = self.h.clone();
        h.rst_ni.set(inp, (cycle >= RESET_CYCLES) as u64);
        h.cfg_caustic_i.set(inp, self.c.caustic as u64);
        h.cfg_is_i.set(inp, self.c.is as u64);
        self.idle_cycles += 1;
        let live = cycle > RESET_CYCLES;
        if live {
            if self.px.refused(prev_out)
                && self.violated.is_none()
                && self.c.violate_from.is_some_and(|v| cycle >= v)
            {
                self.px.corrupt();
                self.violated = Some(cycle);
            }
            let was = !self.px.idle();
            self.px.observe(prev_out);
            if was && self.px.idle() {
                if let Some(e) = self.pending.take() {
                    self.expect
                        .extend(golden_requests(&e, self.c.caustic, self.c.is));
                }
                self.idle_cycles = 0;
            }
            if self.drove_ready && h.req_valid_o.get(prev_out) == 1 {
                let got = h.req_o.words(prev_out).to_vec();
                match self.expect.pop_front() {
                    Some(w) if w == got => {}
                    w => {
                        if self.wrong.len() < 8 {
                            self.wrong
                                .push(format!("cycle {cycle}: got {got:x?}, expected {w:x?}"));
                        }
                    }
                }
                self.requests += 1;
                self.caustic += u64::from(got[0] >> 1 & 1 == 0);
                self.idle_cycles = 0;
            }
        }
        // Bursts of back-to-back pixels between gaps.
        if live && self.px.idle() && self.sent_pixels < self.c.pixels {
            if self.burst == 0 && self.rng.random_range(0..8) == 0 {
                self.burst = self.rng.random_range(1..40);
            }
            if self.burst > 0 {
                self.burst -= 1;
                if let Some(r) = &mut self.replay {
                    self.px.offer(r.pop_front().expect("pixels left to replay"));
                } else {
                    let e = self.pixel();
                    self.px.offer(words_of(&e));
                    self.pending = Some(e);
                }
                self.sent_pixels += 1;
            }
        }
        self.px.drive(inp);
        let ready = live && self.c.drain.next(&mut self.rng);
        h.req_ready_i.set(inp, ready as u64);
        self.drove_ready = ready;
    }

    fn finished(&self) -> Option<String> {
        if self.sent_pixels == self.c.pixels && self.px.idle() && self.expect.is_empty() {
            return Some(format!(
                "{} pixels, {} requests ({} caustic)",
                self.sent_pixels, self.requests, self.caustic
            ));
        }
        (self.idle_cycles > 20 * self.c.drain.max_stall + 10_000).then(|| {
            format!(
                "watchdog: no handshake for {} cycles ({} of {} pixels)",
                self.idle_cycles, self.sent_pixels, self.c.pixels
            )
        })
    }
}
