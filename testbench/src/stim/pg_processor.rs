//! Stimulus for the photon processor (`pm_pg_processor`, seed section 7.3.4): a list of jobs
//! offered in order with random gaps (each held until accepted), the tagged record port served
//! by [`RecordMemory`] (seeded latency and `ready`, responses out of order across tags, at most
//! one per `gap` cycles), the result port under random backpressure with long stalls, and every
//! completed result compared with the functional gatherer's answer (precomputed), so a run
//! checks the RTL against the cycle model (lockstep) and both against
//! `Gatherer::fg/caustic/is_ravg` (the stimulus's log). A watchdog ends a run that makes no
//! progress. Drives the ports of [`PgProcessorPorts`], the model's own port struct.

use crate::harness::lockstep::Stimulus;
use pm_model::gatherer::memory::{Latency, RecordMemory};
use pm_model::hw::pg_processor::PgProcessorPorts;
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
    /// Results that match no job (more results than jobs).
    pub extra: usize,
    /// Cycle at which each result completed.
    pub done_at: Vec<u64>,
    pub reads: u64,
    /// Responses that overtook an older read.
    pub overtakes: u64,
    pub max_outstanding: usize,
    /// The watchdog's report, if it stopped the run.
    pub stuck: Option<String>,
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
    /// Results are never taken (for the watchdog).
    pub const NEVER: ResPressure = ResPressure {
        ready_p: 0.0,
        stall_p: 1.0,
    };
}

/// The processor answers in completion order, not job order: a result is matched against the
/// jobs accepted and not yet answered (the first with an equal expected answer is taken; one
/// equal to none is charged to the closest, bit for bit).
pub struct PgStim {
    rng: Pcg64,
    jobs: Rc<Vec<PgJob>>,
    cfg: Vec<u32>,
    mem: RecordMemory,
    res: ResPressure,
    job_gap_p: f64,
    log: Rc<RefCell<PgLog>>,
    p: PgProcessorPorts,
    next: usize,
    offering: bool,
    res_ready_last: bool,
    stall_left: u32,
    stalled: bool,
    /// Jobs accepted and not yet answered (indices).
    open: Vec<usize>,
    /// Cycles without progress before the watchdog stops the run (0: never).
    pub watchdog: u64,
    last_progress: u64,
    finished: Option<String>,
}

/// Cycles with reset asserted at the start.
pub const RESET_CYCLES: u64 = 3;

impl PgStim {
    #[allow(clippy::too_many_arguments)]
    pub fn new(
        ports: &PgProcessorPorts,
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
            p: ports.clone(),
            next: 0,
            offering: false,
            res_ready_last: false,
            stall_left: 0,
            stalled: false,
            open: Vec::new(),
            watchdog: 50_000,
            last_progress: 0,
            finished: None,
        }
    }

    /// Offer jobs back to back (no random gaps), for throughput figures.
    pub fn no_gaps(mut self) -> Self {
        self.job_gap_p = 0.0;
        self
    }

    fn check_result(&mut self, got: Vec<u32>, cycle: u64) {
        let mut log = self.log.borrow_mut();
        let at = self.open.iter().position(|&i| self.jobs[i].expect == got);
        match at {
            Some(k) => {
                self.open.remove(k);
            }
            None => {
                // Charged to the open job whose answer it is closest to (fewest differing bits).
                let dist = |i: usize| -> u32 {
                    self.jobs[i]
                        .expect
                        .iter()
                        .zip(&got)
                        .map(|(a, b)| (a ^ b).count_ones())
                        .sum()
                };
                match (0..self.open.len()).min_by_key(|&k| dist(self.open[k])) {
                    None => log.extra += 1,
                    Some(k) => {
                        let i = self.open.remove(k);
                        log.wrong.push((i, self.jobs[i].expect.clone(), got));
                    }
                }
            }
        }
        log.done += 1;
        log.done_at.push(cycle);
    }
}

