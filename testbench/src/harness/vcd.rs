//! The model's waveform, written with the `vcd` crate in the same hierarchy and with the same
//! signal names as Verilator's trace of the RTL (`TOP.<port>` and `TOP.<top>.<port>`, internal
//! signals below `TOP.<top>`), and the same times (10 per cycle, the rising edge at +5), so the
//! two files can be opened side by side in GTKWave or Surfer.

use pm_model::sim::{CycleModel, PortDir};
use std::fs::File;
use std::io::BufWriter;
use std::path::Path;
use vcd::{IdCode, ReferenceIndex, TimescaleUnit, Value, VarType};

/// Verilator's way of naming a vector: `name [msb:0]`; scalars have no index.
fn index(width: usize) -> Option<ReferenceIndex> {
    (width > 1).then(|| ReferenceIndex::Range(width as i32 - 1, 0))
}

/// Check at the start of a run that waveforms can be written into `dir`: create it and a
/// probe file in it, so a mismatch found later does not fail on the folder.
pub fn check_dir(dir: &Path) -> anyhow::Result<()> {
    Ok(crate::error::writable_dir(
        dir,
        "writing in the waveform folder",
    )?)
}

pub struct ModelVcd {
    path: std::path::PathBuf,
    w: vcd::Writer<BufWriter<File>>,
    clk: IdCode,
    /// (id, buffer is input?, word offset, width) per port.
    ports: Vec<(IdCode, bool, usize, usize)>,
    internals: Vec<(IdCode, usize)>,
    last: Vec<Option<Vec<Value>>>,
}

fn bits(words: &[u32], width: usize) -> Vec<Value> {
    (0..width)
        .rev()
        .map(|b| {
            if words[b / 32] >> (b % 32) & 1 == 1 {
                Value::V1
            } else {
                Value::V0
            }
        })
        .collect()
}

impl ModelVcd {
    pub fn create(path: &Path, model: &dyn CycleModel) -> anyhow::Result<Self> {
        use anyhow::Context;
        Self::create_in(path, model).with_context(|| format!("writing {}", path.display()))
    }

    fn create_in(path: &Path, model: &dyn CycleModel) -> anyhow::Result<Self> {
        // The caller's context names the path.
        let f = File::create(path)?;
        let mut w = vcd::Writer::new(BufWriter::new(f));
        w.timescale(1, TimescaleUnit::PS)?;
        w.add_module("TOP")?;
        let clk = w.add_wire(1, "clk_i")?;
        let pm = model.ports();
        let mut ports = Vec::new();
        for (i, p) in pm.ports().iter().enumerate() {
            let id = w.add_var(VarType::Wire, p.width as u32, &p.name, index(p.width))?;
            ports.push((id, p.dir == PortDir::In, pm.range(i).start, p.width));
        }
        w.add_module(model.top())?;
        w.var_def(VarType::Wire, 1, clk, "clk_i", None)?;
        for (p, (id, ..)) in pm.ports().iter().zip(&ports) {
            w.var_def(VarType::Wire, p.width as u32, *id, &p.name, index(p.width))?;
        }
        // Internal signals, nested by their dotted path (u_fifo.count_q).
        let mut internals = Vec::new();
        for s in model.trace_signals() {
            let parts: Vec<&str> = s.path.split('.').collect();
            let (leaf, scopes) = parts.split_last().unwrap_or((&"", &[]));
            for sc in scopes {
                w.add_module(sc)?;
            }
            internals.push((
                w.add_var(VarType::Wire, s.width as u32, leaf, index(s.width))?,
                s.width,
            ));
            for _ in scopes {
                w.upscope()?;
            }
        }
        w.upscope()?;
        w.upscope()?;
        w.enddefinitions()?;
        let n = ports.len() + internals.len();
        Ok(ModelVcd {
            path: path.to_path_buf(),
            w,
            clk,
            ports,
            internals,
            last: vec![None; n],
        })
    }

    fn change(&mut self, slot: usize, id: IdCode, v: Vec<Value>) -> std::io::Result<()> {
        if self.last[slot].as_ref() == Some(&v) {
            return Ok(());
        }
        if v.len() == 1 {
            self.w.change_scalar(id, v[0])?;
        } else {
            self.w.change_vector(id, v.iter().copied())?;
        }
        self.last[slot] = Some(v);
        Ok(())
    }

    /// Record one cycle: inputs and outputs with the clock low at 10*cycle, the clock high and
    /// the post-edge outputs and internals at 10*cycle + 5.
    pub fn cycle(
        &mut self,
        cycle: u64,
        inp: &[u32],
        out_pre: &[u32],
        out_post: &[u32],
        internals_post: &[u64],
    ) -> anyhow::Result<()> {
        use anyhow::Context;
        self.cycle_in(cycle, inp, out_pre, out_post, internals_post)
            .with_context(|| format!("writing {}", self.path.display()))
    }

    fn cycle_in(
        &mut self,
        cycle: u64,
        inp: &[u32],
        out_pre: &[u32],
        out_post: &[u32],
        internals_post: &[u64],
    ) -> anyhow::Result<()> {
        self.w.timestamp(cycle * 10)?;
        self.w.change_scalar(self.clk, Value::V0)?;
        for i in 0..self.ports.len() {
            let (id, is_in, off, width) = self.ports[i];
            let buf = if is_in { inp } else { out_pre };
            self.change(i, id, bits(&buf[off..], width))?;
        }
        self.w.timestamp(cycle * 10 + 5)?;
        self.w.change_scalar(self.clk, Value::V1)?;
        for i in 0..self.ports.len() {
            let (id, is_in, off, width) = self.ports[i];
            if !is_in && !out_post.is_empty() {
                self.change(i, id, bits(&out_post[off..], width))?;
            }
        }
        let np = self.ports.len();
        for (k, v) in internals_post.iter().enumerate() {
            let Some(&(id, width)) = self.internals.get(k) else {
                break;
            };
            let words = [*v as u32, (*v >> 32) as u32];
            self.change(np + k, id, bits(&words, width))?;
        }
        Ok(())
    }

    pub fn finish(mut self) -> anyhow::Result<()> {
        let p = self.path.clone();
        self.w
            .flush()
            .map_err(crate::error::Error::path("writing", p))?;
        Ok(())
    }
}
