//! Cycle model of `rtl/pm_pg_queues.sv` (with parameters; `hw::pg_queues_legacy` is the
//! same block with the policy before issue 10, `rtl/pm_pg_queues_legacy.sv`): the photon gatherer's 17 hashed final-gather queues, its
//! caustic and IS/Ravg queues, and the queue selector (seed section 7.3.4, Figure 7.3; rules
//! in docs/gatherer.md, "Queues" and "Selector"). Register for register: the two 1R1W arrays
//! with their read registers ([`Ram`]), per-queue `rptr_q`/`wptr_q`/`cnt_q`, `sel_q`,
//! `sel_valid_q`, `flush_q`, the bypass registers `fg_byp_q`/`fg_bdata_q` and
//! `cis_byp_q`/`cis_bdata_q`. Ports declared once in [`PgQueuesPorts`]; stimulus
//! `testbench/src/stim/pg_queues.rs`, lockstep test `testbench/tests/pg_queues.rs`, which also
//! checks the service order against the untimed reference
//! [`HashedQueues`](crate::gatherer::queues::HashedQueues). The gatherer top
//! (`hw::photon_gatherer`) instantiates it as an [`Instance`](crate::sim::Instance).

use crate::catalog;
use crate::gatherer::hash::queue_of;
use crate::gatherer::queues::QueuePolicy;
use crate::num::QPos;
use crate::params::{Params, CIS_QUEUE_SLOTS, FG_QUEUES, QUEUE_SLOTS};
use crate::sim::{get_bits, CycleModel, PortKind, PortMap, TraceSignal};

/// Width of the rc_fg_hit packet (Table 7.3).
pub const RC_FG_HIT_W: usize = 202;
/// Width of the pg_req bus (Table 7.4).
pub const PG_REQ_W: usize = 218;
/// Width of a job word: the wider of the two.
pub const JOB_W: usize = if RC_FG_HIT_W > PG_REQ_W {
    RC_FG_HIT_W
} else {
    PG_REQ_W
};
/// `u32` words of a job.
pub const JOB_WORDS: usize = JOB_W.div_ceil(32);
/// Bits of each queue's fill on `counts_o`.
pub const COUNT_W: usize = 8;
/// Bit of the pg_req type code (0 caustic, 1 IS/Ravg).
const PG_REQ_TYPE_LSB: usize = 1;
/// Bit offset of `y` in rc_fg_hit.
const FG_Y_OFFSET: usize = 10;

/// What a job asks a photon processor for (`job_kind`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord, serde::Serialize)]
#[repr(u8)]
pub enum JobKind {
    /// Table 7.3 rc_fg_hit.
    FinalGather = 0,
    /// Table 7.4 caustic request.
    Caustic = 1,
    /// Table 7.4 IS/Ravg request.
    IsRavg = 2,
}

/// Geometry of the queues (the RTL's parameters `NumFg`, `FgSlots`, `CisSlots`).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct QueueGeometry {
    pub fg_queues: usize,
    pub fg_slots: usize,
    pub cis_slots: usize,
}

impl QueueGeometry {
    /// As built: params.rs.
    pub const HARDWARE: QueueGeometry = QueueGeometry {
        fg_queues: FG_QUEUES,
        fg_slots: QUEUE_SLOTS,
        cis_slots: CIS_QUEUE_SLOTS,
    };
    /// Queues in all: the hashed ones, caustic, IS/Ravg.
    pub fn queues(&self) -> usize {
        self.fg_queues + 2
    }
    /// Entries of the final-gather array (`NumFg * FgSlots`).
    pub fn fg_depth(&self) -> usize {
        self.fg_queues * self.fg_slots
    }
    /// Entries of the caustic and IS/Ravg array (`2 * CisSlots`).
    pub fn cis_depth(&self) -> usize {
        2 * self.cis_slots
    }
}

/// Bits of the selector index for `queues` queues.
pub fn sel_width(queues: usize) -> usize {
    (usize::BITS - (queues - 1).leading_zeros()) as usize
}

