//! Stimulus for the photon processor (`pm_pg_processor`, seed section 7.3.4): a list of jobs
//! offered in order with random gaps (each held until accepted), the record port served by
//! [`RecordMemory`], the result port under random backpressure with long stalls, and every
//! completed result compared with the functional gatherer's answer (precomputed), so a run
//! checks the RTL against the cycle model (lockstep) and both against
//! `Gatherer::fg/caustic/is_ravg` (the stimulus's log).

use crate::harness::lockstep::Stimulus;
use pm_model::gatherer::memory::{Latency, RecordMemory};
use pm_model::sim::{PortHandle, PortMap};
use rand::{Rng, SeedableRng};
use rand_pcg::Pcg64;
use std::cell::RefCell;
use std::rc::Rc;

/// One job: kind, job word (bus-width words), the expected result word.
#[derive(Clone, Debug)]
pub struct PgJob {
    pub kind: u8,
    pub bits: Vec<u32>,
    pub expect: Vec<u32>,
}

/// What a run saw, shared with the test.
#[derive(Clone, Debug, Default)]
pub struct PgLog {
    pub accepted: usize,
    pub done: usize,
    /// Results that differ from the functional gatherer: (job index, expected, got).
    pub wrong: Vec<(usize, Vec<u32>, Vec<u32>)>,
    /// Cycle at which each result completed.
    pub done_at: Vec<u64>,
    pub reads: u64,
}

/// Backpressure behaviour of the result port.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ResPressure {
    /// Probability of `res_ready` in a normal phase.
    pub ready_p: f64,
    /// Probability that a phase is a full stall.
    pub stall_p: f64,
}

impl ResPressure {
    pub const NONE: ResPressure = ResPressure {
        ready_p: 1.0,
        stall_p: 0.0,
    };
    pub const RANDOM: ResPressure = ResPressure {
        ready_p: 0.5,
        stall_p: 0.2,
    };
}

pub struct PgStim {
    rng: Pcg64,
    jobs: Rc<Vec<PgJob>>,
    cfg: Vec<u32>,
    mem: RecordMemory,
    res: ResPressure,
    job_gap_p: f64,
    log: Rc<RefCell<PgLog>>,
    h: H,
    next: usize,
    offering: bool,
    res_ready_last: bool,
    stall_left: u32,
    stalled: bool,
}

struct H {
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
}

/// Cycles with reset asserted at the start.
pub const RESET_CYCLES: u64 = 3;

impl PgStim {
    #[allow(clippy::too_many_arguments)]
    pub fn new(
        ports: &PortMap,
        jobs: Rc<Vec<PgJob>>,
        cfg: Vec<u32>,
        image: Vec<u8>,
        lat: Latency,
        res: ResPressure,
        seed: u64,
        log: Rc<RefCell<PgLog>>,
    ) -> PgStim {
        *log.borrow_mut() = PgLog::default();
        PgStim {
            rng: Pcg64::seed_from_u64(seed),
            jobs,
            cfg,
            mem: RecordMemory::new(image, lat, seed ^ 0x9e37_79b9),
            res,
            job_gap_p: 0.3,
            log,
            h: H {
                rst_ni: ports.handle("rst_ni"),
                cfg: ports.handle("cfg_i"),
                job_valid: ports.handle("job_valid_i"),
                job_ready: ports.handle("job_ready_o"),
                job_kind: ports.handle("job_kind_i"),
                job_bits: ports.handle("job_bits_i"),
                req_valid: ports.handle("mem_req_valid_o"),
                req_ready: ports.handle("mem_req_ready_i"),
                req_addr: ports.handle("mem_req_addr_o"),
                rsp_valid: ports.handle("mem_rsp_valid_i"),
                rsp_data: ports.handle("mem_rsp_data_i"),
                res_valid: ports.handle("res_valid_o"),
                res_ready: ports.handle("res_ready_i"),
                res: ports.handle("res_o"),
            },
            next: 0,
            offering: false,
            res_ready_last: false,
            stall_left: 0,
            stalled: false,
        }
    }
}

impl Stimulus for PgStim {
    fn drive(&mut self, cycle: u64, prev: &[u32], inp: &mut [u32]) {
        let h = &self.h;
        let in_reset = cycle < RESET_CYCLES;
        h.rst_ni.set(inp, (!in_reset) as u64);
        h.cfg.words_mut(inp).copy_from_slice(&self.cfg);
        if cycle > 0 && !in_reset {
            // What happened at the previous edge.
            self.mem.observe(
                cycle - 1,
                h.req_valid.get(prev) != 0,
                h.req_addr.get(prev) as u32,
            );
            if self.offering && h.job_ready.get(prev) != 0 {
                self.offering = false;
                self.next += 1;
                self.log.borrow_mut().accepted += 1;
            }
            if self.res_ready_last && h.res_valid.get(prev) != 0 {
                let mut log = self.log.borrow_mut();
                let i = log.done;
                let got = h.res.words(prev).to_vec();
                if let Some(j) = self.jobs.get(i) {
                    if j.expect != got {
                        log.wrong.push((i, j.expect.clone(), got));
                    }
                }
                log.done += 1;
                log.done_at.push(cycle - 1);
            }
        }
        // Jobs: an offered job stays offered, unchanged, until accepted.
        if !in_reset && !self.offering && self.next < self.jobs.len() {
            self.offering = !self.rng.random_bool(self.job_gap_p);
        }
        h.job_valid.set(inp, self.offering as u64);
        let (kind, bits) = match self.jobs.get(self.next) {
            Some(j) if self.offering => (j.kind, j.bits.as_slice()),
            _ => (0, &[][..]),
        };
        h.job_kind.set(inp, kind.into());
        let w = h.job_bits.words_mut(inp);
        w.fill(0);
        w[..bits.len()].copy_from_slice(bits);
        // Memory.
        let d = if in_reset {
            Default::default()
        } else {
            self.mem.drive(cycle)
        };
        h.req_ready.set(inp, d.req_ready as u64);
        h.rsp_valid.set(inp, d.rsp.is_some() as u64);
        h.rsp_data
            .words_mut(inp)
            .copy_from_slice(&d.rsp.unwrap_or([0; 4]));
        self.log.borrow_mut().reads = self.mem.reads;
        // Results: phases of random readiness and full stalls.
        if self.stall_left == 0 {
            self.stalled = self.rng.random_bool(self.res.stall_p);
            self.stall_left = self.rng.random_range(20..400);
        }
        self.stall_left -= 1;
        let ready = !in_reset && !self.stalled && self.rng.random_bool(self.res.ready_p);
        h.res_ready.set(inp, ready as u64);
        self.res_ready_last = ready;
    }
}