impl Stimulus for PgStim {
    fn drive(&mut self, cycle: u64, prev: &[u32], inp: &mut [u32]) {
        let in_reset = cycle < RESET_CYCLES;
        self.p.rst_ni.set(inp, (!in_reset) as u64);
        self.p.cfg_i.words_mut(inp).copy_from_slice(&self.cfg);
        if cycle > 0 && !in_reset {
            // What happened at the previous edge.
            let req_v = self.p.mem_req_valid_o.bit(prev);
            let before = self.mem.reads;
            self.mem.observe(
                cycle - 1,
                req_v,
                self.p.mem_req_addr_o.get(prev) as u32,
                self.p.mem_req_id_o.get(prev) as u32,
            );
            if self.mem.reads != before {
                self.last_progress = cycle;
            }
            if self.offering && self.p.job_ready_o.bit(prev) {
                self.offering = false;
                self.open.push(self.next);
                self.next += 1;
                self.log.borrow_mut().accepted += 1;
                self.last_progress = cycle;
            }
            if self.res_ready_last && self.p.res_valid_o.bit(prev) {
                let got = self.p.res_o.words(prev).to_vec();
                self.check_result(got, cycle - 1);
                self.last_progress = cycle;
            }
        }
        // Jobs: an offered job stays offered, unchanged, until accepted.
        if !in_reset && !self.offering && self.next < self.jobs.len() {
            self.offering = !self.rng.random_bool(self.job_gap_p);
        }
        self.p.job_valid_i.set(inp, self.offering as u64);
        let (kind, bits) = match self.jobs.get(self.next) {
            Some(j) if self.offering => (j.kind, j.bits.as_slice()),
            _ => (0, &[][..]),
        };
        self.p.job_kind_i.set(inp, kind.into());
        let w = self.p.job_bits_i.words_mut(inp);
        w.fill(0);
        w[..bits.len()].copy_from_slice(bits);
        // Memory.
        let d = if in_reset {
            Default::default()
        } else {
            self.mem.drive(cycle)
        };
        // A read in the memory is progress (a long stall is not a hang).
        if d.rsp.is_some() || self.mem.outstanding() > 0 {
            self.last_progress = cycle;
        }
        self.p.mem_req_ready_i.set(inp, d.req_ready as u64);
        self.p.mem_rsp_valid_i.set(inp, d.rsp.is_some() as u64);
        let (id, data) = d.rsp.unwrap_or((0, [0; 4]));
        self.p.mem_rsp_id_i.set(inp, id.into());
        self.p.mem_rsp_data_i.words_mut(inp).copy_from_slice(&data);
        {
            let mut log = self.log.borrow_mut();
            log.reads = self.mem.reads;
            log.overtakes = self.mem.overtakes;
            log.max_outstanding = self.mem.max_outstanding;
        }
        // Results: phases of random readiness and full stalls.
        if self.stall_left == 0 {
            self.stalled = self.rng.random_bool(self.res.stall_p);
            self.stall_left = self.rng.random_range(20..400);
        }
        self.stall_left -= 1;
        let ready = !in_reset && !self.stalled && self.rng.random_bool(self.res.ready_p);
        self.p.res_ready_i.set(inp, ready as u64);
        self.res_ready_last = ready;
        // End of the run: every job answered, or no progress for `watchdog` cycles.
        if self.finished.is_none() {
            if self.log.borrow().done >= self.jobs.len() && !in_reset {
                self.finished = Some("done".into());
            } else if self.watchdog > 0 && cycle > self.last_progress + self.watchdog {
                let why = format!(
                    "watchdog: no progress for {} cycles at cycle {cycle}: {} of {} jobs \
                     accepted, {} answered; outputs busy {}, job_ready {}, res_valid {}, \
                     mem_req_valid {}; {} reads outstanding",
                    self.watchdog,
                    self.log.borrow().accepted,
                    self.jobs.len(),
                    self.log.borrow().done,
                    self.p.busy_o.bit(prev),
                    self.p.job_ready_o.bit(prev),
                    self.p.res_valid_o.bit(prev),
                    self.p.mem_req_valid_o.bit(prev),
                    self.mem.outstanding()
                );
                self.log.borrow_mut().stuck = Some(why.clone());
                self.finished = Some(why);
            }
        }
    }

    fn finished(&self) -> Option<String> {
        self.finished.clone()
    }
}
