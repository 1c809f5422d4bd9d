//! The photon processor's finish unit (`f_*_q`): the list read-out, the energy-cell pipeline
//! of IS/Ravg results, the radiance estimate R0..R7 and the result hand-over. Partners:
//! `pipeline.rs` (the clock edge that calls it), `state.rs` (the registers).

use super::fields::Offsets;
use super::pipeline::{bound_of, rr_pick_mask};
use super::state::{Pay, Regs};
use super::{FinState, PgProcessor, ProcStats, ThState};
use crate::gatherer::config::{job_kind, PgMapConfig, LIST_ROW};
use crate::gatherer::datapath::{
    self, add, dot_q14, mul, mul_q14, photon_angles_q14, pow2, r2_normalise, recip_lut,
};
use crate::num::Fp16;
use crate::params::Params;

/// What the finish unit reads besides the registers.
pub(super) struct FinCtx<'a> {
    pub(super) params: &'a Params,
    pub(super) bounds: &'a [[i32; 2]],
    pub(super) maps: &'a [PgMapConfig; 2],
    pub(super) off: &'a Offsets,
    pub(super) job_rdata: &'a [u32],
    pub(super) nt: usize,
    pub(super) res_ready: bool,
    /// The pre-edge threads in `Done` (bit t: thread t).
    pub(super) done: u64,
}

