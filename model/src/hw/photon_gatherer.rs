//! Cycle model of `rtl/pm_photon_gatherer.sv` (seed section 7.3.4, Figure 7.3): the queues and
//! selector ([`PgQueues`]), round-robin dispatch to the processors, the shared non-blocking
//! cache ([`PgCache`]) in front of the tagged photon-map memory port, and the output arbiter,
//! composed exactly as the RTL wires them: every child is an [`Instance`] of a [`CycleModel`]
//! driven through its declared port handles, the processors included. Generic over the block in
//! the processor slots, `P` ([`ProcessorPorts`]: a cycle model with `pm_pg_processor`'s declared
//! ports; the RTL's `ProcDouble` parameter picks `pm_pg_proc_double`, which declares the same
//! list), and over the number of processors (the RTL's `NumProc`; the Verilated top has
//! `PG_PROCESSORS`). `PhotonGatherer<PgProcessor>` is the top, `PhotonGatherer<ProcDouble>` the
//! test top `pm_photon_gatherer_double`, never reported as the processor. Each processor's reads
//! carry its tags (`mem_req_id_o`) into the cache's `req_id_i`, and the cache's `rsp_id_o`
//! routes each answer back to its read.
//!
//! The processors are the simulation's hot loop (4 processors x 32 threads): their inputs are
//! written into their `Instance` buffers in place each cycle (the job word straight from the
//! queues' outputs, the cache's answers from its outputs), and `cfg_i`, static during a run, only
//! when it changes.
//! Stimulus `testbench/src/stim/photon_gatherer.rs`; tests `testbench/tests/photon_gatherer*.rs`.

use super::pg_cache::{CacheGeometry, PgCache};
use super::pg_processor::{PgProcessorPorts, ProcessorPorts, PG_RES_W, RES_WORDS};
use super::pg_queues::{sel_width, PgQueues, QueueGeometry, COUNT_W, JOB_W, PG_REQ_W, RC_FG_HIT_W};
use crate::hw::rr_arbiter::RrArbiter;
use crate::params::CACHE_LINE_BYTES;
use crate::sim::{
    get_bits, set_bits, CycleModel, Instance, PortHandle, PortKind, PortMap, TraceSignal,
};

/// The gatherer's registers: its blocks' and the two arbiters'.
pub struct GathererCore<P: ProcessorPorts> {
    pub queues: Instance<PgQueues>,
    /// The processors (`g_proc[k].u_proc`).
    pub procs: Vec<Instance<P>>,
    pub cache: Instance<PgCache>,
    dispatch: Instance<RrArbiter>,
    out_arb: Instance<RrArbiter>,
    /// The processors' port handles (one layout, shared by every slot).
    pp: PgProcessorPorts,
    addr_buf: Vec<u32>,
    zero_res: [u32; RES_WORDS],
}

/// The gatherer's inputs in one cycle.
#[derive(Clone, Copy, Debug)]
pub struct GathererIn<'a> {
    pub reorder: bool,
    pub cfg: &'a [u32],
    pub fg_valid: bool,
    pub fg: &'a [u32],
    pub tile_end_valid: bool,
    pub req_valid: bool,
    pub req: &'a [u32],
    pub res_ready: bool,
    pub mem_req_ready: bool,
    pub mem_rsp_valid: bool,
    pub mem_rsp_id: u32,
    pub mem_rsp_data: &'a [u32],
}

impl<P: ProcessorPorts> GathererCore<P> {
    pub fn new(procs: Vec<P>) -> Self {
        let g = CacheGeometry::with_ports(procs.len());
        Self::with_cache(procs, g)
    }

    /// [`GathererCore::new`] with the cache of geometry `cache` (for studies of the model only:
    /// the RTL is Verilated with the hardware cache). Its memory port and `mshrs_o` must keep
    /// the hardware's widths (banks x MSHRs unchanged); size, line and ways may differ.
    pub fn with_cache(procs: Vec<P>, cache: CacheGeometry) -> Self {
        let n = procs.len();
        let hw = CacheGeometry::with_ports(n);
        assert!(
            cache.ports == n
                && cache.id_w == hw.id_w
                && cache.mem_id_w() == hw.mem_id_w()
                && cache.count_w() == hw.count_w()
                && cache.line == hw.line,
            "a cache of the top's port widths"
        );
        assert!((1..=16).contains(&n), "1 to 16 processors");
        let pp = procs[0].proc_ports().clone();
        assert!(
            procs.iter().all(|p| p.proc_ports().map == pp.map),
            "processors of one port layout"
        );
        GathererCore {
            queues: Instance::new(PgQueues::new()),
            procs: procs.into_iter().map(Instance::new).collect(),
            cache: Instance::new(PgCache::new(cache)),
            dispatch: Instance::new(RrArbiter::new(n)),
            out_arb: Instance::new(RrArbiter::new(n)),
            pp,
            addr_buf: vec![0; n],
            zero_res: [0; RES_WORDS],
        }
    }

