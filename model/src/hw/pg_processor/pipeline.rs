//! The photon processor's clock edge: job acceptance and setup, the request register, the
//! scheduler S0, the check pipeline S1..S3 with the traversal step, stack pops, the k-list
//! insertion pipeline I0..I7 and the memories (read-first), with the round-robin pick the RTL
//! uses. Partners: `state.rs` (the registers), `finish.rs` (the finish unit it calls),
//! `rtl/pm_pg_processor.sv`.

use super::fields::{fp, Offsets};
use super::finish::{finish_step, FinCtx};
use super::state::{Ent, Ins, Op, Pay, Regs, Thread, S2, S3};
use super::{FinState, PgProcessor, ProcMutation, ThState};
use crate::gatherer::config::{
    job_kind, record_addr, PgMapConfig, K_MAX, LIST_BANKS, LIST_ROW, STACK_DEPTH,
};
use crate::gatherer::datapath::{self, mul_q14, photon_angles_q14, sin_q14};
use crate::hw::rr_arbiter::rr_first;
use crate::sim::get_bits;

/// Round robin: the first requester in `mask` (bit j: thread j, no bit at or above `n`) at or
/// after `ptr` (0 if none), as the RTL's `rr_pick` ([`rr_first`]; the callers keep their
/// requesters as masks).
#[inline]
pub(super) fn rr_pick_mask(mask: u64, ptr: usize, n: usize) -> usize {
    debug_assert!((1..=64).contains(&n) && (n == 64 || mask >> n == 0));
    rr_first(mask, ptr % n).unwrap_or(0)
}

/// The pre-edge threads by state, as masks (bit t: thread t): one scan of the threads per
/// edge instead of one per unit that picks a thread (job acceptance, request register, pops,
/// finish hand-over each scanned all of them).
#[derive(Clone, Copy, Debug, Default)]
pub(super) struct ThMasks {
    pub(super) free: u64,
    pub(super) req: u64,
    /// `Pop` with an entry on the stack (a pop request).
    pub(super) pop: u64,
    /// `Pop` with an empty stack (the traversal ends).
    pub(super) pop_empty: u64,
    pub(super) done: u64,
}

impl ThMasks {
    /// Without a branch per thread (a `match` on the state mispredicted at every thread).
    pub(super) fn of(th: &[Thread]) -> ThMasks {
        let mut by_state = [0u64; 8];
        let mut empty = 0u64;
        for (t, x) in th.iter().enumerate() {
            by_state[x.state as usize] |= 1 << t;
            empty |= u64::from(x.sp == 0) << t;
        }
        let pop = by_state[ThState::Pop as usize];
        ThMasks {
            free: by_state[ThState::Free as usize],
            req: by_state[ThState::Req as usize],
            pop: pop & !empty,
            pop_empty: pop & empty,
            done: by_state[ThState::Done as usize],
        }
    }
}

/// The RTL's `bound_of`.
pub(super) fn bound_of(t: &Thread, mc: &PgMapConfig) -> u64 {
    if t.full {
        t.bd2
    } else {
        mc.max_radius2
    }
}