crate::ports! {
    /// Ports of `pm_pg_queues` (and `pm_pg_queues_legacy`) with geometry `geo`.
    pub struct PgQueuesPorts(geo: QueueGeometry) {
        rst_ni: input(1),
        cfg_reorder_i: input(1),
        fg_valid_i: input(1),
        fg_ready_o: output(1),
        fg_i: input(RC_FG_HIT_W)
            .kind(PortKind::Packet("rc_fg_hit"))
            .handshake("fg_valid_i", Some("fg_ready_o")),
        req_valid_i: input(1),
        req_ready_o: output(1),
        req_i: input(PG_REQ_W)
            .kind(PortKind::Packet("pg_req"))
            .handshake("req_valid_i", Some("req_ready_o")),
        tile_end_valid_i: input(1),
        tile_end_ready_o: output(1),
        job_valid_o: output(1),
        job_ready_i: input(1),
        job_kind_o: output(2).handshake("job_valid_o", Some("job_ready_i")),
        job_bits_o: output(JOB_W).handshake("job_valid_o", Some("job_ready_i")),
        counts_o: output(geo.queues() * COUNT_W),
        sel_valid_o: output(1),
        sel_o: output(sel_width(geo.queues())),
        flush_o: output(1),
    }
}

/// A registered-read, read-first memory with one write and one read port and no reset of its
/// contents or of its read register: the contract of `pm_sram_1r1w`, in whose style the RTL's
/// two arrays are written until that primitive is on main. Contents start zeroed, as in the
/// Verilated RTL (`--x-initial 0`); no caller relies on it.
#[derive(Clone, Debug)]
struct Ram {
    words: usize,
    mem: Vec<u32>,
    rdata: Vec<u32>,
}

impl Ram {
    fn new(width: usize, depth: usize) -> Self {
        let words = width.div_ceil(32);
        Ram {
            words,
            mem: vec![0; words * depth],
            rdata: vec![0; words],
        }
    }

    /// The read register (`rdata_o`).
    #[inline]
    fn rdata(&self) -> &[u32] {
        &self.rdata
    }

    /// The clock edge: the read samples the array before the write lands (read-first).
    #[inline]
    fn clock(&mut self, write: Option<(usize, &[u32])>, read: Option<usize>) {
        let w = self.words;
        if let Some(a) = read {
            self.rdata.copy_from_slice(&self.mem[a * w..(a + 1) * w]);
        }
        if let Some((a, d)) = write {
            self.mem[a * w..(a + 1) * w].copy_from_slice(&d[..w]);
        }
    }
}

/// Deliberate deviations from the RTL, to prove that lockstep and the reference catch a wrong
/// selector.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum QueuesMutation {
    /// Ties between equally full final-gather queues go to the highest index.
    TieToHighest,
}

/// The combinational values of one cycle (the RTL's `always_comb` and `assign`s), from the
/// registers and the inputs.
#[derive(Clone, Copy, Debug)]
struct Comb {
    fg_tgt: usize,
    req_tgt: usize,
    fg_ready: bool,
    req_ready: bool,
    te_ready: bool,
    fg_push: bool,
    req_push: bool,
    job_valid: bool,
    job_hs: bool,
    fg_any: bool,
    sel_d: usize,
    sel_valid_d: bool,
}

/// The queues and selector (`pm_pg_queues` with parameters `geo` and `policy`).
#[derive(Clone, Debug)]
pub struct PgQueues {
    /// The port handles (public so that parents and stimuli share them).
    pub p: PgQueuesPorts,
    top: &'static str,
    geo: QueueGeometry,
    policy: QueuePolicy,
    fg_mem: Ram,
    cis_mem: Ram,
    rptr: Vec<usize>,
    wptr: Vec<usize>,
    cnt: Vec<usize>,
    sel: usize,
    sel_valid: bool,
    flush: bool,
    fg_byp: bool,
    fg_bdata: [u32; JOB_WORDS],
    cis_byp: bool,
    cis_bdata: [u32; JOB_WORDS],
    zero: [u32; JOB_WORDS],
    /// Deliberate model bug for mutation tests (never set outside them).
    pub mutation: Option<QueuesMutation>,
}

