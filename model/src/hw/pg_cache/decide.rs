//! The cache's combinational decisions of one cycle ([`Comb`]): arrival and drains, replays,
//! the lookup arbiters, the S1 tag compare, merge or allocation, the arriving line's victim
//! (tree-PLRU) and the memory request. Partners: `edge.rs` (the clock edge that applies them),
//! `hw/pg_cache.rs` (the registers).

use super::{PgCache, E_REPLAY, E_WAIT};

/// The combinational values of one cycle (S0 and S1 decisions).
#[derive(Clone, Debug, Default)]
pub(super) struct Comb {
    pub(super) fill_bank: Option<usize>,
    pub(super) arr_idx: usize,
    /// Per port: the drained id.
    pub(super) drain: Vec<Option<usize>>,
    pub(super) rp_go: Vec<Option<usize>>,
    /// Per bank: the lookup arbiter's requests and the port it grants.
    pub(super) lk_rq: Vec<u32>,
    pub(super) lk: Vec<Option<usize>>,
    pub(super) req_ready: u32,
    pub(super) s1_hit: Vec<Option<usize>>,
    /// Per bank: merged MSHR (`Ok`) or allocated (`Err`), for a missing S1.
    pub(super) s1_miss: Vec<Option<Result<usize, usize>>>,
    pub(super) f1_way: usize,
}

impl PgCache {
    /// Free MSHRs of bank `b` allow a lookup to be admitted.
    #[inline]
    pub(super) fn mshr_ok(&self, b: usize) -> bool {
        let free = self.g.mshrs as u32 - self.m_valid[b].count_ones();
        free >= 2 || (free == 1 && !self.s1[b].valid)
    }

    /// The victim of a set: the lowest invalid way, else the tree-PLRU way.
    pub(super) fn victim(&self, valid: u32, bits: u32) -> usize {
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

    pub(super) fn touched(&self, bits: u32, w: usize) -> u32 {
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
    pub(super) fn compute(&mut self, inp: &[u32]) {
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
    pub(super) fn mem_req(&self) -> Option<(usize, usize)> {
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
}
