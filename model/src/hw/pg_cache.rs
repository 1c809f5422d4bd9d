//! Cycle model of `rtl/pm_pg_cache.sv`, register for register: the photon gatherer's shared,
//! banked, non-blocking cache in front of the photon-map memory (seed section 7.3.4: the photon
//! processors "with a shared cache"; geometry and policy ours, docs/gatherer.md "Cache"). The
//! RTL's header states the pipeline (S0 admission, S1 tag compare / merge / allocation and the
//! arriving line's write, S2 answer), the target table and the drain of arriving lines; this
//! file follows it name for name. The replacement state is the RTL's own (valid and tree-PLRU
//! bits per set); the functional cache [`crate::gatherer::cache::SetAssocCache`] is tested
//! against it by replaying the events this model logs ([`CacheEvent`], `testbench/tests/pg_cache.rs`).
//!
//! Partners: stimulus `testbench/src/stim/pg_cache.rs`, lockstep test
//! `testbench/tests/pg_cache.rs`; the memory behind it `crate::gatherer::memory::Dram`.
//!
//! The model is split by concept: this file (ports, events, the registers and arrays, reset,
//! counters) and, in `hw/pg_cache/`, `geometry.rs` (the RTL parameters), `decide.rs` (the S0
//! and S1 decisions of a cycle, the victim and the memory request) and `edge.rs` (the outputs
//! and the clock edge).

mod decide;
mod edge;
mod geometry;

pub use geometry::CacheGeometry;

use crate::hw::rr_arbiter::RrArbiter;
use crate::sim::{CycleModel, Instance, PortMap, TraceSignal};
use decide::Comb;

crate::ports! {
    /// Ports of `pm_pg_cache` with geometry `g`.
    pub struct PgCachePorts(g: CacheGeometry) {
        rst_ni: input(1),
        req_valid_i: input(g.ports),
        req_ready_o: output(g.ports),
        req_addr_i: input(32 * g.ports),
        req_id_i: input(g.id_w * g.ports),
        rsp_valid_o: output(g.ports),
        rsp_id_o: output(g.id_w * g.ports),
        rsp_data_o: output(128 * g.ports),
        mem_req_valid_o: output(1),
        mem_req_ready_i: input(1),
        mem_req_addr_o: output(32).handshake("mem_req_valid_o", Some("mem_req_ready_i")),
        mem_req_id_o: output(g.mem_id_w()).handshake("mem_req_valid_o", Some("mem_req_ready_i")),
        mem_rsp_valid_i: input(1),
        mem_rsp_id_i: input(g.mem_id_w()).handshake("mem_rsp_valid_i", None),
        mem_rsp_data_i: input(g.line * 8).handshake("mem_rsp_valid_i", None),
        hits_o: output(32),
        misses_o: output(32),
        merges_o: output(32),
        bytes_o: output(32),
        mshrs_o: output(g.count_w()),
    }
}

/// Target-table entry states (`ent_e`).
const E_FREE: u8 = 0;
const E_WAIT: u8 = 1;
const E_REPLAY: u8 = 2;
const E_BUSY: u8 = 3;

/// What the cache decided, in the order the RTL's state saw it (for replaying into the
/// functional cache): lookups in S1 (bank order) and the arriving line's write.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum CacheEvent {
    /// A lookup of the record at this byte address: hit, or missed (merged or allocated).
    Lookup { cycle: u64, addr: u32, hit: bool },
    /// The line at this byte address was written into `way` of its set.
    Fill { cycle: u64, addr: u32, way: usize },
}

#[derive(Clone, Copy, Debug, Default)]
struct S1 {
    valid: bool,
    port: usize,
    id: usize,
    /// `a[31:4]`.
    addr: u32,
}

#[derive(Clone, Copy, Debug, Default)]
struct S2 {
    valid: bool,
    port: usize,
    id: usize,
    rec: usize,
}

#[derive(Clone, Copy, Debug, Default)]
struct Drain {
    valid: bool,
    id: usize,
    rec: usize,
}

