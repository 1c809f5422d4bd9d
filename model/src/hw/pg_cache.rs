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

use crate::gatherer::config::{PG_MEM_ID_W, PG_MSHR_ID_W};
use crate::hw::rr_arbiter::RrArbiter;
use crate::params::{
    CACHE_BANKS, CACHE_BYTES, CACHE_LINE_BYTES, CACHE_MSHRS, CACHE_WAYS, PG_PROCESSORS,
};
use crate::sim::{CycleModel, Instance, PortMap, TraceSignal};

/// The cache's parameters (the RTL module's).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct CacheGeometry {
    /// Record-read ports (`NumPorts`).
    pub ports: usize,
    /// Read-tag bits per port (`IdW`).
    pub id_w: usize,
    pub bytes: usize,
    pub line: usize,
    pub ways: usize,
    pub banks: usize,
    /// MSHRs per bank.
    pub mshrs: usize,
}

impl CacheGeometry {
    /// As built (params.rs, gatherer/config.rs).
    pub const HARDWARE: CacheGeometry = CacheGeometry {
        ports: PG_PROCESSORS,
        id_w: PG_MEM_ID_W,
        bytes: CACHE_BYTES,
        line: CACHE_LINE_BYTES,
        ways: CACHE_WAYS,
        banks: CACHE_BANKS,
        mshrs: CACHE_MSHRS,
    };

    /// The package's `PG_MSHR_ID_W` is the hardware cache's memory tag width.
    const _MEM_ID: () = assert!(
        PG_MSHR_ID_W == (CACHE_BANKS * CACHE_MSHRS).trailing_zeros() as usize
            && (CACHE_BANKS * CACHE_MSHRS).is_power_of_two()
    );

    /// The hardware cache with `ports` record ports.
    pub fn with_ports(ports: usize) -> Self {
        CacheGeometry {
            ports,
            ..Self::HARDWARE
        }
    }

    pub fn sets(&self) -> usize {
        self.bytes / (self.line * self.ways)
    }
    pub fn sets_per_bank(&self) -> usize {
        self.sets() / self.banks
    }
    /// Width of the memory port's tags (`MemIdW`).
    pub fn mem_id_w(&self) -> usize {
        clog2(self.banks * self.mshrs).max(1)
    }
    /// Width of `mshrs_o` (`CntW`).
    pub fn count_w(&self) -> usize {
        clog2(self.banks * self.mshrs + 1)
    }
    fn check(&self) {
        let p2 = |x: usize| x.is_power_of_two();
        assert!((1..=16).contains(&self.ports), "1 to 16 ports");
        assert!((1..=5).contains(&self.id_w), "1 to 5 id bits");
        assert!(
            p2(self.line) && self.line >= 16 && self.line <= 128,
            "line bytes"
        );
        assert!(p2(self.ways) && self.ways <= 16, "ways");
        assert!(
            p2(self.banks) && p2(self.mshrs) && self.mshrs <= 32,
            "banks, MSHRs"
        );
        assert!(self.banks * self.mshrs >= 2, "at least 2 MSHRs in all");
        assert!(
            p2(self.sets()) && self.sets() >= self.banks,
            "a power-of-two number of sets, at least one per bank"
        );
    }
}

fn clog2(x: usize) -> usize {
    if x <= 1 {
        0
    } else {
        (usize::BITS - (x - 1).leading_zeros()) as usize
    }
}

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

/// The combinational values of one cycle (S0 and S1 decisions).
#[derive(Clone, Debug, Default)]
struct Comb {
    fill_bank: Option<usize>,
    arr_idx: usize,
    /// Per port: the drained id.
    drain: Vec<Option<usize>>,
    rp_go: Vec<Option<usize>>,
    /// Per bank: the lookup arbiter's requests and the port it grants.
    lk_rq: Vec<u32>,
    lk: Vec<Option<usize>>,
    req_ready: u32,
    s1_hit: Vec<Option<usize>>,
    /// Per bank: merged MSHR (`Ok`) or allocated (`Err`), for a missing S1.
    s1_miss: Vec<Option<Result<usize, usize>>>,
    f1_way: usize,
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

    /// Free MSHRs of bank `b` allow a lookup to be admitted.
    #[inline]
    fn mshr_ok(&self, b: usize) -> bool {
        let free = self.g.mshrs as u32 - self.m_valid[b].count_ones();
        free >= 2 || (free == 1 && !self.s1[b].valid)
    }

