//! Cycle model of `rtl/pm_pg_cache.sv`: the photon gatherer's shared cache in front of the
//! photon-map memory (seed section 7.3.4; geometry and policy ours, docs/gatherer.md "Cache").
//! Tag, victim and PLRU decisions are made by [`SetAssocCache`], the functional cache the
//! bandwidth study reuses; this file adds the RTL's timing (blocking FSM, round-robin port
//! arbiter) and the line data.
//!
//! [`CacheCore`] is the block driven by plain values (the top's model composes it); [`PgCache`]
//! wraps it as a [`CycleModel`] with the RTL module's ports.

use crate::gatherer::cache::{CacheStats, SetAssocCache};
use crate::hw::rr_arbiter::RrArbiter;
use crate::params::{CACHE_BYTES, CACHE_LINE_BYTES, CACHE_WAYS, PG_PROCESSORS};
use crate::sim::{CycleModel, Instance, Port, PortHandle, PortMap, TraceSignal};

/// The FSM's states, numbered as `state_e` in the RTL.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize)]
#[repr(u8)]
pub enum CacheState {
    Idle = 0,
    Look = 1,
    MemReq = 2,
    MemWait = 3,
    Resp = 4,
}

/// Inputs of the cache in one cycle.
#[derive(Clone, Copy, Debug)]
pub struct CacheIn<'a> {
    /// Bit `p`: port `p` requests.
    pub req_valid: u32,
    /// Byte address per port.
    pub req_addr: &'a [u32],
    pub mem_req_ready: bool,
    pub mem_rsp_valid: bool,
    /// One line, little-endian words.
    pub mem_rsp_data: &'a [u32],
}

/// The cache's registers and arrays.
#[derive(Clone, Debug)]
pub struct CacheCore {
    ports: usize,
    tags: SetAssocCache,
    /// Line data per `set * ways + way`, `line / 4` words each.
    data: Vec<u32>,
    arb: Instance<RrArbiter>,
    state: CacheState,
    addr: u32,
    who: usize,
    way: usize,
    hits: u32,
    misses: u32,
    line_words: usize,
}

impl CacheCore {
    /// A cache of the given geometry behind `ports` record ports.
    pub fn new(ports: usize, bytes: usize, line: usize, ways: usize) -> Self {
        let tags = SetAssocCache::new(bytes, line, ways).expect("cache geometry");
        CacheCore {
            ports,
            data: vec![0; bytes / 4],
            tags,
            arb: Instance::new(RrArbiter::new(ports)),
            state: CacheState::Idle,
            addr: 0,
            who: 0,
            way: 0,
            hits: 0,
            misses: 0,
            line_words: line / 4,
        }
    }

    /// As built (params.rs).
    pub fn hardware() -> Self {
        Self::new(PG_PROCESSORS, CACHE_BYTES, CACHE_LINE_BYTES, CACHE_WAYS)
    }

    pub fn line_words(&self) -> usize {
        self.line_words
    }

    /// Asynchronous reset: registers, valid and PLRU bits (tags and data have no reset).
    pub fn reset(&mut self) {
        self.tags.invalidate();
        self.tags.clear_stats();
        self.arb.reset();
        self.state = CacheState::Idle;
        self.addr = 0;
        self.who = 0;
        self.way = 0;
        self.hits = 0;
        self.misses = 0;
    }

    /// `req_ready_o`: the arbiter's grant while idle.
    #[inline]
    pub fn req_ready(&self, req_valid: u32) -> u32 {
        match (self.state, self.arb.grant(req_valid)) {
            (CacheState::Idle, Some(i)) => 1 << i,
            _ => 0,
        }
    }

    #[inline]
    fn hit_way(&self) -> Option<usize> {
        self.tags.probe(self.addr as u64)
    }

    /// `rsp_valid_o` as a bit mask, and the record on `rsp_data_o` (zero when none).
    #[inline]
    pub fn rsp(&self) -> (u32, [u32; 4]) {
        let way = match self.state {
            CacheState::Look => self.hit_way(),
            CacheState::Resp => Some(self.way),
            _ => None,
        };
        match way {
            None => (0, [0; 4]),
            Some(w) => {
                let set = self.tags.set_of(self.addr as u64);
                let base = (set * self.tags.ways() + w) * self.line_words;
                let rec = ((self.addr as usize) % (self.line_words * 4)) / 16;
                let mut d = [0u32; 4];
                d.copy_from_slice(&self.data[base + rec * 4..base + rec * 4 + 4]);
                (1 << self.who, d)
            }
        }
    }

