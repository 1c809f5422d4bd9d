//! Cycle model of `rtl/pm_pg_queues.sv`: the photon gatherer's 17 hashed final-gather queues,
//! its caustic and IS/Ravg queues, and the queue selector (seed section 7.3.4, Figure 7.3;
//! rules in docs/gatherer.md, "Queues" and "Selector"). Registers mirror the RTL's: one
//! [`Fifo`] instance per `pm_fifo`, `sel_q`, `sel_valid_q`, `flush_q`.
//!
//! [`QueuesCore`] is the block itself, driven by plain values (the top's model composes it);
//! [`PgQueues`] wraps it as a [`CycleModel`] with the RTL module's ports.

use crate::catalog;
use crate::gatherer::hash::queue_of;
use crate::hw::fifo::Fifo;
use crate::num::QPos;
use crate::params::{Params, CIS_QUEUE_SLOTS, FG_QUEUES, QUEUE_SLOTS};
use crate::sim::{
    get_bits, CycleModel, Instance, Port, PortHandle, PortKind, PortMap, TraceSignal,
};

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

/// Geometry of the queues (the RTL's parameters).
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
}

/// Inputs of the block in one cycle.
#[derive(Clone, Copy, Debug)]
pub struct QueuesIn<'a> {
    pub reorder: bool,
    pub fg_valid: bool,
    pub fg: &'a [u32],
    pub req_valid: bool,
    pub req: &'a [u32],
    pub tile_end_valid: bool,
    pub job_ready: bool,
}

/// The queues and selector.
#[derive(Clone, Debug)]
pub struct QueuesCore {
    geo: QueueGeometry,
    /// The `pm_fifo` instances; their output buffers are kept evaluated (a FIFO's outputs
    /// depend on its registers only).
    q: Vec<Instance<Fifo>>,
    sel: usize,
    sel_valid: bool,
    flush: bool,
    zero: [u32; JOB_WORDS],
    /// Deliberate model bug for mutation tests (never set outside them).
    pub mutation: Option<QueuesMutation>,
}

/// Deliberate deviations from the RTL, to prove that lockstep catches a wrong selector.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum QueuesMutation {
    /// Ties between equally full final-gather queues go to the highest index.
    TieToHighest,
}

impl QueuesCore {
    /// Queues of `geo`; the hash (hash.rs) is defined for [`FG_QUEUES`] hashed queues.
    pub fn new(geo: QueueGeometry) -> Self {
        assert!(geo.fg_queues == FG_QUEUES && geo.fg_slots < 256 && geo.cis_slots < 256);
        let fifo = |slots| {
            let mut f = Instance::new(Fifo::new(JOB_W, slots));
            f.model.p.rst_ni.set(&mut f.inp, 1);
            f.eval();
            f
        };
        let mut q: Vec<Instance<Fifo>> = (0..geo.fg_queues).map(|_| fifo(geo.fg_slots)).collect();
        q.push(fifo(geo.cis_slots));
        q.push(fifo(geo.cis_slots));
        QueuesCore {
            geo,
            q,
            sel: 0,
            sel_valid: false,
            flush: false,
            zero: [0; JOB_WORDS],
            mutation: None,
        }
    }

    pub fn geometry(&self) -> QueueGeometry {
        self.geo
    }

    /// Asynchronous reset.
    pub fn reset(&mut self) {
        for f in &mut self.q {
            let rst = f.model.p.rst_ni;
            rst.set(&mut f.inp, 0);
            f.eval();
            rst.set(&mut f.inp, 1);
            f.eval();
        }
        self.sel = 0;
        self.sel_valid = false;
        self.flush = false;
    }

    /// `ready_o`, `valid_o`, `data_o`, `count_o` of FIFO `k`.
    #[inline]
    fn f_ready(&self, k: usize) -> bool {
        let f = &self.q[k];
        f.model.p.ready_o.bit(&f.out)
    }
    #[inline]
    fn f_valid(&self, k: usize) -> bool {
        let f = &self.q[k];
        f.model.p.valid_o.bit(&f.out)
    }
    #[inline]
    fn f_head(&self, k: usize) -> &[u32] {
        let f = &self.q[k];
        f.model.p.data_o.words(&f.out)
    }
    #[inline]
    fn f_count(&self, k: usize) -> usize {
        let f = &self.q[k];
        f.model.p.count_o.get(&f.out) as usize
    }

    fn qc(&self) -> usize {
        self.geo.fg_queues
    }
    fn qi(&self) -> usize {
        self.geo.fg_queues + 1
    }

    /// The queue a final-gather hit goes to.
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