    /// The victim of a set: the lowest invalid way, else the tree-PLRU way.
    fn victim(&self, valid: u32, bits: u32) -> usize {
        let ways = self.g.ways;
        if let Some(w) = (0..ways).find(|&w| valid >> w & 1 == 0) {
            return w;
        }
        let mut node = 1usize;
        while node < ways {
            node = 2 * node + ((bits >> node) & 1) as usize;
        }
        node - ways
    }

    fn touched(&self, bits: u32, w: usize) -> u32 {
        let mut b = bits;
        let mut node = w + self.g.ways;
        while node > 1 {
            let parent = node / 2;
            if node & 1 == 1 {
                b &= !(1 << parent);
            } else {
                b |= 1 << parent;
            }
            node = parent;
        }
        b
    }

    /// S0 and S1 decisions for inputs `inp` (into `self.comb`).
    fn compute(&mut self, inp: &[u32]) {
        let g = self.g;
        let p = &self.p;
        let mut c = std::mem::take(&mut self.comb);
        c.drain.clear();
        c.drain.resize(g.ports, None);
        c.rp_go.clear();
        c.rp_go.resize(g.banks, None);
        c.lk.clear();
        c.lk.resize(g.banks, None);
        c.lk_rq.clear();
        c.lk_rq.resize(g.banks, 0);
        c.s1_hit.clear();
        c.s1_hit.resize(g.banks, None);
        c.s1_miss.clear();
        c.s1_miss.resize(g.banks, None);
        // Arrival and drains.
        let arr = p.mem_rsp_valid_i.bit(inp);
        let arr_id = p.mem_rsp_id_i.get(inp) as usize;
        let mb = g.mshrs.trailing_zeros();
        c.arr_idx = arr_id & (g.mshrs - 1);
        c.fill_bank = arr.then_some((arr_id >> mb) & (g.banks - 1));
        let ids = 1usize << g.id_w;
        if arr {
            for k in 0..g.ports {
                c.drain[k] = (0..ids).find(|&i| {
                    let e = k * ids + i;
                    self.ent_state[e] == E_WAIT && self.ent_mshr[e] == arr_id
                });
            }
        }
        // Replays.
        let mut cand = [None::<usize>; 16];
        if self.ent_state.contains(&E_REPLAY) {
            for (b, cb) in cand.iter_mut().enumerate().take(g.banks) {
                if c.fill_bank == Some(b) || !self.mshr_ok(b) {
                    continue;
                }
                *cb = (0..self.ent_state.len()).find(|&e| {
                    self.ent_state[e] == E_REPLAY
                        && self.bank_of(self.ent_addr[e] << 4) == b
                        && c.drain[e / ids].is_none()
                });
            }
        }
        let mut port_taken: u32 = 0;
        for (k, d) in c.drain.iter().enumerate() {
            if d.is_some() {
                port_taken |= 1 << k;
            }
        }
        for b in 0..g.banks {
            if let Some(e) = cand[b] {
                let blocked = (0..b).any(|x| cand[x].is_some_and(|f| f / ids == e / ids));
                if !blocked {
                    c.rp_go[b] = Some(e);
                    port_taken |= 1 << (e / ids);
                }
            }
        }
        // New lookups.
        let rv = p.req_valid_i.get(inp) as u32;
        let addrs = p.req_addr_i.words(inp);
        c.req_ready = 0;
        for b in 0..g.banks {
            let free = c.fill_bank != Some(b) && c.rp_go[b].is_none() && self.mshr_ok(b);
            let mut rq = 0u32;
            if free {
                for (k, &a) in addrs.iter().enumerate().take(g.ports) {
                    if rv >> k & 1 == 1 && port_taken >> k & 1 == 0 && self.bank_of(a) == b {
                        rq |= 1 << k;
                    }
                }
            }
            c.lk_rq[b] = rq;
            c.lk[b] = self.lk_arb[b].grant(rq);
            if let Some(k) = c.lk[b] {
                c.req_ready |= 1 << k;
            }
        }
        // S1.
        for b in 0..g.banks {
            let s = self.s1[b];
            if !s.valid {
                continue;
            }
            let a = s.addr << 4;
            let (ls, t) = (self.lset_of(a), self.tag_of(a));
            let vbits = self.valid[b * g.sets_per_bank() + ls];
            let hit = (0..g.ways).find(|&w| {
                let tw =
                    if self.f2_valid && self.f2_bank == b && self.f2_lset == ls && self.f2_way == w
                    {
                        self.f2_tag
                    } else {
                        self.tag_rd[b * g.ways + w]
                    };
                vbits >> w & 1 == 1 && tw == t
            });
            c.s1_hit[b] = hit;
            if hit.is_none() {
                let line = a >> self.off_w;
                let mv = self.m_valid[b];
                let merge = (0..g.mshrs)
                    .find(|&j| mv >> j & 1 == 1 && self.m_line[b * g.mshrs + j] == line);
                c.s1_miss[b] = Some(match merge {
                    Some(j) => Ok(j),
                    None => Err((0..g.mshrs).find(|&j| mv >> j & 1 == 0).unwrap_or(0)),
                });
            }
        }
        // The arriving line's victim.
        let fa = self.f1_line << self.off_w;
        let fi = self.f1_bank * g.sets_per_bank() + self.lset_of(fa);
        c.f1_way = self.victim(self.valid[fi], self.plru[fi]);
        self.comb = c;
    }