    /// Reset every block but the queues, whose `rst_ni` is wired ([`GathererCore::drive_queues`]).
    /// The processors see a clock edge under reset (the top's reset cycles are clocked), which
    /// also loads their `cfg_q`.
    pub fn reset(&mut self, cfg: &[u32]) {
        let pp = &self.pp;
        for inst in &mut self.procs {
            pp.cfg_i.words_mut(&mut inst.inp).copy_from_slice(cfg);
            pp.rst_ni.set(&mut inst.inp, 0);
            inst.eval();
            inst.tick();
            pp.rst_ni.set(&mut inst.inp, 1);
            inst.eval();
        }
        let cp = &self.cache.model.p;
        cp.rst_ni.set(&mut self.cache.inp, 0);
        self.cache.eval();
        self.cache.model.p.rst_ni.set(&mut self.cache.inp, 1);
        self.dispatch.reset();
        self.out_arb.reset();
    }

    /// The mask of processors whose one-bit output `port` is set.
    #[inline]
    fn mask(&self, port: PortHandle) -> u32 {
        self.procs
            .iter()
            .enumerate()
            .fold(0, |m, (k, p)| m | (port.bit(&p.out) as u32) << k)
    }

    /// Drive the queues' inputs from the top's (`job_ready_i` from the dispatch, set again in
    /// [`GathererCore::tick`]; no queue output depends on it).
    #[inline]
    pub fn drive_queues(&mut self, rst_ni: bool, i: &GathererIn, job_ready: bool) {
        let q = &mut self.queues;
        let p = &q.model.p;
        p.rst_ni.set(&mut q.inp, rst_ni as u64);
        p.cfg_reorder_i.set(&mut q.inp, i.reorder as u64);
        p.fg_valid_i.set(&mut q.inp, i.fg_valid as u64);
        p.fg_i.words_mut(&mut q.inp).copy_from_slice(i.fg);
        p.req_valid_i.set(&mut q.inp, i.req_valid as u64);
        p.req_i.words_mut(&mut q.inp).copy_from_slice(i.req);
        p.tile_end_valid_i.set(&mut q.inp, i.tile_end_valid as u64);
        p.job_ready_i.set(&mut q.inp, job_ready as u64);
    }

    /// The dispatch request mask: ready processors while a job is offered.
    #[inline]
    fn dispatch_req(&self) -> u32 {
        if self.queues.model.job_valid() {
            self.mask(self.pp.job_ready_o)
        } else {
            0
        }
    }

    /// `res_valid_o`, `res_o`, and the winning processor.
    #[inline]
    pub fn res(&self) -> (bool, &[u32], Option<usize>) {
        match self.out_arb.grant(self.mask(self.pp.res_valid_o)) {
            Some(k) => (true, self.pp.res_o.words(&self.procs[k].out), Some(k)),
            None => (false, &self.zero_res, None),
        }
    }

    /// Drive the cache's inputs (processors' requests, the memory's answers) and evaluate it.
    fn eval_cache(&mut self, i: &GathererIn) {
        let mut m = 0;
        let id_w = self.cache.model.geometry().id_w;
        let c = &mut self.cache;
        let ids = c.model.p.req_id_i.words_mut(&mut c.inp);
        ids.fill(0);
        let pp = &self.pp;
        for (k, p) in self.procs.iter().enumerate() {
            m |= (pp.mem_req_valid_o.bit(&p.out) as u32) << k;
            self.addr_buf[k] = pp.mem_req_addr_o.get(&p.out) as u32;
            set_bits(ids, k * id_w, id_w, pp.mem_req_id_o.get(&p.out));
        }
        let c = &mut self.cache;
        let cp = &c.model.p;
        cp.rst_ni.set(&mut c.inp, 1);
        cp.req_valid_i.set(&mut c.inp, m as u64);
        cp.req_addr_i
            .words_mut(&mut c.inp)
            .copy_from_slice(&self.addr_buf);
        cp.mem_req_ready_i.set(&mut c.inp, i.mem_req_ready as u64);
        cp.mem_rsp_valid_i.set(&mut c.inp, i.mem_rsp_valid as u64);
        cp.mem_rsp_id_i.set(&mut c.inp, i.mem_rsp_id as u64);
        cp.mem_rsp_data_i
            .words_mut(&mut c.inp)
            .copy_from_slice(i.mem_rsp_data);
        // Twice a cycle with the same inputs (`eval`, then `tick`): the second time its
        // outputs in `c.out` stand.
        if !c.model.evaluated_for(&c.inp) {
            c.eval();
        }
    }