    /// `mem_req_valid_o` and `mem_req_addr_o` (zero when not valid).
    #[inline]
    pub fn mem_req(&self) -> (bool, u32) {
        if self.state == CacheState::MemReq {
            let line = (self.line_words * 4) as u32;
            (true, self.addr & !(line - 1))
        } else {
            (false, 0)
        }
    }

    pub fn state(&self) -> CacheState {
        self.state
    }
    /// (hits, misses, bytes) as the RTL's 32-bit counters.
    pub fn counters(&self) -> (u32, u32, u32) {
        let sh = (self.line_words * 4).trailing_zeros();
        (self.hits, self.misses, self.misses.wrapping_shl(sh))
    }
    /// The functional cache's counters (64-bit, with evictions).
    pub fn stats(&self) -> CacheStats {
        self.tags.stats()
    }
    /// The port being served.
    pub fn serving(&self) -> usize {
        self.who
    }

    /// The clock edge.
    pub fn tick(&mut self, i: &CacheIn) {
        let req = if self.state == CacheState::Idle {
            i.req_valid
        } else {
            0
        };
        let g = self.arb.grant(req);
        self.arb.clock(req, g.is_some());
        match self.state {
            CacheState::Idle => {
                if let Some(p) = g {
                    self.addr = i.req_addr[p];
                    self.who = p;
                    self.state = CacheState::Look;
                }
            }
            CacheState::Look => {
                let set = self.tags.set_of(self.addr as u64);
                match self.hit_way() {
                    Some(w) => {
                        self.tags.touch(set, w);
                        self.tags.count(true, false);
                        self.hits = self.hits.wrapping_add(1);
                        self.state = CacheState::Idle;
                    }
                    None => {
                        let ev = self.tags.would_evict(set);
                        self.tags.count(false, ev);
                        self.misses = self.misses.wrapping_add(1);
                        self.way = self.tags.victim(set);
                        self.state = CacheState::MemReq;
                    }
                }
            }
            CacheState::MemReq => {
                if i.mem_req_ready {
                    self.state = CacheState::MemWait;
                }
            }
            CacheState::MemWait => {
                if i.mem_rsp_valid {
                    let w = self.tags.fill(self.addr as u64);
                    debug_assert_eq!(w, self.way, "victim changed during the fill");
                    let set = self.tags.set_of(self.addr as u64);
                    let base = (set * self.tags.ways() + w) * self.line_words;
                    self.data[base..base + self.line_words]
                        .copy_from_slice(&i.mem_rsp_data[..self.line_words]);
                    self.state = CacheState::Resp;
                }
            }
            CacheState::Resp => self.state = CacheState::Idle,
        }
    }

    /// Register values for waveforms and stuck-state reports.
    pub fn regs(&self) -> [u64; 4] {
        [
            self.state as u64,
            self.addr as u64,
            self.who as u64,
            self.way as u64,
        ]
    }

    pub fn ports(&self) -> usize {
        self.ports
    }
}

/// [`CacheCore`] with the ports of `pm_pg_cache`.
pub struct PgCache {
    ports: PortMap,
    core: CacheCore,
    h: CHandles,
    addr_buf: Vec<u32>,
}

struct CHandles {
    rst_ni: PortHandle,
    req_valid: PortHandle,
    req_ready: PortHandle,
    req_addr: PortHandle,
    rsp_valid: PortHandle,
    rsp_data: PortHandle,
    mreq_valid: PortHandle,
    mreq_ready: PortHandle,
    mreq_addr: PortHandle,
    mrsp_valid: PortHandle,
    mrsp_data: PortHandle,
    hits: PortHandle,
    misses: PortHandle,
    bytes: PortHandle,
    state: PortHandle,
}

impl PgCache {
    /// The ports of `pm_pg_cache` for `n` record ports and `line`-byte lines.
    pub fn port_list(n: usize, line: usize) -> Vec<Port> {
        vec![
            Port::input("rst_ni", 1),
            Port::input("req_valid_i", n),
            Port::output("req_ready_o", n),
            Port::input("req_addr_i", 32 * n),
            Port::output("rsp_valid_o", n),
            Port::output("rsp_data_o", 128),
            Port::output("mem_req_valid_o", 1),
            Port::input("mem_req_ready_i", 1),
            Port::output("mem_req_addr_o", 32)
                .handshake("mem_req_valid_o", Some("mem_req_ready_i")),
            Port::input("mem_rsp_valid_i", 1),
            Port::input("mem_rsp_data_i", line * 8).handshake("mem_rsp_valid_i", None),
            Port::output("hits_o", 32),
            Port::output("misses_o", 32),
            Port::output("bytes_o", 32),
            Port::output("state_o", 3),
        ]
    }