    #[inline]
    pub fn fg_ready(&self, i: &QueuesIn) -> bool {
        !self.flush && self.f_ready(self.fg_target(i.reorder, i.fg))
    }
    #[inline]
    pub fn req_ready(&self, i: &QueuesIn) -> bool {
        self.f_ready(self.req_target(i.req))
    }
    #[inline]
    pub fn tile_end_ready(&self) -> bool {
        self.flush && self.fg_all_empty()
    }
    #[inline]
    fn fg_all_empty(&self) -> bool {
        (0..self.geo.fg_queues).all(|k| !self.f_valid(k))
    }
    /// `job_valid_o` (state only).
    #[inline]
    pub fn job_valid(&self) -> bool {
        self.sel_valid && self.f_valid(self.sel)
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
    /// `job_bits_o`: the selected head, zero while no job is offered.
    #[inline]
    pub fn job_bits(&self) -> &[u32] {
        if self.job_valid() {
            self.f_head(self.sel)
        } else {
            &self.zero
        }
    }
    /// Fill of queue `i`.
    #[inline]
    pub fn count(&self, i: usize) -> usize {
        self.f_count(i)
    }
    pub fn sel(&self) -> (bool, usize) {
        (self.sel_valid, self.sel)
    }
    pub fn flushing(&self) -> bool {
        self.flush
    }

    /// The selector's choice from the current fills: the fullest final-gather queue (lowest
    /// index on ties), else the fuller of caustic and IS/Ravg (caustic on ties).
    fn pick(&self) -> Option<usize> {
        let mut best = 0;
        let mut pick = None;
        for i in 0..self.geo.fg_queues {
            let c = self.f_count(i);
            let tie_high = self.mutation == Some(QueuesMutation::TieToHighest) && c == best;
            if c > best || (tie_high && c != 0) {
                best = c;
                pick = Some(i);
            }
        }
        if pick.is_none() {
            let (c, s) = (self.f_count(self.qc()), self.f_count(self.qi()));
            if c != 0 && c >= s {
                pick = Some(self.qc());
            } else if s != 0 {
                pick = Some(self.qi());
            }
        }
        pick
    }

    /// The clock edge.
    pub fn tick(&mut self, i: &QueuesIn) {
        let job_valid = self.job_valid();
        let job_hs = job_valid && i.job_ready;
        let sel_is_cis = self.sel >= self.qc();
        let fg_any = !self.fg_all_empty();
        let fg_all_empty = !fg_any;
        // Selector and flush next state from the pre-edge state.
        let (mut sel_d, mut sel_valid_d) = (self.sel, self.sel_valid);
        if !job_valid || (job_hs && sel_is_cis && fg_any) {
            match self.pick() {
                Some(p) => (sel_d, sel_valid_d) = (p, true),
                None => (sel_d, sel_valid_d) = (0, false),
            }
        }
        let mut flush_d = self.flush;
        if !self.flush && i.tile_end_valid {
            flush_d = true;
        } else if self.flush && i.tile_end_valid && fg_all_empty {
            flush_d = false;
        }
        // Queues.
        let fg_t = self.fg_target(i.reorder, i.fg);
        let req_t = self.req_target(i.req);
        let fg_push = i.fg_valid && !self.flush;
        let pop = if job_hs { Some(self.sel) } else { None };
        let mut fgw = [0u32; JOB_WORDS];
        fgw.copy_from_slice(&i.fg[..JOB_WORDS]);
        mask_to(&mut fgw, RC_FG_HIT_W);
        let mut rqw = [0u32; JOB_WORDS];
        rqw.copy_from_slice(&i.req[..JOB_WORDS]);
        mask_to(&mut rqw, PG_REQ_W);
        for (k, f) in self.q.iter_mut().enumerate() {
            let (push, data) = if k == fg_t && fg_push {
                (true, &fgw)
            } else if k == req_t && i.req_valid {
                (true, &rqw)
            } else {
                (false, &fgw)
            };
            let popk = pop == Some(k);
            if push || popk {
                let p = &f.model.p;
                p.valid_i.set(&mut f.inp, push as u64);
                p.data_i.words_mut(&mut f.inp).copy_from_slice(data);
                p.ready_i.set(&mut f.inp, popk as u64);
                f.tick();
                f.eval();
            }
        }
        self.sel = sel_d;
        self.sel_valid = sel_valid_d;
        self.flush = flush_d;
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

/// Check, once, that the hard-coded offsets above agree with the packet catalogue.
pub fn check_layout() -> Result<(), String> {
    let p = Params::HARDWARE;
    let hit = catalog::find(&p, "rc_fg_hit").ok_or("no rc_fg_hit")?;
    let y = hit.field("y").ok_or("rc_fg_hit has no y")?;
    let req = catalog::buses(&p)
        .into_iter()
        .find(|b| b.name == "pg_req")
        .ok_or("no pg_req bus")?;
    if hit.bits != RC_FG_HIT_W || y.offset != FG_Y_OFFSET || y.width != 48 {
        return Err(format!("rc_fg_hit: {} bits, y at {}", hit.bits, y.offset));
    }
    if req.bits != PG_REQ_W || req.type_offset != PG_REQ_TYPE_LSB || req.type_width != 1 {
        return Err(format!(
            "pg_req: {} bits, type at {}",
            req.bits, req.type_offset
        ));
    }
    Ok(())
}

/// [`QueuesCore`] with the ports of `pm_pg_queues`.
pub struct PgQueues {
    ports: PortMap,
    core: QueuesCore,
    h: QHandles,
}

struct QHandles {
    rst_ni: PortHandle,
    reorder: PortHandle,
    fg_valid: PortHandle,
    fg_ready: PortHandle,
    fg: PortHandle,
    req_valid: PortHandle,
    req_ready: PortHandle,
    req: PortHandle,
    te_valid: PortHandle,
    te_ready: PortHandle,
    job_valid: PortHandle,
    job_ready: PortHandle,
    job_kind: PortHandle,
    job_bits: PortHandle,
    counts: PortHandle,
    sel_valid: PortHandle,
    sel: PortHandle,
    flush: PortHandle,
}

/// Bits of the selector index for `queues` queues.
pub fn sel_width(queues: usize) -> usize {
    (usize::BITS - (queues - 1).leading_zeros()) as usize
}

impl PgQueues {
    /// The ports of `pm_pg_queues`, in declaration order.
    pub fn port_list(geo: QueueGeometry) -> Vec<Port> {
        vec![
            Port::input("rst_ni", 1),
            Port::input("cfg_reorder_i", 1),
            Port::input("fg_valid_i", 1),
            Port::output("fg_ready_o", 1),
            Port::input("fg_i", RC_FG_HIT_W)
                .kind(PortKind::Packet("rc_fg_hit"))
                .handshake("fg_valid_i", Some("fg_ready_o")),
            Port::input("req_valid_i", 1),
            Port::output("req_ready_o", 1),
            Port::input("req_i", PG_REQ_W)
                .kind(PortKind::Packet("pg_req"))
                .handshake("req_valid_i", Some("req_ready_o")),
            Port::input("tile_end_valid_i", 1),
            Port::output("tile_end_ready_o", 1),
            Port::output("job_valid_o", 1),
            Port::input("job_ready_i", 1),
            Port::output("job_kind_o", 2).handshake("job_valid_o", Some("job_ready_i")),
            Port::output("job_bits_o", JOB_W).handshake("job_valid_o", Some("job_ready_i")),
            Port::output("counts_o", geo.queues() * COUNT_W),
            Port::output("sel_valid_o", 1),
            Port::output("sel_o", sel_width(geo.queues())),
            Port::output("flush_o", 1),
        ]
    }

    pub fn new() -> Self {
        check_layout().expect("packet layout");
        let geo = QueueGeometry::HARDWARE;
        let ports = PortMap::new(Self::port_list(geo));
        let g = |n: &str| ports.handle(n);
        let h = QHandles {
            rst_ni: g("rst_ni"),
            reorder: g("cfg_reorder_i"),
            fg_valid: g("fg_valid_i"),
            fg_ready: g("fg_ready_o"),
            fg: g("fg_i"),
            req_valid: g("req_valid_i"),
            req_ready: g("req_ready_o"),
            req: g("req_i"),
            te_valid: g("tile_end_valid_i"),
            te_ready: g("tile_end_ready_o"),
            job_valid: g("job_valid_o"),
            job_ready: g("job_ready_i"),
            job_kind: g("job_kind_o"),
            job_bits: g("job_bits_o"),
            counts: g("counts_o"),
            sel_valid: g("sel_valid_o"),
            sel: g("sel_o"),
            flush: g("flush_o"),
        };
        PgQueues {
            ports,
            core: QueuesCore::new(geo),
            h,
        }
    }

    pub fn core(&self) -> &QueuesCore {
        &self.core
    }

    pub fn core_mut(&mut self) -> &mut QueuesCore {
        &mut self.core
    }

    fn inputs<'a>(&self, inp: &'a [u32]) -> QueuesIn<'a> {
        let h = &self.h;
        QueuesIn {
            reorder: h.reorder.get(inp) != 0,
            fg_valid: h.fg_valid.get(inp) != 0,
            fg: h.fg.words(inp),
            req_valid: h.req_valid.get(inp) != 0,
            req: h.req.words(inp),
            tile_end_valid: h.te_valid.get(inp) != 0,
            job_ready: h.job_ready.get(inp) != 0,
        }
    }
}

impl Default for PgQueues {
    fn default() -> Self {
        Self::new()
    }
}

/// Write every queue's fill into a `counts_o`-style word buffer.
pub fn write_counts(core: &QueuesCore, words: &mut [u32]) {
    words.iter_mut().for_each(|w| *w = 0);
    for k in 0..core.geometry().queues() {
        let bit = k * COUNT_W;
        words[bit / 32] |= (core.count(k) as u32) << (bit % 32);
    }
}

impl CycleModel for PgQueues {
    fn top(&self) -> &str {
        "pm_pg_queues"
    }
    fn ports(&self) -> &PortMap {
        &self.ports
    }
    fn eval(&mut self, inp: &[u32], out: &mut [u32]) {
        if self.h.rst_ni.get(inp) == 0 {
            self.core.reset();
        }
        let i = self.inputs(inp);
        let c = &self.core;
        let h = &self.h;
        h.fg_ready.set(out, c.fg_ready(&i) as u64);
        h.req_ready.set(out, c.req_ready(&i) as u64);
        h.te_ready.set(out, c.tile_end_ready() as u64);
        h.job_valid.set(out, c.job_valid() as u64);
        h.job_kind.set(out, c.job_kind() as u64);
        h.job_bits.words_mut(out).copy_from_slice(c.job_bits());
        write_counts(c, h.counts.words_mut(out));
        let (sv, s) = c.sel();
        h.sel_valid.set(out, sv as u64);
        h.sel.set(out, s as u64);
        h.flush.set(out, c.flushing() as u64);
    }
    fn tick(&mut self, inp: &[u32]) {
        if self.h.rst_ni.get(inp) == 0 {
            // Storage written during reset is never read before being rewritten (job_bits_o is
            // gated by job_valid_o), so only the registers are modelled here.
            self.core.reset();
            return;
        }
        let i = self.inputs(inp);
        self.core.tick(&i);
    }
    fn trace_signals(&self) -> Vec<TraceSignal> {
        vec![
            TraceSignal {
                path: "sel_q".into(),
                width: sel_width(self.core.geo.queues()),
            },
            TraceSignal {
                path: "sel_valid_q".into(),
                width: 1,
            },
            TraceSignal {
                path: "flush_q".into(),
                width: 1,
            },
        ]
    }
    fn trace_values(&self, values: &mut Vec<u64>) {
        values.clear();
        values.extend([
            self.core.sel as u64,
            self.core.sel_valid as u64,
            self.core.flush as u64,
        ]);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn layout_constants_match_the_catalogue() {
        check_layout().unwrap();
        assert_eq!(sel_width(19), 5);
        assert_eq!(JOB_WORDS, 7);
    }

    fn fg_at(x: u16, y: u16, z: u16, id: u32) -> [u32; JOB_WORDS] {
        let mut w = [0u32; JOB_WORDS];
        crate::sim::set_bits(&mut w, FG_Y_OFFSET, 16, x as u64);
        crate::sim::set_bits(&mut w, FG_Y_OFFSET + 16, 16, y as u64);
        crate::sim::set_bits(&mut w, FG_Y_OFFSET + 32, 16, z as u64);
        w[3] = id;
        w
    }

    #[test]
    fn fullest_queue_drains_first_and_fg_beats_caustic() {
        let mut c = QueuesCore::new(QueueGeometry::HARDWARE);
        let s = 1u16 << crate::params::HASH_SHIFT;
        let caustic = [0u32; JOB_WORDS];
        let idle = [0u32; JOB_WORDS];
        // Two requests in cell (1,0,0), one in (0,0,0), one caustic.
        let reqs = [fg_at(s, 0, 0, 1), fg_at(0, 0, 0, 2), fg_at(s, 0, 0, 3)];
        for (k, r) in reqs.iter().enumerate() {
            c.tick(&QueuesIn {
                reorder: true,
                fg_valid: true,
                fg: r,
                req_valid: k == 0,
                req: &caustic,
                tile_end_valid: false,
                job_ready: false,
            });
        }
        let mut order = Vec::new();
        for _ in 0..20 {
            if c.job_valid() {
                order.push((c.job_kind(), c.job_bits()[3]));
            }
            c.tick(&QueuesIn {
                reorder: true,
                fg_valid: false,
                fg: &idle,
                req_valid: false,
                req: &idle,
                tile_end_valid: false,
                job_ready: true,
            });
        }
        use JobKind::*;
        assert_eq!(
            order,
            [
                (FinalGather, 1),
                (FinalGather, 3),
                (FinalGather, 2),
                (Caustic, 0)
            ]
        );
    }
}