    /// The clock edge (the queues' inputs driven by [`GathererCore::drive_queues`]).
    pub fn tick(&mut self, i: &GathererIn) {
        // Combinational values of this cycle, from the pre-edge state.
        let dreq = self.dispatch_req();
        let dgrant = self.dispatch.grant(dreq);
        let job_ready = dgrant.is_some();
        let kind = self.queues.model.job_kind() as u64;
        self.eval_cache(i);
        let ores = self.mask(self.pp.res_valid_o);
        let ogrant = self.out_arb.grant(ores);
        let res_ready_mask = match (ogrant, i.res_ready) {
            (Some(k), true) => 1u32 << k,
            _ => 0,
        };
        // The processors' edges, their inputs written in place: the job word from the queues'
        // outputs (read before the queues' edge), the cache's answers from its outputs.
        let GathererCore {
            queues,
            procs,
            cache,
            pp,
            ..
        } = self;
        let job = queues.model.job_bits();
        let cp = &cache.model.p;
        let c_ready = cp.req_ready_o.get(&cache.out) as u32;
        let c_rsp_valid = cp.rsp_valid_o.get(&cache.out) as u32;
        let c_rsp_data = cp.rsp_data_o.words(&cache.out);
        let c_rsp_id = cp.rsp_id_o.words(&cache.out);
        let id_w = cache.model.geometry().id_w;
        for (k, p) in procs.iter_mut().enumerate() {
            let inp = &mut p.inp;
            pp.rst_ni.set(inp, 1);
            let cfg = pp.cfg_i.words_mut(inp);
            if cfg != i.cfg {
                cfg.copy_from_slice(i.cfg);
            }
            pp.job_valid_i.set(inp, (dgrant == Some(k)) as u64);
            pp.job_kind_i.set(inp, kind);
            pp.job_bits_i.words_mut(inp).copy_from_slice(job);
            pp.mem_req_ready_i.set(inp, (c_ready >> k & 1).into());
            pp.mem_rsp_valid_i.set(inp, (c_rsp_valid >> k & 1).into());
            pp.mem_rsp_id_i.set(inp, get_bits(c_rsp_id, k * id_w, id_w));
            pp.mem_rsp_data_i
                .words_mut(inp)
                .copy_from_slice(&c_rsp_data[4 * k..4 * k + 4]);
            pp.res_ready_i.set(inp, (res_ready_mask >> k & 1).into());
            p.tick();
            p.eval();
        }
        // The other edges.
        self.queues
            .model
            .p
            .job_ready_i
            .set(&mut self.queues.inp, job_ready as u64);
        self.queues.tick();
        self.dispatch.clock(dreq, job_ready);
        self.cache.tick();
        self.out_arb.clock(ores, ogrant.is_some() && i.res_ready);
    }

    /// Everything is empty and idle: no request anywhere in the gatherer.
    pub fn idle(&self) -> bool {
        let q = &self.queues.model;
        (0..q.geometry().queues()).all(|k| q.count(k) == 0)
            && self.mask(self.pp.busy_o) == 0
            && self.cache.model.waiting() == 0
            && self.cache.model.mshrs_in_use() == 0
    }

    /// A multi-line description of the state (the watchdog's stuck report).
    pub fn describe(&self) -> String {
        let q = &self.queues.model;
        let fills: Vec<String> = (0..q.geometry().queues())
            .map(|k| q.count(k).to_string())
            .collect();
        let (sv, s) = q.sel();
        let mut t = format!(
            "queue fills [{}] (0..16 hashed, 17 caustic, 18 IS/Ravg)\nselector: {} queue {s}, \
             job offered {}, kind {:?}, flush {}\n{}\n",
            fills.join(" "),
            if sv { "selected" } else { "none" },
            q.job_valid(),
            q.job_kind(),
            q.flushing(),
            self.cache.model.summary(),
        );
        for (k, p) in self.procs.iter().enumerate() {
            t.push_str(&format!("processor {k}: {}\n", p.model.describe()));
        }
        t
    }
}