impl PgProcessor {
    /// The clock edge (reset inactive): the RTL's always_comb next-state logic, computed from
    /// the registers before the edge (`o`) into `n`; memory reads see the arrays before this
    /// edge's writes (read-first).
    pub(super) fn step(&mut self, inp: &[u32]) {
        if std::mem::take(&mut self.next_stale) {
            self.next.clone_from(&self.r);
            self.next.th.dirty = 0;
        } else {
            self.next.sync_from(&self.r);
        }
        let PgProcessor {
            p,
            params,
            threads,
            off,
            bounds,
            maps,
            r: o,
            next: n,
            m,
            mutation,
            stats,
            ..
        } = self;
        let o: &Regs = o;
        let off: &Offsets = off;
        let nt = *threads;
        let mutation = *mutation;
        let maps = *maps;
        let map_of = |k: u8| maps[(k == job_kind::CAUSTIC) as usize];
        stats.cycles += 1;

        let tm = ThMasks::of(&o.th[..nt]);

        // ---- Job acceptance (lowest free thread).
        let job_valid = p.job_valid_i.bit(inp);
        let jsel = if tm.free != 0 {
            tm.free.trailing_zeros() as usize
        } else {
            0
        };
        let job_take = job_valid && tm.free != 0;
        let jkind = p.job_kind_i.get(inp) as u8;
        let jbits = p.job_bits_i.words(inp);
        let mut job_we = false;
        let mut su1_v = false;
        // The RTL registers the offered word's direction whatever happens.
        let su1_dir = off.decode_dir(jbits, jkind);
        if job_take {
            let jin = off.decode(jbits, jkind);
            let jmc = map_of(jkind);
            let zero =
                (jkind == job_kind::FINAL_GATHER && !jin.hit) || jmc.nodes == 0 || jmc.k == 0;
            job_we = true;
            let t = &mut n.th[jsel];
            t.state = if zero { ThState::Done } else { ThState::Setup };
            t.kind = jkind;
            t.qx = jin.x;
            t.node = 1;
            t.sp = 0;
            t.cnt = 0;
            t.full = false;
            t.bd2 = 0;
            su1_v = !zero;
            stats.jobs += 1;
        }
        // Setup stage 1 -> 2: ROM lookups; stage 2: the normal.
        let d = o.su1_dir;
        let at = u32::from(d.theta >> 4);
        let ap = u32::from(d.phi >> 3);
        let su1_sc = [
            sin_q14(at),
            datapath::cos_q14(at),
            sin_q14(ap),
            datapath::cos_q14(ap),
        ];
        if o.su2_v {
            let sc = o.su2_sc;
            let t = &mut n.th[o.su2_th];
            t.qn = [mul_q14(sc[0], sc[3]), mul_q14(sc[0], sc[2]), sc[1]];
            t.state = ThState::Req;
        }
        n.su1_v = su1_v;
        n.su1_th = jsel;
        n.su1_dir = su1_dir;
        n.su2_v = o.su1_v;
        n.su2_th = o.su1_th;
        n.su2_sc = su1_sc;

        // ---- Request register.
        let ready = p.mem_req_ready_i.bit(inp);
        let slot = !o.rq_v || ready;
        if slot {
            n.rq_v = false;
        }
        if slot && tm.req != 0 {
            let w = rr_pick_mask(tm.req, o.rq_ptr, nt);
            let mc = map_of(o.th[w].kind);
            n.rq_v = true;
            n.rq_addr = record_addr(mc.base, o.th[w].node);
            n.rq_id = w;
            n.rq_ptr = (w + 1) % nt;
            n.th[w].state = ThState::Wait;
        }

        // ---- Finish unit's read-out request (from its registers).
        let f = &o.f;
        let f_rows = f.n.div_ceil(LIST_ROW);
        let ro_v = f.st == FinState::List && f.ronext != f_rows && f.rowait == 0;

        // ---- Scheduler S0.
        let any_full = o.rsp_full != 0;
        let sc_w = rr_pick_mask(o.rsp_full, o.sc_ptr, nt);
        let sc_rec = !ro_v && any_full;
        if sc_rec {
            n.rsp_full &= !(1 << sc_w);
            n.sc_ptr = (sc_w + 1) % nt;
            stats.records += 1;
        }
        if ro_v {
            stats.readouts += 1;
        }
        let rsp_valid = p.mem_rsp_valid_i.bit(inp);
        let mut rsp_id = p.mem_rsp_id_i.get(inp) as usize;
        if mutation == Some(ProcMutation::SwapTag) {
            rsp_id ^= 1;
        }
        // The RTL uses the low $clog2(Threads) bits of the tag.
        let rsp_id = rsp_id & ((1 << crate::hw::fifo::ptr_width(nt)) - 1);
        if rsp_valid && rsp_id < nt {
            n.rsp_full |= 1 << rsp_id;
        }

        // ---- S1: the buffered record against the thread's query position.
        let rec = m.rsp_rdata;
        let s1t = o.th[o.s1.th.min(nt - 1)];
        let rp = [
            get_bits(&rec, 0, 16) as u16,
            get_bits(&rec, 16, 16) as u16,
            get_bits(&rec, 32, 16) as u16,
        ];
        let pay = Pay {
            power: [
                fp(get_bits(&rec, 48, 16)),
                fp(get_bits(&rec, 64, 16)),
                fp(get_bits(&rec, 80, 16)),
            ],
            ravg: get_bits(&rec, 96, 16) as u16,
            theta7: get_bits(&rec, 114, 7) as u8,
            phi7: get_bits(&rec, 121, 7) as u8,
        };
        let dd = [0, 1, 2].map(|a| i64::from(rp[a]) - i64::from(s1t.qx[a]));
        n.s2 = S2 {
            op: o.s1,
            node: s1t.node,
            dd,
            sq: dd.map(|x| (x * x) as u64),
            psc: photon_angles_q14(pay.theta7, pay.phi7),
            pay,
            axis: get_bits(&rec, 112, 2) as u8,
        };
        if o.s1.v && !o.s1.ro {
            stats.busy_s1 += 1;
        }

        // ---- S2.
        let s2 = &o.s2;
        let s2n = o.th[s2.op.th.min(nt - 1)].qn;
        let disc_dot: i64 = (0..3).map(|a| s2.dd[a] * i64::from(s2n[a])).sum();
        let (b2, nbit) = match s2.axis {
            a @ 0..=2 => (s2.sq[a as usize], s2.dd[a as usize] < 0),
            _ => (0, false),
        };
        n.s3 = S3 {
            op: s2.op,
            node: s2.node,
            d2: s2.sq.iter().sum(),
            wq: [
                mul_q14(s2.psc[0], s2.psc[3]),
                mul_q14(s2.psc[0], s2.psc[2]),
                s2.psc[1],
            ],
            disc: disc_dot.unsigned_abs(),
            b2,
            nbit,
            axis: s2.axis,
            pay: s2.pay,
        };

        // ---- S3: acceptance and the traversal step.
        let s3 = &o.s3;
        let s3th = s3.op.th.min(nt - 1);
        let t3 = o.th[s3th];
        let mc3 = map_of(t3.kind);
        let ff_dot: i64 = (0..3)
            .map(|a| i64::from(s3.wq[a]) * i64::from(t3.qn[a]))
            .sum();
        let acc = s3.d2 <= mc3.max_radius2
            && (!mc3.ff_en || ff_dot < 0)
            && u128::from(s3.disc) << 8 <= u128::from(mc3.disc_lim);
        let node = u64::from(s3.node);
        let nodes = u64::from(mc3.nodes);
        let kids = s3.axis != 3 && 2 * node <= nodes;
        let near = 2 * node + u64::from(s3.nbit);
        let far = 2 * node + u64::from(!s3.nbit);
        let near_ok = kids && near <= nodes;
        let far_ok = kids && far <= nodes;
        let push =
            far_ok && (s3.b2 <= bound_of(&t3, &mc3) || mutation == Some(ProcMutation::NoEarlyCull));
        let s3_rec = s3.op.v && !s3.op.ro;
        let s3_ins = s3_rec && acc;
        let mut stk_write = None;
        if s3_rec {
            if push {
                stk_write = Some((
                    s3th * STACK_DEPTH + t3.sp % STACK_DEPTH,
                    (far as u32, s3.b2 as u32),
                ));
                n.th[s3th].sp = t3.sp + 1;
            } else if far_ok {
                stats.early_culled += 1;
            }
            if near_ok {
                n.th[s3th].node = near as u32;
                n.th[s3th].state = ThState::Req;
            } else {
                n.th[s3th].state = ThState::Pop;
            }
            if acc {
                stats.inserted += 1;
                if t3.cnt < K_MAX {
                    n.th[s3th].cnt = t3.cnt + 1;
                }
            }
        }

        // ---- Stack pops.
        let mut ends = tm.pop_empty;
        while ends != 0 {
            n.th[ends.trailing_zeros() as usize].state = ThState::Done;
            ends &= ends - 1;
        }
        let pop_go = tm.pop != 0;
        let pop_w = rr_pick_mask(tm.pop, o.pop_ptr, nt);
        let mut stk_read = None;
        if pop_go {
            let sp = o.th[pop_w].sp;
            stk_read = Some(pop_w * STACK_DEPTH + (sp - 1) % STACK_DEPTH);
            n.th[pop_w].sp = sp - 1;
            n.th[pop_w].state = ThState::PopW;
            n.pop_ptr = (pop_w + 1) % nt;
        }
        if o.pk_v {
            let t = &o.th[o.pk_th];
            let (node, b2) = m.stk_rdata;
            if u64::from(b2) <= bound_of(t, &map_of(t.kind)) {
                n.th[o.pk_th].node = node;
                n.th[o.pk_th].state = ThState::Req;
            } else {
                n.th[o.pk_th].state = ThState::Pop;
                stats.culled += 1;
            }
        }
        n.pk_v = pop_go;
        n.pk_th = pop_w;

        // ---- Insertion pipeline. Bank reads for the ops entering each stage first (the
        // memories are read-first: each bank's read below happens before its write).
        let mut bank_read: [Option<usize>; LIST_BANKS] = [None; LIST_BANKS];
        if s3_ins || (s3.op.v && s3.op.ro && s3.op.row == 0) {
            bank_read[0] = Some(s3th);
        }
        for (b, read) in bank_read.iter_mut().enumerate().skip(1) {
            let s = &o.ins[b - 1];
            if s.op.v && (!s.op.ro || s.op.row == b) {
                *read = Some(s.op.th.min(nt - 1));
            }
        }
        let tie = mutation == Some(ProcMutation::TieLargerNode);
        let mut ro_row: Option<[Pay; LIST_ROW]> = None;
        let mut carry = [(Ent::default(), false); LIST_BANKS];
        for b in 0..LIST_BANKS {
            let s = &o.ins[b];
            // A stage without an op only passes its entry on, invalid.
            carry[b] = (s.c, false);
            let mut write: Option<(usize, [Ent; LIST_ROW])> = None;
            if s.op.v {
                let th = s.op.th.min(nt - 1);
                let e = &m.bank_rdata[b];
                let ins_op = !s.op.ro;
                let we = ins_op && s.cv;
                let ev = |i: usize| b * LIST_ROW + i < s.cnt;
                // The compares and the shifted row only matter to a write (the bound of an op
                // without a carried entry is the row as read), and the row is built only then.
                let nw = we.then(|| {
                    let lt: [bool; LIST_ROW] = std::array::from_fn(|i| ev(i) && e[i].lt(&s.c, tie));
                    let last = LIST_ROW - 1;
                    carry[b] = (if lt[last] { s.c } else { e[last] }, lt[last] || ev(last));
                    std::array::from_fn(|i| {
                        if lt[i] {
                            e[i]
                        } else if i == 0 || lt[i - 1] {
                            s.c
                        } else {
                            e[i - 1]
                        }
                    })
                });
                if ins_op {
                    let k = map_of(o.th[th].kind).k;
                    let kk = if mutation == Some(ProcMutation::BoundOffByOne) {
                        k
                    } else {
                        k.wrapping_sub(1)
                    };
                    if usize::from(kk) / LIST_ROW == b && s.cnt + 1 >= usize::from(k) {
                        let kpos = usize::from(kk) % LIST_ROW;
                        n.th[th].full = true;
                        // s.cv is we here: the row written, else the row as read.
                        n.th[th].bd2 = nw.as_ref().unwrap_or(e)[kpos].d2;
                    }
                }
                if s.op.ro && s.op.row == b {
                    ro_row = Some(e.map(|x| x.pay));
                }
                write = nw.map(|row: [Ent; LIST_ROW]| (th, row));
            }
            if let Some(t) = bank_read[b] {
                m.bank_rdata[b] = m.bank[b][t];
            }
            if let Some((t, row)) = write {
                m.bank[b][t] = row;
            }
        }
        n.ins[0] = Ins {
            op: Op {
                v: s3_ins || (s3.op.v && s3.op.ro),
                ro: s3.op.ro,
                th: s3.op.th,
                row: s3.op.row,
            },
            c: Ent {
                d2: s3.d2,
                node: s3.node,
                pay: s3.pay,
            },
            cv: s3_ins,
            cnt: t3.cnt,
        };
        for b in 1..LIST_BANKS {
            n.ins[b] = Ins {
                op: o.ins[b - 1].op,
                c: carry[b - 1].0,
                cv: carry[b - 1].1,
                cnt: o.ins[b - 1].cnt,
            };
        }

        // ---- The check pipeline's next S1 op.
        n.s1 = Op {
            v: ro_v || sc_rec,
            ro: ro_v,
            th: if ro_v { f.th } else { sc_w },
            row: f.ronext,
        };

        // ---- Finish unit.
        let mut job_read = false;
        let res_ready = p.res_ready_i.bit(inp);
        finish_step(
            &FinCtx {
                params,
                bounds,
                maps: &maps,
                off,
                job_rdata: &m.job_rdata,
                nt,
                res_ready,
                done: tm.done,
            },
            stats,
            n,
            o,
            ro_v,
            ro_row,
            &mut job_read,
        );

        // ---- Memories: reads (registered, before this edge's writes), then writes.
        if job_read {
            let t = o.f.th.min(nt - 1);
            m.job_rdata.clone_from(&m.job[t]);
        }
        if sc_rec {
            m.rsp_rdata = m.rsp[sc_w];
        }
        if let Some(a) = stk_read {
            m.stk_rdata = m.stk[a];
        }
        if job_we {
            let w = &mut m.job[jsel];
            let l = w.len();
            w.copy_from_slice(&jbits[..l]);
        }
        if rsp_valid && rsp_id < nt {
            m.rsp[rsp_id].copy_from_slice(&p.mem_rsp_data_i.words(inp)[..4]);
        }
        if let Some((a, v)) = stk_write {
            m.stk[a] = v;
        }
        std::mem::swap(&mut self.r, &mut self.next);
        let cfg_h = self.p.cfg_i;
        self.refresh_cfg(cfg_h.words(inp));
    }
}

#[cfg(test)]
mod tests {
    use super::rr_pick_mask;

    /// The mask search picks what the plain round-robin scan picks, for every thread count up
    /// to the tag space, every pointer and a spread of requester sets (empty, full, single
    /// bits, pseudo-random).
    #[test]
    fn rr_pick_matches_the_scan() {
        let scan = |m: u64, ptr: usize, n: usize| {
            (0..n)
                .map(|k| (ptr + k) % n)
                .find(|&j| m >> j & 1 == 1)
                .unwrap_or(0)
        };
        let mut x = 0x9e37_79b9_7f4a_7c15u64;
        for n in 1..=32usize {
            let all = (1u64 << n) - 1;
            let mut masks = vec![0, all];
            masks.extend((0..n).map(|b| 1u64 << b));
            for _ in 0..64 {
                x ^= x << 13;
                x ^= x >> 7;
                x ^= x << 17;
                masks.push(x & all);
            }
            for &m in &masks {
                for ptr in 0..n {
                    assert_eq!(
                        rr_pick_mask(m, ptr, n),
                        scan(m, ptr, n),
                        "n {n} ptr {ptr} mask {m:#x}"
                    );
                }
            }
        }
    }
}