/// The cache's registers and arrays.
#[derive(Clone, Debug)]
pub struct PgCache {
    pub p: PgCachePorts,
    g: CacheGeometry,
    off_w: u32,
    bank_bits: u32,
    set_bits: u32,
    line_words: usize,
    ent_state: Vec<u8>,
    ent_mshr: Vec<usize>,
    ent_addr: Vec<u32>,
    m_valid: Vec<u32>,
    m_sent: Vec<u32>,
    m_line: Vec<u32>,
    valid: Vec<u32>,
    plru: Vec<u32>,
    s1: Vec<S1>,
    s2: Vec<S2>,
    f1_valid: bool,
    f1_bank: usize,
    f1_line: u32,
    f1_data: Vec<u32>,
    f2_valid: bool,
    f2_bank: usize,
    f2_lset: usize,
    f2_way: usize,
    f2_tag: u32,
    f2_data: Vec<u32>,
    d1: Vec<Drain>,
    d2: Vec<Drain>,
    hits: u32,
    misses: u32,
    merges: u32,
    /// Tag arrays `[bank][way][set]` and their registered outputs `[bank][way]`.
    tag_mem: Vec<u32>,
    tag_rd: Vec<u32>,
    /// Line arrays `[bank][set * ways + way]` (line words each) and their outputs `[bank]`.
    data_mem: Vec<u32>,
    data_rd: Vec<u32>,
    lk_arb: Vec<Instance<RrArbiter>>,
    m_arb: Vec<Instance<RrArbiter>>,
    mb_arb: Instance<RrArbiter>,
    comb: Comb,
    /// The inputs `comb` was computed for (eval then tick with the same inputs computes once).
    comb_inp: Vec<u32>,
    comb_valid: bool,
    cycle: u64,
    log: Option<Vec<CacheEvent>>,
}

impl PgCache {
    /// The cache with geometry `g` (asserts it is one the RTL elaborates).
    pub fn new(g: CacheGeometry) -> Self {
        g.check();
        let (banks, spb, ways) = (g.banks, g.sets_per_bank(), g.ways);
        let lw = g.line / 4;
        let ents = g.ports << g.id_w;
        PgCache {
            p: PgCachePorts::new(g),
            g,
            off_w: g.line.trailing_zeros(),
            bank_bits: g.banks.trailing_zeros(),
            set_bits: g.sets().trailing_zeros(),
            line_words: lw,
            ent_state: vec![E_FREE; ents],
            ent_mshr: vec![0; ents],
            ent_addr: vec![0; ents],
            m_valid: vec![0; banks],
            m_sent: vec![0; banks],
            m_line: vec![0; banks * g.mshrs],
            valid: vec![0; banks * spb],
            plru: vec![0; banks * spb],
            s1: vec![S1::default(); banks],
            s2: vec![S2::default(); banks],
            f1_valid: false,
            f1_bank: 0,
            f1_line: 0,
            f1_data: vec![0; lw],
            f2_valid: false,
            f2_bank: 0,
            f2_lset: 0,
            f2_way: 0,
            f2_tag: 0,
            f2_data: vec![0; lw],
            d1: vec![Drain::default(); g.ports],
            d2: vec![Drain::default(); g.ports],
            hits: 0,
            misses: 0,
            merges: 0,
            tag_mem: vec![0; banks * ways * spb],
            tag_rd: vec![0; banks * ways],
            data_mem: vec![0; banks * spb * ways * lw],
            data_rd: vec![0; banks * lw],
            lk_arb: (0..banks)
                .map(|_| Instance::new(RrArbiter::new(g.ports)))
                .collect(),
            m_arb: (0..banks)
                .map(|_| Instance::new(RrArbiter::new(g.mshrs)))
                .collect(),
            mb_arb: Instance::new(RrArbiter::new(banks)),
            comb: Comb::default(),
            comb_inp: Vec::new(),
            comb_valid: false,
            cycle: 0,
            log: None,
        }
    }

    /// As built, with `PG_PROCESSORS` ports.
    pub fn hardware() -> Self {
        Self::new(CacheGeometry::HARDWARE)
    }

    pub fn geometry(&self) -> CacheGeometry {
        self.g
    }

    /// Keep a log of [`CacheEvent`]s from now on.
    pub fn enable_log(&mut self) {
        self.log = Some(Vec::new());
    }
    /// The events logged so far (emptied).
    pub fn take_log(&mut self) -> Vec<CacheEvent> {
        self.log.as_mut().map(std::mem::take).unwrap_or_default()
    }

    // Address fields of a byte address.
    #[inline]
    fn bank_of(&self, a: u32) -> usize {
        ((a >> self.off_w) as usize) & (self.g.banks - 1)
    }
    #[inline]
    fn lset_of(&self, a: u32) -> usize {
        ((a >> (self.off_w + self.bank_bits)) as usize) & (self.g.sets_per_bank() - 1)
    }
    #[inline]
    fn tag_of(&self, a: u32) -> u32 {
        let s = self.off_w + self.set_bits;
        if s >= 32 {
            0
        } else {
            a >> s
        }
    }
    #[inline]
    fn rec_of(&self, a: u32) -> usize {
        ((a >> 4) as usize) & (self.g.line / 16 - 1)
    }

