//! The cache's outputs (functions of the registers and this cycle's decisions) and its clock
//! edge: array reads and writes (registered, read-first), the target table, MSHRs, the fill
//! and drain pipelines, counters and arbiters. Partners: `decide.rs` (the decisions),
//! `hw/pg_cache.rs` (the registers).

use super::{CacheEvent, PgCache, E_BUSY, E_FREE, E_REPLAY, E_WAIT};

impl PgCache {
    pub(super) fn write_outputs(&self, out: &mut [u32]) {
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
    pub(super) fn clock(&mut self, inp: &[u32]) {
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
