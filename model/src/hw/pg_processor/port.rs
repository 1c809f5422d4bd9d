//! The photon processor behind the old gatherer top's processor interface ([`ProcModel`]):
//! [`PgProcPort`] wraps a [`PgProcessor`] as an `Instance`. Partners: `hw/photon_gatherer.rs`
//! (the top, generic over [`ProcModel`]), `hw/pg_proc_double.rs` (the test double).

use super::{PgProcessor, PgProcessorPorts};
use crate::params::Params;

// The processor behind the old top's processor interface (`ProcModel`, one read outstanding
// per processor port): `pm_photon_gatherer` keeps each processor's last request tag in a
// register and returns it with the blocking cache's response, until the top is rebuilt on the
// tagged port (PG_INTERFACES.md).

/// Inputs of one processor in one cycle (the old top's view).
#[derive(Clone, Copy, Debug)]
pub struct ProcIn<'a> {
    /// `cfg_i` (static configuration, pg_cfg_t words).
    pub cfg: &'a [u32],
    pub job_valid: bool,
    pub job_kind: crate::hw::pg_queues::JobKind,
    pub job_bits: &'a [u32],
    pub mem_req_ready: bool,
    pub mem_rsp_valid: bool,
    /// `mem_rsp_id_i`: the tag of the answered read.
    pub mem_rsp_id: u32,
    pub mem_rsp_data: &'a [u32],
    pub res_ready: bool,
}

/// A photon processor's cycle model as the old top sees it. Every output depends on
/// registered state only (the top's model evaluates them before its inputs are known).
pub trait ProcModel {
    /// Asynchronous reset with `cfg_i` = `cfg`.
    fn reset(&mut self, cfg: &[u32]);
    fn job_ready(&self) -> bool;
    /// `mem_req_valid_o`, `mem_req_addr_o`, `mem_req_id_o`.
    fn mem_req(&self) -> (bool, u32, u32);
    /// `res_valid_o`, `res_o` (zero while not valid).
    fn res(&self) -> (bool, &[u32]);
    fn busy(&self) -> bool;
    fn tick(&mut self, i: &ProcIn);
    /// A one-line description of the state, for stuck-state reports.
    fn describe(&self) -> String;
}

/// A [`PgProcessor`] as a [`ProcModel`] (its tagged record port wired to the top's cache).
pub struct PgProcPort {
    inst: crate::sim::Instance<PgProcessor>,
}

impl PgProcPort {
    pub fn new(params: &Params) -> Self {
        PgProcPort {
            inst: crate::sim::Instance::new(PgProcessor::new(params)),
        }
    }

    /// The wrapped processor.
    pub fn processor(&self) -> &PgProcessor {
        &self.inst.model
    }
}

impl ProcModel for PgProcPort {
    /// The reset, with `cfg` on `cfg_i`: a clock edge under reset (the top's reset cycles are
    /// clocked), which also loads `cfg_q`.
    fn reset(&mut self, cfg: &[u32]) {
        let (cfg_i, rst_ni) = (self.inst.model.p.cfg_i, self.inst.model.p.rst_ni);
        cfg_i.words_mut(&mut self.inst.inp).copy_from_slice(cfg);
        rst_ni.set(&mut self.inst.inp, 0);
        self.inst.eval();
        self.inst.tick();
        rst_ni.set(&mut self.inst.inp, 1);
        self.inst.eval();
    }
    #[inline]
    fn job_ready(&self) -> bool {
        self.inst.model.p.job_ready_o.bit(&self.inst.out)
    }
    #[inline]
    fn mem_req(&self) -> (bool, u32, u32) {
        let p = &self.inst.model.p;
        (
            p.mem_req_valid_o.bit(&self.inst.out),
            p.mem_req_addr_o.get(&self.inst.out) as u32,
            p.mem_req_id_o.get(&self.inst.out) as u32,
        )
    }
    #[inline]
    fn res(&self) -> (bool, &[u32]) {
        let p = &self.inst.model.p;
        (
            p.res_valid_o.bit(&self.inst.out),
            p.res_o.words(&self.inst.out),
        )
    }
    #[inline]
    fn busy(&self) -> bool {
        self.inst.model.p.busy_o.bit(&self.inst.out)
    }
    fn tick(&mut self, i: &ProcIn) {
        let PgProcessorPorts {
            rst_ni,
            cfg_i,
            job_valid_i,
            job_kind_i,
            job_bits_i,
            mem_req_ready_i,
            mem_rsp_valid_i,
            mem_rsp_id_i,
            mem_rsp_data_i,
            res_ready_i,
            ..
        } = self.inst.model.p;
        let inp = &mut self.inst.inp;
        rst_ni.set(inp, 1);
        cfg_i.words_mut(inp).copy_from_slice(i.cfg);
        job_valid_i.set(inp, i.job_valid as u64);
        job_kind_i.set(inp, i.job_kind as u64);
        job_bits_i.words_mut(inp).copy_from_slice(i.job_bits);
        mem_req_ready_i.set(inp, i.mem_req_ready as u64);
        mem_rsp_valid_i.set(inp, i.mem_rsp_valid as u64);
        mem_rsp_id_i.set(inp, u64::from(i.mem_rsp_id));
        mem_rsp_data_i
            .words_mut(inp)
            .copy_from_slice(i.mem_rsp_data);
        res_ready_i.set(inp, i.res_ready as u64);
        self.inst.tick();
        self.inst.eval();
    }
    fn describe(&self) -> String {
        format!("pm_pg_processor {}", self.inst.model.describe())
    }
}