impl PgQueues {
    /// `pm_pg_queues` as built: params.rs geometry, the chapter's policy.
    pub fn new() -> Self {
        Self::with(QueueGeometry::HARDWARE, QueuePolicy::CHAPTER)
    }

    /// The block with parameters `geo` and `policy`. The hash (hash.rs) is defined for
    /// [`FG_QUEUES`] queues; slots must fit the 8-bit fills and be at least 2 (the RTL's
    /// pointers).
    pub fn with(geo: QueueGeometry, policy: QueuePolicy) -> Self {
        check_layout().expect("packet layout");
        assert!(
            geo.fg_queues == FG_QUEUES,
            "the hash is defined for FG_QUEUES queues"
        );
        assert!((2..256).contains(&geo.fg_slots) && (2..256).contains(&geo.cis_slots));
        let n = geo.queues();
        PgQueues {
            p: PgQueuesPorts::new(geo),
            top: if policy == QueuePolicy::LEGACY {
                "pm_pg_queues_legacy"
            } else {
                "pm_pg_queues"
            },
            geo,
            policy,
            fg_mem: Ram::new(RC_FG_HIT_W, geo.fg_depth()),
            cis_mem: Ram::new(PG_REQ_W, geo.cis_depth()),
            rptr: vec![0; n],
            wptr: vec![0; n],
            cnt: vec![0; n],
            sel: 0,
            sel_valid: false,
            flush: false,
            fg_byp: false,
            fg_bdata: [0; JOB_WORDS],
            cis_byp: false,
            cis_bdata: [0; JOB_WORDS],
            zero: [0; JOB_WORDS],
            mutation: None,
        }
    }

    pub fn geometry(&self) -> QueueGeometry {
        self.geo
    }

    pub fn policy(&self) -> QueuePolicy {
        self.policy
    }

    /// Asynchronous reset: pointers, fills, selection, flush, bypass flags; not the arrays,
    /// their read registers or the bypass data.
    fn reset(&mut self) {
        self.rptr.iter_mut().for_each(|x| *x = 0);
        self.wptr.iter_mut().for_each(|x| *x = 0);
        self.cnt.iter_mut().for_each(|x| *x = 0);
        self.sel = 0;
        self.sel_valid = false;
        self.flush = false;
        self.fg_byp = false;
        self.cis_byp = false;
    }

    fn qc(&self) -> usize {
        self.geo.fg_queues
    }
    fn qi(&self) -> usize {
        self.geo.fg_queues + 1
    }
    #[inline]
    fn slots(&self, q: usize) -> usize {
        if q < self.geo.fg_queues {
            self.geo.fg_slots
        } else {
            self.geo.cis_slots
        }
    }

    /// The queue a final-gather word goes to.
    #[inline]
    pub fn fg_target(&self, reorder: bool, fg: &[u32]) -> usize {
        if !reorder {
            return 0;
        }
        let c = |k: usize| get_bits(fg, FG_Y_OFFSET + 16 * k, 16) as u16;
        queue_of(QPos {
            x: c(0),
            y: c(1),
            z: c(2),
        })
    }

    /// The queue a controller request goes to.
    #[inline]
    pub fn req_target(&self, req: &[u32]) -> usize {
        if req[0] >> PG_REQ_TYPE_LSB & 1 == 1 {
            self.qi()
        } else {
            self.qc()
        }
    }