/// [`GathererCore`] with the ports of `pm_photon_gatherer`.
pub struct PhotonGatherer<P: ProcessorPorts> {
    top: &'static str,
    pub core: GathererCore<P>,
    h: GathererPorts,
}

crate::ports! {
    /// Ports of `pm_photon_gatherer` (and of `pm_photon_gatherer_double`, which declares the
    /// same) with `n` processors; `res_kind` is how reports show `res_o` (the double's results
    /// are not Table 7.6 packets). The model, the gatherer's stimulus
    /// (`testbench/src/stim/photon_gatherer.rs`) and the frame's bus use this one struct.
    pub struct GathererPorts(n: usize, res_kind: PortKind) {
        rst_ni: input(1),
        cfg_reorder_i: input(1),
        cfg_i: input(crate::gatherer::config::CFG_W),
        fg_valid_i: input(1),
        fg_ready_o: output(1),
        fg_i: input(RC_FG_HIT_W)
            .kind(PortKind::Packet("rc_fg_hit"))
            .handshake("fg_valid_i", Some("fg_ready_o")),
        tile_end_valid_i: input(1),
        tile_end_ready_o: output(1),
        req_valid_i: input(1),
        req_ready_o: output(1),
        req_i: input(PG_REQ_W)
            .kind(PortKind::Packet("pg_req"))
            .handshake("req_valid_i", Some("req_ready_o")),
        res_valid_o: output(1),
        res_ready_i: input(1),
        res_o: output(PG_RES_W)
            .kind(res_kind)
            .handshake("res_valid_o", Some("res_ready_i")),
        mem_req_valid_o: output(1),
        mem_req_ready_i: input(1),
        mem_req_addr_o: output(32).handshake("mem_req_valid_o", Some("mem_req_ready_i")),
        mem_req_id_o: output(CacheGeometry::with_ports(n).mem_id_w())
            .handshake("mem_req_valid_o", Some("mem_req_ready_i")),
        mem_rsp_valid_i: input(1),
        mem_rsp_id_i: input(CacheGeometry::with_ports(n).mem_id_w())
            .handshake("mem_rsp_valid_i", None),
        mem_rsp_data_i: input(CACHE_LINE_BYTES * 8).handshake("mem_rsp_valid_i", None),
        hits_o: output(32),
        misses_o: output(32),
        bytes_o: output(32),
        counts_o: output(QueueGeometry::HARDWARE.queues() * COUNT_W),
        sel_valid_o: output(1),
        sel_o: output(sel_width(QueueGeometry::HARDWARE.queues())),
        flush_o: output(1),
        proc_busy_o: output(n),
        cache_mshrs_o: output(CacheGeometry::with_ports(n).count_w()),
    }
}

impl<P: ProcessorPorts> PhotonGatherer<P> {
    /// The top `top` (`pm_photon_gatherer`, or `pm_photon_gatherer_double` with the test
    /// double) with processors `procs`.
    pub fn new(top: &'static str, procs: Vec<P>, res_kind: PortKind) -> Self {
        let g = CacheGeometry::with_ports(procs.len());
        Self::with_cache(top, procs, res_kind, g)
    }

    /// [`PhotonGatherer::new`] with another cache geometry ([`GathererCore::with_cache`]; a
    /// model-only study: `pmsim`'s Verilated top has the hardware cache).
    pub fn with_cache(
        top: &'static str,
        procs: Vec<P>,
        res_kind: PortKind,
        cache: CacheGeometry,
    ) -> Self {
        super::pg_queues::check_layout().expect("packet layout");
        const { assert!(JOB_W <= 7 * 32) };
        let h = GathererPorts::new(procs.len(), res_kind);
        PhotonGatherer {
            top,
            core: GathererCore::with_cache(procs, cache),
            h,
        }
    }

    fn inputs<'a>(&self, inp: &'a [u32]) -> GathererIn<'a> {
        let h = &self.h;
        GathererIn {
            reorder: h.cfg_reorder_i.get(inp) != 0,
            cfg: h.cfg_i.words(inp),
            fg_valid: h.fg_valid_i.get(inp) != 0,
            fg: h.fg_i.words(inp),
            tile_end_valid: h.tile_end_valid_i.get(inp) != 0,
            req_valid: h.req_valid_i.get(inp) != 0,
            req: h.req_i.words(inp),
            res_ready: h.res_ready_i.get(inp) != 0,
            mem_req_ready: h.mem_req_ready_i.get(inp) != 0,
            mem_rsp_valid: h.mem_rsp_valid_i.get(inp) != 0,
            mem_rsp_id: h.mem_rsp_id_i.get(inp) as u32,
            mem_rsp_data: h.mem_rsp_data_i.words(inp),
        }
    }
}