    /// Asynchronous reset: every register, valid and PLRU bit (the arrays keep their contents).
    fn reset(&mut self) {
        self.ent_state.fill(E_FREE);
        self.ent_mshr.fill(0);
        self.ent_addr.fill(0);
        self.m_valid.fill(0);
        self.m_sent.fill(0);
        self.m_line.fill(0);
        self.valid.fill(0);
        self.plru.fill(0);
        self.s1.fill(S1::default());
        self.s2.fill(S2::default());
        self.f1_valid = false;
        self.f1_bank = 0;
        self.f1_line = 0;
        self.f1_data.fill(0);
        self.f2_valid = false;
        self.f2_bank = 0;
        self.f2_lset = 0;
        self.f2_way = 0;
        self.f2_tag = 0;
        self.f2_data.fill(0);
        self.d1.fill(Drain::default());
        self.d2.fill(Drain::default());
        self.hits = 0;
        self.misses = 0;
        self.merges = 0;
        for a in self
            .lk_arb
            .iter_mut()
            .chain(self.m_arb.iter_mut())
            .chain(std::iter::once(&mut self.mb_arb))
        {
            a.reset();
        }
    }

    /// The line address of MSHR `j` of bank `b`, as a byte address.
    fn mshr_addr(&self, b: usize, j: usize) -> u32 {
        self.m_line[b * self.g.mshrs + j] << self.off_w
    }

    /// The last [`CycleModel::eval`] was for inputs `inp` and no edge or reset came since: the
    /// outputs it wrote stand (a parent evaluating twice a cycle may keep them).
    #[inline]
    pub fn evaluated_for(&self, inp: &[u32]) -> bool {
        self.comb_valid && self.comb_inp == inp
    }

    /// Number of MSHRs in use.
    pub fn mshrs_in_use(&self) -> u32 {
        self.m_valid.iter().map(|m| m.count_ones()).sum()
    }

    /// (hits, misses, merges) as the RTL's 32-bit counters.
    pub fn counters(&self) -> (u32, u32, u32) {
        (self.hits, self.misses, self.merges)
    }

    /// Reads waiting on lines (target entries not free).
    pub fn waiting(&self) -> usize {
        self.ent_state.iter().filter(|&&s| s != E_FREE).count()
    }

    /// A one-line description of the state, for stuck-state reports.
    pub fn summary(&self) -> String {
        let st = |s: u8| self.ent_state.iter().filter(|&&x| x == s).count();
        format!(
            "cache: {} MSHRs in use ({} unsent), targets wait {} replay {} busy {}, S1 {:?}",
            self.mshrs_in_use(),
            (0..self.g.banks)
                .map(|b| (self.m_valid[b] & !self.m_sent[b]).count_ones())
                .sum::<u32>(),
            st(E_WAIT),
            st(E_REPLAY),
            st(E_BUSY),
            self.s1.iter().map(|s| s.valid as u8).collect::<Vec<_>>()
        )
    }
}