    /// Fill of queue `k` (`cnt_q`).
    #[inline]
    pub fn count(&self, k: usize) -> usize {
        self.cnt[k]
    }
    /// (`sel_valid_q`, `sel_q`).
    pub fn sel(&self) -> (bool, usize) {
        (self.sel_valid, self.sel)
    }
    /// `flush_q`.
    pub fn flushing(&self) -> bool {
        self.flush
    }
    /// `job_valid_o` (state only).
    #[inline]
    pub fn job_valid(&self) -> bool {
        self.sel_valid && self.cnt[self.sel] != 0
    }
    /// `job_kind_o`.
    #[inline]
    pub fn job_kind(&self) -> JobKind {
        if !self.job_valid() || self.sel < self.qc() {
            JobKind::FinalGather
        } else if self.sel == self.qc() {
            JobKind::Caustic
        } else {
            JobKind::IsRavg
        }
    }
    /// `job_bits_o`: the selected head (the bypass word or the array's read register), zero
    /// while no job is offered.
    #[inline]
    pub fn job_bits(&self) -> &[u32] {
        if !self.job_valid() {
            &self.zero
        } else if self.sel >= self.qc() {
            if self.cis_byp {
                &self.cis_bdata
            } else {
                self.cis_mem.rdata()
            }
        } else if self.fg_byp {
            &self.fg_bdata
        } else {
            self.fg_mem.rdata()
        }
    }

    /// The selector's pick from the current fills: the fullest final-gather queue (lowest
    /// index on ties), else the fuller of caustic and IS/Ravg (caustic on ties); `(0, false)`
    /// if every queue is empty.
    fn pick(&self) -> (usize, bool) {
        let tie_high = self.mutation == Some(QueuesMutation::TieToHighest);
        let (mut best, mut pick) = (0, None);
        for (i, &c) in self.cnt[..self.geo.fg_queues].iter().enumerate() {
            if c > best || (tie_high && c == best && c != 0) {
                best = c;
                pick = Some(i);
            }
        }
        if let Some(p) = pick {
            return (p, true);
        }
        let (c, s) = (self.cnt[self.qc()], self.cnt[self.qi()]);
        if c != 0 && c >= s {
            (self.qc(), true)
        } else if s != 0 {
            (self.qi(), true)
        } else {
            (0, false)
        }
    }

    #[inline]
    fn comb(&self, inp: &[u32]) -> Comb {
        let p = &self.p;
        let fg_tgt = self.fg_target(p.cfg_reorder_i.bit(inp), p.fg_i.words(inp));
        let req_tgt = self.req_target(p.req_i.words(inp));
        let full = |q: usize| self.cnt[q] == self.slots(q);
        let fg_ready = !self.flush && !full(fg_tgt);
        let req_ready = !full(req_tgt);
        let job_valid = self.job_valid();
        let job_hs = job_valid && p.job_ready_i.bit(inp);
        let fg_any = self.cnt[..self.geo.fg_queues].iter().any(|&c| c != 0);
        let sel_is_cis = self.sel >= self.qc();
        let (mut sel_d, mut sel_valid_d) = (self.sel, self.sel_valid);
        if !job_valid || (self.policy.cis_preempt && job_hs && sel_is_cis && fg_any) {
            (sel_d, sel_valid_d) = self.pick();
        }
        Comb {
            fg_tgt,
            req_tgt,
            fg_ready,
            req_ready,
            te_ready: !self.policy.tile_flush || (self.flush && !fg_any),
            fg_push: p.fg_valid_i.bit(inp) && fg_ready,
            req_push: p.req_valid_i.bit(inp) && req_ready,
            job_valid,
            job_hs,
            fg_any,
            sel_d,
            sel_valid_d,
        }
    }

    #[inline]
    fn advance(&self, q: usize, ptr: usize) -> usize {
        if ptr == self.slots(q) - 1 {
            0
        } else {
            ptr + 1
        }
    }

    /// Register values for waveforms: (`sel_q`, `sel_valid_q`, `flush_q`, `fg_byp_q`,
    /// `cis_byp_q`).
    pub fn regs(&self) -> (usize, bool, bool, bool, bool) {
        (
            self.sel,
            self.sel_valid,
            self.flush,
            self.fg_byp,
            self.cis_byp,
        )
    }
}