/// The finish unit's next state (and the thread hand-over it drives).
pub(super) fn finish_step(
    cx: &FinCtx<'_>,
    stats: &mut ProcStats,
    n: &mut Regs,
    o: &Regs,
    ro_v: bool,
    ro_row: Option<[Pay; LIST_ROW]>,
    job_read: &mut bool,
) {
    let f = &o.f;
    let nf = &mut n.f;
    let nt = cx.nt;
    let map_of = |k: u8| cx.maps[(k == job_kind::CAUSTIC) as usize];
    let is = f.kind == job_kind::IS_RAVG;
    let f_rows = f.n.div_ceil(LIST_ROW);
    let cons = f.st == FinState::List && f.rowv && f.idx != f.n;
    let ent = f.row[f.idx % LIST_ROW];
    let mc = map_of(f.kind);

    // Energy-cell pipeline.
    nf.e1_v = false;
    nf.e2_v = f.e1_v;
    nf.e3_v = f.e2_v;
    nf.e4_v = f.e3_v;
    if f.e1_v {
        let sc = f.e1_sc;
        nf.e2_w = [-mul_q14(sc[0], sc[3]), -mul_q14(sc[0], sc[2]), -sc[1]];
        nf.e2_la = add(f.e1_m[0], f.e1_m[1]);
        nf.e2_mb = f.e1_m[2];
    }
    if f.e2_v {
        nf.e3_w = [
            dot_q14(f.e2_w, f.fr[2]),
            dot_q14(f.e2_w, f.fr[0]),
            dot_q14(f.e2_w, f.fr[1]),
        ];
        nf.e3_lum = add(f.e2_la, f.e2_mb);
    }
    if f.e3_v {
        let [wz, wx, wy] = f.e3_w;
        let ct = cx.params.c_j_theta;
        let z2 = (wz * wz) as u64 * ct as u64;
        let row = (1..ct).filter(|&r| z2 <= ((ct - r) as u64) << 28).count();
        let cp = cx.bounds.len();
        let cross = |u: [i32; 2]| i64::from(u[0]) * wy - i64::from(u[1]) * wx;
        let col = (0..cp)
            .find(|&c| cross(cx.bounds[c]) >= 0 && cross(cx.bounds[(c + 1) % cp]) < 0)
            .unwrap_or(0);
        nf.e4_ix = (row * cp + col) % cx.params.c_j();
        nf.e4_ok = wz > 0;
        nf.e4_lum = f.e3_lum;
    }
    if f.e4_v && f.e4_ok {
        n.f_cell.set(f.e4_ix, add(o.f_cell[f.e4_ix], f.e4_lum));
    }
    if let Some(row) = ro_row {
        nf.row = row;
    }

    match f.st {
        FinState::Idle => {
            if cx.done != 0 {
                let w = rr_pick_mask(cx.done, f.ptr, nt);
                nf.th = w;
                nf.ptr = (w + 1) % nt;
                nf.st = FinState::Wait;
                n.th[w].state = ThState::Fin;
            }
        }
        FinState::Wait => {
            if !PgProcessor::inflight(o, f.th) {
                *job_read = true;
                nf.st = FinState::Load;
            }
        }
        FinState::Load => {
            let t = &o.th[f.th];
            let j = cx.off.decode(cx.job_rdata, t.kind);
            let jmc = map_of(t.kind);
            nf.kind = t.kind;
            nf.st = if t.kind == job_kind::IS_RAVG {
                FinState::Frame
            } else {
                FinState::List
            };
            nf.tag = j.tag;
            nf.ofs = j.ofs;
            nf.wacc = j.w_acc;
            nf.fd = j.f_d;
            nf.wic = j.w_ic;
            nf.sc = datapath::angles_q14(j.dir);
            nf.n = t.cnt.min(usize::from(jmc.k));
            nf.r2 = bound_of(t, &jmc);
            nf.ronext = 0;
            nf.rowait = 0;
            nf.rowv = false;
            nf.idx = 0;
            nf.sum = [Fp16::ZERO; 3];
            n.f_cell.clear();
            nf.ravg = 0x7c00;
            nf.found = false;
        }
        FinState::Frame => {
            let [st, ct, sp, cp] = f.sc;
            nf.fr = [
                [mul_q14(ct, cp), mul_q14(ct, sp), -st],
                [-sp, cp, 0],
                [mul_q14(st, cp), mul_q14(st, sp), ct],
            ];
            nf.st = FinState::List;
        }
        FinState::List => {
            if ro_v {
                nf.ronext = f.ronext + 1;
                nf.rowait = 6;
            } else if f.rowait != 0 {
                nf.rowait = f.rowait - 1;
            }
            if cons {
                nf.idx = f.idx + 1;
                if f.idx % LIST_ROW == LIST_ROW - 1 {
                    nf.rowv = false;
                }
                if is {
                    nf.e1_v = true;
                    nf.e1_sc = photon_angles_q14(ent.theta7, ent.phi7);
                    let l = datapath::luma16();
                    nf.e1_m = [0, 1, 2].map(|c| mul(ent.power[c], l[c]));
                    if !f.found && ent.ravg != 0x7c00 {
                        nf.ravg = ent.ravg;
                        nf.found = true;
                    }
                } else {
                    nf.sum = [0, 1, 2].map(|c| add(f.sum[c], ent.power[c]));
                }
            }
            if ro_row.is_some() {
                nf.rowv = true;
            }
            if f.idx == f.n && f.ronext == f_rows {
                nf.st = if is { FinState::Drain } else { FinState::R0 };
                n.th[f.th].state = ThState::Free;
            }
        }
        FinState::Drain => {
            if !(f.e1_v || f.e2_v || f.e3_v || f.e4_v) {
                nf.st = FinState::Res;
            }
        }
        FinState::R0 => {
            let (e, idx) = r2_normalise(f.r2);
            nf.e = e;
            nf.ri = idx;
            nf.st = FinState::R1;
        }
        FinState::R1 => {
            nf.lut = recip_lut()[f.ri];
            nf.s = i32::from(mc.scale.exp) - f.e as i32;
            nf.st = FinState::R2;
        }
        FinState::R2 => {
            nf.p = mul(mc.scale.mant, f.lut);
            nf.st = FinState::R3;
        }
        FinState::R3 => {
            nf.v = [0, 1, 2].map(|c| mul(f.sum[c], f.p));
            nf.st = FinState::R4;
        }
        FinState::R4 => {
            nf.v = [0, 1, 2].map(|c| pow2(f.v[c], f.s));
            nf.st = FinState::R5;
        }
        FinState::R5 => {
            nf.v = [0, 1, 2].map(|c| mul(f.v[c], f.fd[c]));
            nf.st = FinState::R6;
        }
        FinState::R6 => {
            nf.fp = [0, 1, 2].map(|c| mul(f.wacc[c], f.v[c]));
            nf.st = if f.kind == job_kind::FINAL_GATHER {
                FinState::R7
            } else {
                FinState::Res
            };
        }
        FinState::R7 => {
            nf.ep = [0, 1, 2].map(|c| mul(f.wic, f.v[c]));
            nf.st = FinState::Res;
        }
        FinState::Res => {
            if cx.res_ready {
                nf.st = FinState::Idle;
                stats.results += 1;
            }
        }
    }
}