impl<P: ProcessorPorts> CycleModel for PhotonGatherer<P> {
    fn top(&self) -> &str {
        self.top
    }
    fn ports(&self) -> &PortMap {
        &self.h.map
    }
    fn eval(&mut self, inp: &[u32], out: &mut [u32]) {
        let rst_ni = self.h.rst_ni.get(inp) != 0;
        if !rst_ni {
            self.core.reset(self.h.cfg_i.words(inp));
        }
        let i = self.inputs(inp);
        self.core.drive_queues(rst_ni, &i, false);
        self.core.queues.eval();
        self.core.eval_cache(&i);
        let h = &self.h;
        let c = &self.core;
        let (q, qp) = (&c.queues, &c.queues.model.p);
        h.fg_ready_o.wire(out, qp.fg_ready_o, &q.out);
        h.req_ready_o.wire(out, qp.req_ready_o, &q.out);
        h.tile_end_ready_o.wire(out, qp.tile_end_ready_o, &q.out);
        let (rv, rw, _) = c.res();
        h.res_valid_o.set(out, rv as u64);
        h.res_o.words_mut(out).copy_from_slice(rw);
        let (cp, co) = (&c.cache.model.p, &c.cache.out);
        h.mem_req_valid_o.wire(out, cp.mem_req_valid_o, co);
        h.mem_req_addr_o.wire(out, cp.mem_req_addr_o, co);
        h.mem_req_id_o.wire(out, cp.mem_req_id_o, co);
        h.hits_o.wire(out, cp.hits_o, co);
        h.misses_o.wire(out, cp.misses_o, co);
        h.bytes_o.wire(out, cp.bytes_o, co);
        h.counts_o.wire(out, qp.counts_o, &q.out);
        h.sel_valid_o.wire(out, qp.sel_valid_o, &q.out);
        h.sel_o.wire(out, qp.sel_o, &q.out);
        h.flush_o.wire(out, qp.flush_o, &q.out);
        h.proc_busy_o.set(out, c.mask(c.pp.busy_o) as u64);
        h.cache_mshrs_o.wire(out, cp.mshrs_o, co);
    }
    fn tick(&mut self, inp: &[u32]) {
        let rst_ni = self.h.rst_ni.get(inp) != 0;
        let i = self.inputs(inp);
        self.core.drive_queues(rst_ni, &i, false);
        if !rst_ni {
            self.core.reset(self.h.cfg_i.words(inp));
            self.core.queues.tick();
            return;
        }
        self.core.tick(&i);
    }
    fn trace_signals(&self) -> Vec<TraceSignal> {
        vec![
            TraceSignal {
                path: "u_queues.sel_q".into(),
                width: 5,
            },
            TraceSignal {
                path: "u_cache.s1_valid_q".into(),
                width: self.core.cache.model.geometry().banks,
            },
        ]
    }
    fn trace_values(&self, values: &mut Vec<u64>) {
        values.clear();
        values.push(self.core.queues.model.sel().1 as u64);
        let mut v = Vec::new();
        self.core.cache.model.trace_values(&mut v);
        values.push(v[0]);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::hw::pg_proc_double::ProcDouble;

    fn doubles(n: usize) -> Vec<ProcDouble> {
        (0..n).map(|_| ProcDouble::new()).collect()
    }

    #[test]
    fn with_cache_builds_the_cache_it_is_given() {
        let g = CacheGeometry {
            bytes: 1 << 20,
            ways: 8,
            ..CacheGeometry::with_ports(2)
        };
        let m = PhotonGatherer::with_cache("t", doubles(2), PortKind::Bits, g);
        assert_eq!(m.core.cache.model.geometry(), g);
        let hw = PhotonGatherer::new("t", doubles(2), PortKind::Bits);
        assert_eq!(hw.core.cache.model.geometry(), CacheGeometry::with_ports(2));
        assert_eq!(m.ports(), hw.ports(), "the same ports");
    }

    #[test]
    #[should_panic(expected = "a cache of the top's port widths")]
    fn with_cache_refuses_another_line() {
        let g = CacheGeometry {
            line: 32,
            ..CacheGeometry::with_ports(1)
        };
        PhotonGatherer::with_cache("t", doubles(1), PortKind::Bits, g);
    }
}