impl Default for PgQueues {
    fn default() -> Self {
        Self::new()
    }
}

/// Clear the bits of `w` at and above `width`.
pub fn mask_to(w: &mut [u32], width: usize) {
    for (k, x) in w.iter_mut().enumerate() {
        let lo = k * 32;
        if lo >= width {
            *x = 0;
        } else if width - lo < 32 {
            *x &= (1u32 << (width - lo)) - 1;
        }
    }
}

/// The hard-coded offsets above disagree with the packet catalogue ([`check_layout`]).
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum QueuesLayoutError {
    /// The catalogue lacks a packet, bus or field the queues read.
    #[error("no {0} in the packet catalogue")]
    Missing(&'static str),
    /// A packet or bus whose width or field offset is not the queues' constant.
    #[error("{packet}: {bits} bits, {field} at {offset}")]
    Mismatch {
        packet: &'static str,
        bits: usize,
        field: &'static str,
        offset: usize,
    },
}

/// Check, once, that the hard-coded offsets above agree with the packet catalogue.
pub fn check_layout() -> Result<(), QueuesLayoutError> {
    use QueuesLayoutError::{Mismatch, Missing};
    let p = Params::HARDWARE;
    let hit = catalog::find(&p, "rc_fg_hit").ok_or(Missing("rc_fg_hit"))?;
    let y = hit.field("y").ok_or(Missing("rc_fg_hit.y"))?;
    let req = catalog::buses(&p)
        .into_iter()
        .find(|b| b.name == "pg_req")
        .ok_or(Missing("pg_req bus"))?;
    if hit.bits != RC_FG_HIT_W || y.offset != FG_Y_OFFSET || y.width != 48 {
        return Err(Mismatch {
            packet: "rc_fg_hit",
            bits: hit.bits,
            field: "y",
            offset: y.offset,
        });
    }
    if req.bits != PG_REQ_W || req.type_offset != PG_REQ_TYPE_LSB || req.type_width != 1 {
        return Err(Mismatch {
            packet: "pg_req",
            bits: req.bits,
            field: "type",
            offset: req.type_offset,
        });
    }
    Ok(())
}

impl CycleModel for PgQueues {
    fn top(&self) -> &str {
        self.top
    }
    fn ports(&self) -> &PortMap {
        &self.p.map
    }
    #[inline]
    fn eval(&mut self, inp: &[u32], out: &mut [u32]) {
        if !self.p.rst_ni.bit(inp) {
            self.reset();
        }
        let c = self.comb(inp);
        let p = &self.p;
        p.fg_ready_o.set(out, c.fg_ready as u64);
        p.req_ready_o.set(out, c.req_ready as u64);
        p.tile_end_ready_o.set(out, c.te_ready as u64);
        p.job_valid_o.set(out, c.job_valid as u64);
        p.job_kind_o.set(out, self.job_kind() as u64);
        p.job_bits_o.words_mut(out).copy_from_slice(self.job_bits());
        let counts = p.counts_o.words_mut(out);
        counts.iter_mut().for_each(|w| *w = 0);
        for (k, &n) in self.cnt.iter().enumerate() {
            let bit = k * COUNT_W;
            counts[bit / 32] |= (n as u32) << (bit % 32);
        }
        p.sel_valid_o.set(out, self.sel_valid as u64);
        p.sel_o.set(out, self.sel as u64);
        p.flush_o.set(out, self.flush as u64);
    }
    /// The clock edge. The arrays and the bypass data have no reset: while the reset is held
    /// every queue looks empty, so an offered word is still written where its queue's write
    /// pointer (0) names, as in the RTL.
    #[inline]
    fn tick(&mut self, inp: &[u32]) {
        let in_reset = !self.p.rst_ni.bit(inp);
        if in_reset {
            self.reset();
        }
        let c = self.comb(inp);
        let (nfg, fs, cs) = (self.geo.fg_queues, self.geo.fg_slots, self.geo.cis_slots);
        // The next cycle's head: the next selection's read pointer after this cycle's pop.
        let rd_adv = c.job_hs && c.sel_d == self.sel;
        let mut rd_ptr = self.rptr[c.sel_d];
        if rd_adv {
            rd_ptr = self.advance(c.sel_d, rd_ptr);
        }
        let fg_raddr = (c.sel_valid_d && c.sel_d < nfg).then(|| c.sel_d * fs + rd_ptr);
        let cis_raddr = (c.sel_valid_d && c.sel_d >= nfg)
            .then(|| if c.sel_d == self.qi() { cs } else { 0 } + rd_ptr);
        let fg_waddr = c.fg_push.then(|| c.fg_tgt * fs + self.wptr[c.fg_tgt]);
        let cis_waddr = c
            .req_push
            .then(|| if c.req_tgt == self.qi() { cs } else { 0 } + self.wptr[c.req_tgt]);
        let fg_byp_d = fg_waddr.is_some() && fg_waddr == fg_raddr;
        let cis_byp_d = cis_waddr.is_some() && cis_waddr == cis_raddr;
        let mut fgw = [0u32; JOB_WORDS];
        fgw.copy_from_slice(self.p.fg_i.words(inp));
        mask_to(&mut fgw, RC_FG_HIT_W);
        let mut rqw = [0u32; JOB_WORDS];
        rqw.copy_from_slice(self.p.req_i.words(inp));
        mask_to(&mut rqw, PG_REQ_W);
        self.fg_mem.clock(fg_waddr.map(|a| (a, &fgw[..])), fg_raddr);
        self.cis_mem
            .clock(cis_waddr.map(|a| (a, &rqw[..])), cis_raddr);
        if fg_byp_d {
            self.fg_bdata = fgw;
        }
        if cis_byp_d {
            self.cis_bdata = rqw;
        }
        if in_reset {
            return;
        }
        // Pointers and fills.
        if c.fg_push {
            let q = c.fg_tgt;
            self.wptr[q] = self.advance(q, self.wptr[q]);
            self.cnt[q] += 1;
        }
        if c.req_push {
            let q = c.req_tgt;
            self.wptr[q] = self.advance(q, self.wptr[q]);
            self.cnt[q] += 1;
        }
        if c.job_hs {
            let q = self.sel;
            self.rptr[q] = self.advance(q, self.rptr[q]);
            self.cnt[q] -= 1;
        }
        if self.policy.tile_flush {
            let te = self.p.tile_end_valid_i.bit(inp);
            if !self.flush && te {
                self.flush = true;
            } else if self.flush && te && !c.fg_any {
                self.flush = false;
            }
        }
        self.sel = c.sel_d;
        self.sel_valid = c.sel_valid_d;
        self.fg_byp = fg_byp_d;
        self.cis_byp = cis_byp_d;
    }
    fn trace_signals(&self) -> Vec<TraceSignal> {
        let s = |p: &str, width| TraceSignal {
            path: p.to_string(),
            width,
        };
        vec![
            s("sel_q", sel_width(self.geo.queues())),
            s("sel_valid_q", 1),
            s("flush_q", 1),
            s("fg_byp_q", 1),
            s("cis_byp_q", 1),
        ]
    }
    fn trace_values(&self, values: &mut Vec<u64>) {
        values.clear();
        let (s, sv, f, fb, cb) = self.regs();
        values.extend([s as u64, sv as u64, f as u64, fb as u64, cb as u64]);
    }
    fn describe(&self) -> String {
        let fills: Vec<String> = self.cnt.iter().map(|c| c.to_string()).collect();
        format!(
            "queue fills [{}] (0..{} hashed, {} caustic, {} IS/Ravg)\nselector: {} queue {}, \
             job offered {}, kind {:?}, flush {}",
            fills.join(" "),
            self.geo.fg_queues - 1,
            self.qc(),
            self.qi(),
            if self.sel_valid { "selected" } else { "none" },
            self.sel,
            self.job_valid(),
            self.job_kind(),
            self.flush,
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sim::Instance;

    #[test]
    fn layout_constants_match_the_catalogue() {
        check_layout().unwrap();
        assert_eq!(sel_width(19), 5);
        assert_eq!(JOB_WORDS, 7);
        assert_eq!(QueueGeometry::HARDWARE.fg_depth(), 2176);
    }

    fn fg_at(x: u16, y: u16, z: u16, id: u32) -> [u32; JOB_WORDS] {
        let mut w = [0u32; JOB_WORDS];
        crate::sim::set_bits(&mut w, FG_Y_OFFSET, 16, x as u64);
        crate::sim::set_bits(&mut w, FG_Y_OFFSET + 16, 16, y as u64);
        crate::sim::set_bits(&mut w, FG_Y_OFFSET + 32, 16, z as u64);
        w[3] = id;
        w
    }

    /// One cycle: drive, evaluate, clock; the job taken in it, if any.
    fn step(
        q: &mut Instance<PgQueues>,
        fg: Option<&[u32]>,
        req: Option<&[u32]>,
        ready: bool,
    ) -> Option<(JobKind, u32)> {
        let p = q.model.p.clone();
        p.rst_ni.set(&mut q.inp, 1);
        p.cfg_reorder_i.set(&mut q.inp, 1);
        p.fg_valid_i.set(&mut q.inp, fg.is_some() as u64);
        if let Some(w) = fg {
            p.fg_i.words_mut(&mut q.inp).copy_from_slice(w);
        }
        p.req_valid_i.set(&mut q.inp, req.is_some() as u64);
        if let Some(w) = req {
            p.req_i.words_mut(&mut q.inp).copy_from_slice(w);
        }
        p.job_ready_i.set(&mut q.inp, ready as u64);
        q.eval();
        let taken = (ready && p.job_valid_o.bit(&q.out)).then(|| {
            let kind = match p.job_kind_o.get(&q.out) {
                0 => JobKind::FinalGather,
                1 => JobKind::Caustic,
                _ => JobKind::IsRavg,
            };
            (kind, p.job_bits_o.words(&q.out)[3])
        });
        q.tick();
        taken
    }

    #[test]
    fn fullest_queue_drains_first_and_a_selected_caustic_queue_drains_until_empty() {
        let mut q = Instance::new(PgQueues::new());
        let s = 1u16 << crate::params::HASH_SHIFT;
        let caustic = [0u32; JOB_WORDS];
        // A caustic request, which is selected alone; then two requests in cell (1,0,0) and
        // one in (0,0,0) arrive while it waits.
        step(&mut q, None, Some(&caustic), false);
        step(&mut q, None, None, false);
        for r in [fg_at(s, 0, 0, 1), fg_at(0, 0, 0, 2), fg_at(s, 0, 0, 3)] {
            step(&mut q, Some(&r), None, false);
        }
        let order: Vec<_> = (0..12)
            .filter_map(|_| step(&mut q, None, None, true))
            .collect();
        use JobKind::*;
        assert_eq!(
            order,
            [
                (Caustic, 0),
                (FinalGather, 1),
                (FinalGather, 3),
                (FinalGather, 2)
            ]
        );
    }

    #[test]
    fn a_word_pushed_into_the_slot_being_read_is_offered_next_cycle_by_the_bypass() {
        let mut q = Instance::new(PgQueues::new());
        let a = fg_at(0, 0, 0, 7);
        let b = fg_at(0, 0, 0, 8);
        step(&mut q, Some(&a), None, false);
        step(&mut q, None, None, false); // selection cycle
                                         // Pop the only word while pushing the next into the same queue: the read of the new
                                         // head slot and the write to it coincide.
        assert_eq!(
            step(&mut q, Some(&b), None, true),
            Some((JobKind::FinalGather, 7))
        );
        assert!(q.model.regs().3, "fg_byp_q set");
        assert_eq!(
            step(&mut q, None, None, true),
            Some((JobKind::FinalGather, 8))
        );
    }
}