    /// The memory request: (valid, bank, index).
    fn mem_req(&self) -> Option<(usize, usize)> {
        let mut mreq = 0u32;
        let mut idx = [0usize; 16];
        for (b, ib) in idx.iter_mut().enumerate().take(self.g.banks) {
            let pend = self.m_valid[b] & !self.m_sent[b];
            if pend == 0 {
                continue;
            }
            if let Some(j) = self.m_arb[b].grant(pend) {
                *ib = j;
                mreq |= 1 << b;
            }
        }
        self.mb_arb.grant(mreq).map(|b| (b, idx[b]))
    }

    /// The line address of MSHR `j` of bank `b`, as a byte address.
    fn mshr_addr(&self, b: usize, j: usize) -> u32 {
        self.m_line[b * self.g.mshrs + j] << self.off_w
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

    fn write_outputs(&self, out: &mut [u32]) {
        let (g, p) = (self.g, &self.p);
        p.req_ready_o.set(out, self.comb.req_ready as u64);
        let mut rv = 0u64;
        let mut rid = 0u64;
        let data = p.rsp_data_o.words_mut(out);
        data.fill(0);
        for k in 0..g.ports {
            let d = self.d2[k];
            if d.valid {
                rv |= 1 << k;
                rid |= (d.id as u64) << (k * g.id_w);
                data[4 * k..4 * k + 4].copy_from_slice(&self.f2_data[4 * d.rec..4 * d.rec + 4]);
            }
        }
        let lw = self.line_words;
        for (b, s) in self.s2.iter().enumerate() {
            if s.valid {
                let k = s.port;
                rv |= 1 << k;
                rid |= (s.id as u64) << (k * g.id_w);
                let src = &self.data_rd[b * lw + 4 * s.rec..b * lw + 4 * s.rec + 4];
                data[4 * k..4 * k + 4].copy_from_slice(src);
            }
        }
        p.rsp_valid_o.set(out, rv);
        // rsp_id_o is at most 16 x 5 bits: write it word by word.
        let idw = p.rsp_id_o.words_mut(out);
        idw.fill(0);
        for k in 0..g.ports {
            let v = (rid >> (k * g.id_w)) & ((1 << g.id_w) - 1);
            crate::sim::set_bits(idw, k * g.id_w, g.id_w, v);
        }
        match self.mem_req() {
            Some((b, j)) => {
                p.mem_req_valid_o.set(out, 1);
                p.mem_req_addr_o.set(out, self.mshr_addr(b, j) as u64);
                p.mem_req_id_o.set(out, (b * g.mshrs + j) as u64);
            }
            None => {
                p.mem_req_valid_o.set(out, 0);
                p.mem_req_addr_o.set(out, 0);
                p.mem_req_id_o.set(out, 0);
            }
        }
        p.hits_o.set(out, self.hits as u64);
        p.misses_o.set(out, self.misses as u64);
        p.merges_o.set(out, self.merges as u64);
        p.bytes_o
            .set(out, self.misses.wrapping_shl(self.off_w) as u64);
        p.mshrs_o.set(out, self.mshrs_in_use() as u64);
    }

    /// The clock edge (after [`Self::compute`] for the same inputs).
    fn clock(&mut self, inp: &[u32]) {
        let g = self.g;
        let ids = 1usize << g.id_w;
        let spb = g.sets_per_bank();
        let lw = self.line_words;
        let c = std::mem::take(&mut self.comb);
        let cyc = self.cycle;
        let arr = c.fill_bank.is_some();
        let arr_id = self.p.mem_rsp_id_i.get(inp) as usize;
        let req_ready_in = self.p.mem_req_ready_i.bit(inp);
        // Memory request arbiters (their grants from the pre-edge state).
        let mreq = self.mem_req();
        let mut pend = [0u32; 16];
        let mut mq_valid = 0u32;
        for (b, pb) in pend.iter_mut().enumerate().take(g.banks) {
            *pb = self.m_valid[b] & !self.m_sent[b];
            if *pb != 0 {
                mq_valid |= 1 << b;
            }
        }
        // Array reads and writes (registered read, read-first).
        let mut ops = [None::<(usize, usize, u32)>; 16];
        for (b, o) in ops.iter_mut().enumerate().take(g.banks) {
            *o = {
                if let Some(e) = c.rp_go[b] {
                    Some((e / ids, e % ids, self.ent_addr[e]))
                } else {
                    c.lk[b].map(|k| {
                        let a = self.p.req_addr_i.words(inp)[k];
                        let id =
                            crate::sim::get_bits(self.p.req_id_i.words(inp), k * g.id_w, g.id_w)
                                as usize;
                        (k, id, a >> 4)
                    })
                }
            };
        }
        for (b, op) in ops.iter().enumerate().take(g.banks) {
            if let Some((_, _, a)) = op {
                let ls = self.lset_of(a << 4);
                for w in 0..g.ways {
                    self.tag_rd[b * g.ways + w] = self.tag_mem[(b * g.ways + w) * spb + ls];
                }
            }
            if let Some(w) = c.s1_hit[b] {
                let ls = self.lset_of(self.s1[b].addr << 4);
                let src = ((b * spb + ls) * g.ways + w) * lw;
                let (dm, dr) = (&self.data_mem, &mut self.data_rd);
                dr[b * lw..(b + 1) * lw].copy_from_slice(&dm[src..src + lw]);
            }
        }
        let f1_addr = self.f1_line << self.off_w;
        let f1_lset = self.lset_of(f1_addr);
        let f1_tag = self.tag_of(f1_addr);
        if self.f1_valid {
            let b = self.f1_bank;
            let w = c.f1_way;
            self.tag_mem[(b * g.ways + w) * spb + f1_lset] = f1_tag;
            let dst = ((b * spb + f1_lset) * g.ways + w) * lw;
            self.data_mem[dst..dst + lw].copy_from_slice(&self.f1_data);
        }
        // Logs.
        if let Some(log) = &mut self.log {
            for b in 0..g.banks {
                if self.s1[b].valid {
                    log.push(CacheEvent::Lookup {
                        cycle: cyc,
                        addr: self.s1[b].addr << 4,
                        hit: c.s1_hit[b].is_some(),
                    });
                }
            }
            if self.f1_valid {
                log.push(CacheEvent::Fill {
                    cycle: cyc,
                    addr: f1_addr,
                    way: c.f1_way,
                });
            }
        }
        // Target entries.
        if arr {
            for e in 0..self.ent_state.len() {
                if self.ent_state[e] == E_WAIT && self.ent_mshr[e] == arr_id {
                    self.ent_state[e] = if c.drain[e / ids] == Some(e % ids) {
                        E_FREE
                    } else {
                        E_REPLAY
                    };
                }
            }
        }
        for e in c.rp_go.iter().flatten() {
            self.ent_state[*e] = E_BUSY;
        }
        for b in 0..g.banks {
            let s = self.s1[b];
            if !s.valid {
                continue;
            }
            let e = s.port * ids + s.id;
            match (c.s1_hit[b], c.s1_miss[b]) {
                (Some(_), _) => self.ent_state[e] = E_FREE,
                (None, Some(m)) => {
                    let j = match m {
                        Ok(j) | Err(j) => j,
                    };
                    let merge_arr = m.is_ok() && c.fill_bank == Some(b) && c.arr_idx == j;
                    self.ent_state[e] = if merge_arr { E_REPLAY } else { E_WAIT };
                    self.ent_mshr[e] = b * g.mshrs + j;
                    self.ent_addr[e] = s.addr;
                }
                (None, None) => unreachable!("an S1 lookup either hits or misses"),
            }
        }
        // MSHRs.
        let (arr_b, arr_j) = (c.fill_bank.unwrap_or(0), c.arr_idx);
        let arr_line = self.m_line[arr_b * g.mshrs + arr_j];
        if arr {
            self.m_valid[arr_b] &= !(1 << arr_j);
        }
        for b in 0..g.banks {
            if let Some(Err(j)) = c.s1_miss[b] {
                self.m_valid[b] |= 1 << j;
                self.m_sent[b] &= !(1 << j);
                self.m_line[b * g.mshrs + j] = self.s1[b].addr >> (self.off_w - 4);
            }
        }
        if let (Some((b, j)), true) = (mreq, req_ready_in) {
            self.m_sent[b] |= 1 << j;
        }
        // Valid and PLRU bits.
        for b in 0..g.banks {
            if let Some(w) = c.s1_hit[b] {
                let i = b * spb + self.lset_of(self.s1[b].addr << 4);
                self.plru[i] = self.touched(self.plru[i], w);
            }
        }
        if self.f1_valid {
            let i = self.f1_bank * spb + f1_lset;
            self.valid[i] |= 1 << c.f1_way;
            self.plru[i] = self.touched(self.plru[i], c.f1_way);
        }
        // Counters (from the pre-edge S1).
        for b in 0..g.banks {
            if !self.s1[b].valid {
                continue;
            }
            match (c.s1_hit[b], c.s1_miss[b]) {
                (Some(_), _) => self.hits = self.hits.wrapping_add(1),
                (None, Some(Err(_))) => self.misses = self.misses.wrapping_add(1),
                _ => self.merges = self.merges.wrapping_add(1),
            }
        }
        // Pipeline.
        for (b, op) in ops.iter().enumerate().take(g.banks) {
            let s1 = self.s1[b];
            self.s2[b].valid = c.s1_hit[b].is_some();
            if self.s2[b].valid {
                self.s2[b].port = s1.port;
                self.s2[b].id = s1.id;
                self.s2[b].rec = self.rec_of(s1.addr << 4);
            }
            self.s1[b].valid = op.is_some();
            if let Some((k, id, a)) = *op {
                self.s1[b].port = k;
                self.s1[b].id = id;
                self.s1[b].addr = a;
            }
        }
        let f1_valid_old = self.f1_valid;
        self.f2_valid = f1_valid_old;
        if f1_valid_old {
            self.f2_bank = self.f1_bank;
            self.f2_lset = f1_lset;
            self.f2_way = c.f1_way;
            self.f2_tag = f1_tag;
            std::mem::swap(&mut self.f2_data, &mut self.f1_data);
        }
        self.f1_valid = arr;
        if arr {
            self.f1_bank = arr_b;
            self.f1_line = arr_line;
            self.f1_data
                .copy_from_slice(&self.p.mem_rsp_data_i.words(inp)[..lw]);
        }
        for k in 0..g.ports {
            self.d2[k].valid = self.d1[k].valid;
            if self.d1[k].valid {
                self.d2[k].id = self.d1[k].id;
                self.d2[k].rec = self.d1[k].rec;
            }
            // d1 from the pre-edge entry address (the entry is freed at this edge).
            self.d1[k].valid = c.drain[k].is_some();
            if let Some(i) = c.drain[k] {
                self.d1[k].id = i;
                self.d1[k].rec = self.rec_of(self.ent_addr[k * ids + i] << 4);
            }
        }
        // Arbiters.
        for b in 0..g.banks {
            let rq = c.lk_rq[b];
            self.lk_arb[b].clock(rq, c.lk[b].is_some());
        }
        let mb_gnt = self.mb_arb.grant(mq_valid);
        for (b, &pb) in pend.iter().enumerate().take(g.banks) {
            let ack = mb_gnt == Some(b) && req_ready_in;
            self.m_arb[b].clock(pb, ack);
        }
        self.mb_arb
            .clock(mq_valid, mb_gnt.is_some() && req_ready_in);
        self.comb = c;
        self.comb_valid = false;
        self.cycle += 1;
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
        }
        self.compute(inp);
        self.comb_inp.clear();
        self.comb_inp.extend_from_slice(inp);
        self.comb_valid = true;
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
        if !(self.comb_valid && self.comb_inp == inp) {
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
