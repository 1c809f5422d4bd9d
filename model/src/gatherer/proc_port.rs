//! The photon processor's cycle model ([`PgProcessor`], seed section 7.3.4) behind the
//! [`ProcModel`] interface the gatherer top's model composes: an adapter that drives the
//! processor's own port buffers (the same ones its lockstep test uses) from [`ProcIn`] and
//! serves its outputs, which depend on registers and the static `cfg_i` only.

use super::proc_double::{ProcIn, ProcModel};
use super::processor::PgProcessor;
use crate::params::Params;
use crate::sim::{CycleModel, PortHandle};

/// A [`PgProcessor`] as a [`ProcModel`].
pub struct PgProcPort {
    p: PgProcessor,
    inp: Vec<u32>,
    out: Vec<u32>,
    h: Handles,
}

struct Handles {
    rst_ni: PortHandle,
    cfg: PortHandle,
    job_valid: PortHandle,
    job_ready: PortHandle,
    job_kind: PortHandle,
    job_bits: PortHandle,
    req_valid: PortHandle,
    req_ready: PortHandle,
    req_addr: PortHandle,
    rsp_valid: PortHandle,
    rsp_data: PortHandle,
    res_valid: PortHandle,
    res_ready: PortHandle,
    res: PortHandle,
    busy: PortHandle,
}

impl PgProcPort {
    pub fn new(params: &Params) -> Self {
        let p = PgProcessor::new(params);
        let pm = p.ports().clone();
        let g = |n: &str| pm.handle(n);
        let h = Handles {
            rst_ni: g("rst_ni"),
            cfg: g("cfg_i"),
            job_valid: g("job_valid_i"),
            job_ready: g("job_ready_o"),
            job_kind: g("job_kind_i"),
            job_bits: g("job_bits_i"),
            req_valid: g("mem_req_valid_o"),
            req_ready: g("mem_req_ready_i"),
            req_addr: g("mem_req_addr_o"),
            rsp_valid: g("mem_rsp_valid_i"),
            rsp_data: g("mem_rsp_data_i"),
            res_valid: g("res_valid_o"),
            res_ready: g("res_ready_i"),
            res: g("res_o"),
            busy: g("busy_o"),
        };
        PgProcPort {
            inp: vec![0; pm.in_words()],
            out: vec![0; pm.out_words()],
            p,
            h,
        }
    }

    /// The wrapped processor (state, per-state cycle counts).
    pub fn processor(&self) -> &PgProcessor {
        &self.p
    }

    fn set_cfg(&mut self, cfg: &[u32]) {
        let w = self.h.cfg.words_mut(&mut self.inp);
        let n = w.len().min(cfg.len());
        w[..n].copy_from_slice(&cfg[..n]);
    }
}

impl ProcModel for PgProcPort {
    fn reset(&mut self, cfg: &[u32]) {
        self.set_cfg(cfg);
        self.h.rst_ni.set(&mut self.inp, 0);
        self.p.eval(&self.inp, &mut self.out);
        self.h.rst_ni.set(&mut self.inp, 1);
        self.p.eval(&self.inp, &mut self.out);
    }
    #[inline]
    fn job_ready(&self) -> bool {
        self.h.job_ready.get(&self.out) != 0
    }
    #[inline]
    fn mem_req(&self) -> (bool, u32) {
        (
            self.h.req_valid.get(&self.out) != 0,
            self.h.req_addr.get(&self.out) as u32,
        )
    }
    #[inline]
    fn res(&self) -> (bool, &[u32]) {
        (
            self.h.res_valid.get(&self.out) != 0,
            self.h.res.words(&self.out),
        )
    }
    #[inline]
    fn busy(&self) -> bool {
        self.h.busy.get(&self.out) != 0
    }
    fn tick(&mut self, i: &ProcIn) {
        self.set_cfg(i.cfg);
        let h = &self.h;
        let b = &mut self.inp;
        h.rst_ni.set(b, 1);
        h.job_valid.set(b, i.job_valid as u64);
        h.job_kind.set(b, i.job_kind as u64);
        let jw = h.job_bits.words_mut(b);
        let n = jw.len();
        jw.copy_from_slice(&i.job_bits[..n]);
        h.req_ready.set(b, i.mem_req_ready as u64);
        h.rsp_valid.set(b, i.mem_rsp_valid as u64);
        h.rsp_data
            .words_mut(b)
            .copy_from_slice(&i.mem_rsp_data[..4]);
        h.res_ready.set(b, i.res_ready as u64);
        self.p.tick(&self.inp);
        self.p.eval(&self.inp, &mut self.out);
    }
    fn describe(&self) -> String {
        format!(
            "pm_pg_processor {:?}, busy {}, mem_req {:?}",
            self.p.state(),
            self.busy(),
            self.mem_req()
        )
    }
}
