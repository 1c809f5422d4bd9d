//! Lockstep with the cycle model on its own thread: the stimulus and the Verilated RTL run on
//! the calling thread (the stimulus reacts to the RTL's outputs, which equal the model's until
//! the first mismatch), and batches of (inputs, RTL outputs) go to a thread that runs the model
//! and compares every output port every cycle. A run that passes costs about max(RTL, model)
//! per cycle instead of their sum; a run that fails is replayed by the serial
//! [`crate::harness::lockstep::run`] up to the failing cycle for the full mismatch report (the stimulus is
//! deterministic, so the replay drives the same inputs).

use crate::harness::lockstep::{self, Options, Outcome, Stimulus};
use crate::verilated::{Rtl, TopFns};
use pm_model::sim::CycleModel;
use std::sync::mpsc;

/// Cycles per batch sent to the model thread.
const BATCH: usize = 2048;

/// What the fast path saw.
#[derive(Debug)]
pub struct FastOutcome {
    pub cycles: u64,
    /// First cycle at which an output differed, or the RTL's SVA fired.
    pub first_mismatch: Option<u64>,
    pub stopped: Option<String>,
}

/// Run `model` against `fns` for at most `cycles` cycles, the model on another thread.
/// Returns the model (moved back) and what happened.
pub fn run_fast<M: CycleModel + Send + 'static>(
    mut model: M,
    fns: &'static TopFns,
    make_stim: &dyn Fn() -> Box<dyn Stimulus>,
    cycles: u64,
) -> anyhow::Result<(M, FastOutcome)> {
    Rtl::check_ports(fns, model.ports())?;
    let pm = model.ports().clone();
    let (iw, ow) = (pm.in_words(), pm.out_words());
    let (tx, rx) = mpsc::sync_channel::<(u64, Vec<u32>)>(4);
    let worker = std::thread::spawn(move || {
        let mut out = vec![0u32; ow];
        let mut first = None;
        while let Ok((start, buf)) = rx.recv() {
            if first.is_some() {
                continue;
            }
            for (k, rec) in buf.chunks_exact(iw + ow).enumerate() {
                let (inp, rtl) = rec.split_at(iw);
                model.eval(inp, &mut out);
                if out != rtl {
                    first = Some(start + k as u64);
                    break;
                }
                model.tick(inp);
            }
        }
        (model, first)
    });
    let mut rtl = Rtl::new(fns, false);
    let mut stim = make_stim();
    let mut inp = vec![0u32; iw];
    let mut out = vec![0u32; ow];
    let mut prev = vec![0u32; ow];
    let mut buf = Vec::with_capacity(BATCH * (iw + ow));
    let mut start = 0u64;
    let mut sva_at = None;
    let mut stopped = None;
    let mut done = 0;
    for cycle in 0..cycles {
        stim.drive(cycle, &prev, &mut inp);
        rtl.cycle(&inp, &mut out);
        buf.extend_from_slice(&inp);
        buf.extend_from_slice(&out);
        done = cycle + 1;
        if rtl.got_error() {
            sva_at = Some(cycle);
            break;
        }
        std::mem::swap(&mut prev, &mut out);
        if let Some(r) = stim.finished() {
            stopped = Some(r);
            break;
        }
        if buf.len() >= BATCH * (iw + ow) {
            let full = std::mem::replace(&mut buf, Vec::with_capacity(BATCH * (iw + ow)));
            if tx.send((start, full)).is_err() {
                break;
            }
            start = done;
        }
    }
    if !buf.is_empty() {
        let _ = tx.send((start, buf));
    }
    drop(tx);
    let (model, first) = worker
        .join()
        .map_err(|_| anyhow::anyhow!("the model thread panicked"))?;
    let first_mismatch = match (first, sva_at) {
        (Some(a), Some(b)) => Some(a.min(b)),
        (a, b) => a.or(b),
    };
    Ok((
        model,
        FastOutcome {
            cycles: done,
            first_mismatch,
            stopped,
        },
    ))
}

/// [`run_fast`], and on a mismatch the serial replay of the same run for its report.
pub fn run<M: CycleModel + Send + 'static>(
    model: M,
    fresh: &dyn Fn() -> M,
    fns: &'static TopFns,
    make_stim: &dyn Fn() -> Box<dyn Stimulus>,
    opts: &Options,
) -> anyhow::Result<(M, Outcome)> {
    let (m, f) = run_fast(model, fns, make_stim, opts.cycles)?;
    match f.first_mismatch {
        None => Ok((
            m,
            Outcome {
                cycles: f.cycles,
                mismatch: None,
                files: Vec::new(),
                vcd_error: None,
                injected: false,
                transactions: Vec::new(),
                stopped: f.stopped,
            },
        )),
        Some(c) => {
            let mut again = fresh();
            let o = lockstep::run(
                &mut again,
                fns,
                make_stim,
                &Options {
                    cycles: c + 1,
                    ..opts.clone()
                },
            )?;
            Ok((again, o))
        }
    }
}