impl CycleModel for PgCache {
    fn top(&self) -> &str {
        "pm_pg_cache"
    }
    fn ports(&self) -> &PortMap {
        &self.p.map
    }
    fn eval(&mut self, inp: &[u32], out: &mut [u32]) {
        if !self.p.rst_ni.bit(inp) {
            self.reset();
            self.comb_valid = false;
        }
        // The gatherer evaluates the cache twice a cycle with the same inputs (for its outputs,
        // then before its edge): the registers have not moved since, so neither has `comb`.
        if !self.evaluated_for(inp) {
            self.compute(inp);
            self.comb_inp.clear();
            self.comb_inp.extend_from_slice(inp);
            self.comb_valid = true;
        }
        self.write_outputs(out);
    }
    fn tick(&mut self, inp: &[u32]) {
        if !self.p.rst_ni.bit(inp) {
            self.reset();
            self.comb_valid = false;
            self.cycle += 1;
            return;
        }
        // The registers have not moved since eval: its decisions stand if the inputs did.
        if !self.evaluated_for(inp) {
            self.compute(inp);
        }
        self.clock(inp);
    }
    fn trace_signals(&self) -> Vec<TraceSignal> {
        let s = |p: &str, w| TraceSignal {
            path: p.to_string(),
            width: w,
        };
        vec![
            s("s1_valid_q", self.g.banks),
            s("s2_valid_q", self.g.banks),
            s("f1_valid_q", 1),
            s("d2_valid_q", self.g.ports),
        ]
    }
    fn trace_values(&self, values: &mut Vec<u64>) {
        values.clear();
        let mask =
            |f: &dyn Fn(usize) -> bool, n: usize| (0..n).fold(0u64, |m, i| m | (f(i) as u64) << i);
        values.push(mask(&|b| self.s1[b].valid, self.g.banks));
        values.push(mask(&|b| self.s2[b].valid, self.g.banks));
        values.push(self.f1_valid as u64);
        values.push(mask(&|k| self.d2[k].valid, self.g.ports));
    }
    fn describe(&self) -> String {
        self.summary()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Drive one cycle: inputs from `f`, outputs after eval, then the edge.
    fn step(c: &mut Instance<PgCache>, f: &dyn Fn(&PgCachePorts, &mut [u32])) -> Vec<u32> {
        let p = c.model.p.clone();
        c.inp.fill(0);
        p.rst_ni.set(&mut c.inp, 1);
        f(&p, &mut c.inp);
        c.eval();
        let out = c.out.clone();
        c.tick();
        out
    }

    /// A miss fetches the line and answers from it at arrival + 2; the same line then hits two
    /// cycles after its request is taken; a second reader of the missing line merges.
    #[test]
    fn miss_merge_then_hit_timing() {
        let g = CacheGeometry {
            ports: 2,
            id_w: 2,
            bytes: 1024,
            line: 64,
            ways: 2,
            banks: 2,
            mshrs: 2,
        };
        let mut c = Instance::new(PgCache::new(g));
        let p = c.model.p.clone();
        let line: Vec<u32> = (0..16).collect();
        // Port 0 asks for 0x1010 with id 3.
        let o = step(&mut c, &|p, i| {
            p.req_valid_i.set(i, 1);
            p.req_addr_i.words_mut(i)[0] = 0x1010;
            p.req_id_i.set(i, 3);
        });
        assert_eq!(p.req_ready_o.get(&o), 1);
        // Port 1 asks for the same line (record 2) with id 1 one cycle later.
        let o = step(&mut c, &|p, i| {
            p.req_valid_i.set(i, 2);
            p.req_addr_i.words_mut(i)[1] = 0x1020;
            p.req_id_i.set(i, 1 << 2);
        });
        assert_eq!(p.req_ready_o.get(&o), 2);
        // The first missed in S1 (cycle 1): MSHR 0 of bank 0 (line 0x1000 is bank 0) is offered.
        let o = step(&mut c, &|_, _| {});
        assert_eq!(p.mem_req_valid_o.get(&o), 1);
        assert_eq!(p.mem_req_addr_o.get(&o), 0x1000);
        assert_eq!(p.mem_req_id_o.get(&o), 0);
        let o = step(&mut c, &|p, i| p.mem_req_ready_i.set(i, 1));
        assert_eq!(p.mshrs_o.get(&o), 1);
        assert_eq!(c.model.counters(), (0, 1, 1));
        // The line arrives.
        let l2 = line.clone();
        step(&mut c, &move |p, i| {
            p.mem_rsp_valid_i.set(i, 1);
            p.mem_rsp_id_i.set(i, 0);
            p.mem_rsp_data_i.words_mut(i).copy_from_slice(&l2);
        });
        step(&mut c, &|_, _| {});
        // Both ports are drained at arrival + 2 (different ports: both from the line).
        let o = step(&mut c, &|_, _| {});
        assert_eq!(p.rsp_valid_o.get(&o), 3);
        assert_eq!(&p.rsp_data_o.words(&o)[0..4], &[4, 5, 6, 7]);
        assert_eq!(&p.rsp_data_o.words(&o)[4..8], &[8, 9, 10, 11]);
        assert_eq!(p.rsp_id_o.get(&o), 3 | 1 << 2);
        // A hit: taken at t, answered at t + 2.
        let o = step(&mut c, &|p, i| {
            p.req_valid_i.set(i, 1);
            p.req_addr_i.words_mut(i)[0] = 0x1030;
            p.req_id_i.set(i, 0);
        });
        assert_eq!(p.req_ready_o.get(&o), 1);
        let o = step(&mut c, &|_, _| {});
        assert_eq!(p.rsp_valid_o.get(&o), 0);
        let o = step(&mut c, &|_, _| {});
        assert_eq!(p.rsp_valid_o.get(&o), 1);
        assert_eq!(&p.rsp_data_o.words(&o)[0..4], &[12, 13, 14, 15]);
        assert_eq!(c.model.counters(), (1, 1, 1));
        assert_eq!(c.model.waiting(), 0);
    }
}
