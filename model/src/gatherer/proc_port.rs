//! The photon processor's cycle model ([`PgProcessor`], seed section 7.3.4) behind the
//! [`ProcModel`] interface the gatherer top's model composes, through the processor's own
//! composition API (`outputs` / `clock`, no port buffers). Its outputs depend on registers and
//! the static `cfg_i` only, so they are computed once per clock edge and served from here.

use super::proc_double::{ProcIn, ProcModel, RES_WORDS};
use super::processor::cycle::{PgInputs, PgOutputs};
use super::processor::PgProcessor;
use crate::params::Params;

/// A [`PgProcessor`] as a [`ProcModel`].
pub struct PgProcPort {
    p: PgProcessor,
    cfg: Vec<u32>,
    out: PgOutputs,
    res: [u32; RES_WORDS],
}

impl PgProcPort {
    pub fn new(params: &Params) -> Self {
        PgProcPort {
            p: PgProcessor::new(params),
            cfg: Vec::new(),
            out: PgOutputs::default(),
            res: [0; RES_WORDS],
        }
    }

    /// The wrapped processor (state, per-state cycle counts).
    pub fn processor(&self) -> &PgProcessor {
        &self.p
    }

    fn refresh(&mut self) {
        self.out = self.p.outputs(&self.cfg, &mut self.res);
    }
}

impl ProcModel for PgProcPort {
    fn reset(&mut self, cfg: &[u32]) {
        self.cfg.clear();
        self.cfg.extend_from_slice(cfg);
        self.p.reset();
        self.refresh();
    }
    #[inline]
    fn job_ready(&self) -> bool {
        self.out.job_ready
    }
    #[inline]
    fn mem_req(&self) -> (bool, u32) {
        (self.out.mem_req_valid, self.out.mem_req_addr)
    }
    #[inline]
    fn res(&self) -> (bool, &[u32]) {
        (self.out.res_valid, &self.res)
    }
    #[inline]
    fn busy(&self) -> bool {
        self.out.busy
    }
    fn tick(&mut self, i: &ProcIn) {
        self.p.clock(&PgInputs {
            rst_n: true,
            cfg: i.cfg,
            job_valid: i.job_valid,
            job_kind: i.job_kind as u8,
            job_bits: i.job_bits,
            mem_req_ready: i.mem_req_ready,
            mem_rsp_valid: i.mem_rsp_valid,
            mem_rsp_data: i.mem_rsp_data,
            res_ready: i.res_ready,
        });
        if self.cfg != i.cfg {
            self.cfg.clear();
            self.cfg.extend_from_slice(i.cfg);
        }
        self.refresh();
    }
    fn describe(&self) -> String {
        format!(
            "pm_pg_processor {:?}, busy {}, mem_req {:?}",
            self.p.state(),
            self.out.busy,
            self.mem_req()
        )
    }
}