    pub fn new() -> Self {
        let ports = PortMap::new(Self::port_list(PG_PROCESSORS, CACHE_LINE_BYTES));
        let g = |n: &str| ports.handle(n);
        let h = CHandles {
            rst_ni: g("rst_ni"),
            req_valid: g("req_valid_i"),
            req_ready: g("req_ready_o"),
            req_addr: g("req_addr_i"),
            rsp_valid: g("rsp_valid_o"),
            rsp_data: g("rsp_data_o"),
            mreq_valid: g("mem_req_valid_o"),
            mreq_ready: g("mem_req_ready_i"),
            mreq_addr: g("mem_req_addr_o"),
            mrsp_valid: g("mem_rsp_valid_i"),
            mrsp_data: g("mem_rsp_data_i"),
            hits: g("hits_o"),
            misses: g("misses_o"),
            bytes: g("bytes_o"),
            state: g("state_o"),
        };
        PgCache {
            ports,
            core: CacheCore::hardware(),
            h,
            addr_buf: vec![0; PG_PROCESSORS],
        }
    }

    pub fn core(&self) -> &CacheCore {
        &self.core
    }
}

impl Default for PgCache {
    fn default() -> Self {
        Self::new()
    }
}

impl CycleModel for PgCache {
    fn top(&self) -> &str {
        "pm_pg_cache"
    }
    fn ports(&self) -> &PortMap {
        &self.ports
    }
    fn eval(&mut self, inp: &[u32], out: &mut [u32]) {
        let h = &self.h;
        if h.rst_ni.get(inp) == 0 {
            self.core.reset();
        }
        let c = &self.core;
        h.req_ready
            .set(out, c.req_ready(h.req_valid.get(inp) as u32) as u64);
        let (rv, rd) = c.rsp();
        h.rsp_valid.set(out, rv as u64);
        h.rsp_data.words_mut(out).copy_from_slice(&rd);
        let (mv, ma) = c.mem_req();
        h.mreq_valid.set(out, mv as u64);
        h.mreq_addr.set(out, ma as u64);
        let (hi, mi, by) = c.counters();
        h.hits.set(out, hi as u64);
        h.misses.set(out, mi as u64);
        h.bytes.set(out, by as u64);
        h.state.set(out, c.state() as u64);
    }
    fn tick(&mut self, inp: &[u32]) {
        let h = &self.h;
        if h.rst_ni.get(inp) == 0 {
            self.core.reset();
            return;
        }
        self.addr_buf.copy_from_slice(h.req_addr.words(inp));
        let i = CacheIn {
            req_valid: h.req_valid.get(inp) as u32,
            req_addr: &self.addr_buf,
            mem_req_ready: h.mreq_ready.get(inp) != 0,
            mem_rsp_valid: h.mrsp_valid.get(inp) != 0,
            mem_rsp_data: h.mrsp_data.words(inp),
        };
        self.core.tick(&i);
    }
    fn trace_signals(&self) -> Vec<TraceSignal> {
        let s = |p: &str, w| TraceSignal {
            path: p.to_string(),
            width: w,
        };
        vec![
            s("state_q", 3),
            s("addr_q", 32),
            s("who_q", 2),
            s("way_q", 2),
        ]
    }
    fn trace_values(&self, values: &mut Vec<u64>) {
        values.clear();
        values.extend(self.core.regs());
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A miss fetches the line and answers from it; the same line then hits in two cycles.
    #[test]
    fn miss_then_hit_timing() {
        let mut c = CacheCore::new(2, 1024, 64, 2);
        let line: Vec<u32> = (0..16).collect();
        let addrs = [0x1010u32, 0];
        let mut i = CacheIn {
            req_valid: 1,
            req_addr: &addrs,
            mem_req_ready: true,
            mem_rsp_valid: false,
            mem_rsp_data: &line,
        };
        assert_eq!(c.req_ready(1), 1);
        c.tick(&i); // accepted
        i.req_valid = 0;
        assert_eq!(c.state(), CacheState::Look);
        assert_eq!(c.rsp().0, 0);
        c.tick(&i); // miss
        assert_eq!(c.mem_req(), (true, 0x1000));
        c.tick(&i);
        i.mem_rsp_valid = true;
        c.tick(&i); // filled
        i.mem_rsp_valid = false;
        assert_eq!(c.rsp(), (1, [4, 5, 6, 7]));
        c.tick(&i);
        i.req_valid = 1;
        c.tick(&i);
        assert_eq!(c.rsp(), (1, [4, 5, 6, 7]));
        assert_eq!(c.counters(), (0, 1, 64));
        c.tick(&i); // the hit is counted at the edge that ends S_LOOK
        assert_eq!(c.counters(), (1, 1, 64));
    }
}
