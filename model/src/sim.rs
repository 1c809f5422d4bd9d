//! The contract between RTL-style cycle models and the lockstep harness.
//!
//! A design's ports (its clock excepted) are laid out in two flat `u32` word buffers, inputs and
//! outputs, each port taking `ceil(width / 32)` words, least significant word first: exactly
//! how Verilator stores ports, so one buffer copy per cycle feeds the RTL and the model alike.
//! Each cycle the harness (1) applies inputs with the clock low and reads outputs
//! ([`CycleModel::eval`]), then (2) raises the clock ([`CycleModel::tick`]).

use serde::Serialize;

/// Direction of a port.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
pub enum PortDir {
    In,
    Out,
}

/// How a port's value is shown in reports.
#[derive(Clone, Debug, PartialEq, Eq, Serialize)]
pub enum PortKind {
    /// Plain bits, shown in hex.
    Bits,
    /// One or more binary16 lanes (width a multiple of 16, lane 0 in the low bits).
    Fp16,
    /// A packet of the catalogue (`crate::catalog`), decoded field by field.
    Packet(&'static str),
}

/// One port of a design.
#[derive(Clone, Debug, PartialEq, Eq, Serialize)]
pub struct Port {
    pub name: String,
    pub width: usize,
    pub dir: PortDir,
    pub kind: PortKind,
    /// The valid signal that qualifies this port's transactions, if any.
    pub valid: Option<String>,
    /// The ready signal that completes them, if any.
    pub ready: Option<String>,
}

impl Port {
    pub fn new(name: &str, width: usize, dir: PortDir) -> Self {
        Port {
            name: name.to_string(),
            width,
            dir,
            kind: PortKind::Bits,
            valid: None,
            ready: None,
        }
    }
    pub fn input(name: &str, width: usize) -> Self {
        Self::new(name, width, PortDir::In)
    }
    pub fn output(name: &str, width: usize) -> Self {
        Self::new(name, width, PortDir::Out)
    }
    pub fn kind(mut self, kind: PortKind) -> Self {
        self.kind = kind;
        self
    }
    /// Qualify this port by a valid (and optional ready) handshake.
    pub fn handshake(mut self, valid: &str, ready: Option<&str>) -> Self {
        self.valid = Some(valid.to_string());
        self.ready = ready.map(str::to_string);
        self
    }
    /// Words this port takes in a buffer.
    pub fn words(&self) -> usize {
        self.width.div_ceil(32)
    }
}

/// The ports of a design and where each lives in the input or output buffer.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct PortMap {
    ports: Vec<Port>,
    /// Word offset of each port in its direction's buffer.
    offsets: Vec<usize>,
    in_words: usize,
    out_words: usize,
}

impl PortMap {
    /// Lay out `ports` in declaration order (the order of the RTL module's port list).
    pub fn new(ports: Vec<Port>) -> Self {
        let mut offsets = Vec::with_capacity(ports.len());
        let (mut i, mut o) = (0, 0);
        for p in &ports {
            let cur = match p.dir {
                PortDir::In => &mut i,
                PortDir::Out => &mut o,
            };
            offsets.push(*cur);
            *cur += p.words();
        }
        PortMap {
            ports,
            offsets,
            in_words: i,
            out_words: o,
        }
    }

    pub fn ports(&self) -> &[Port] {
        &self.ports
    }
    pub fn in_words(&self) -> usize {
        self.in_words
    }
    pub fn out_words(&self) -> usize {
        self.out_words
    }
    /// Index of the port called `name`.
    pub fn index(&self, name: &str) -> Option<usize> {
        self.ports.iter().position(|p| p.name == name)
    }
    /// Word range of port `idx` in its buffer.
    pub fn range(&self, idx: usize) -> std::ops::Range<usize> {
        let o = self.offsets[idx];
        o..o + self.ports[idx].words()
    }
    /// A handle to port `name`; panics if there is none (a design's own port list is static,
    /// so a missing name is a programming error caught by its first test).
    pub fn handle(&self, name: &str) -> PortHandle {
        let idx = self
            .index(name)
            .unwrap_or_else(|| panic!("design has no port `{name}`"));
        PortHandle {
            offset: self.offsets[idx],
            width: self.ports[idx].width,
        }
    }
}

/// Position of one port in its buffer, for fast access in a model's hot loop.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct PortHandle {
    pub offset: usize,
    pub width: usize,
}

impl PortHandle {
    /// Read a port of at most 64 bits.
    #[inline]
    pub fn get(self, buf: &[u32]) -> u64 {
        let lo = buf[self.offset] as u64;
        if self.width > 32 {
            lo | (buf[self.offset + 1] as u64) << 32
        } else {
            lo
        }
    }
    /// Write a port of at most 64 bits (masked to its width).
    #[inline]
    pub fn set(self, buf: &mut [u32], v: u64) {
        let v = if self.width >= 64 {
            v
        } else {
            v & ((1u64 << self.width) - 1)
        };
        buf[self.offset] = v as u32;
        if self.width > 32 {
            buf[self.offset + 1] = (v >> 32) as u32;
        }
    }
    /// The words of a wide port.
    #[inline]
    pub fn words(self, buf: &[u32]) -> &[u32] {
        &buf[self.offset..self.offset + self.width.div_ceil(32)]
    }
    /// Mutable words of a wide port.
    #[inline]
    pub fn words_mut(self, buf: &mut [u32]) -> &mut [u32] {
        &mut buf[self.offset..self.offset + self.width.div_ceil(32)]
    }
}

/// An internal signal a model exposes for its waveform, named by its RTL hierarchy path below
/// the top module (e.g. `u_fifo.count_q`).
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct TraceSignal {
    pub path: String,
    pub width: usize,
}

/// An RTL-style cycle model of one SystemVerilog top module.
pub trait CycleModel {
    /// The top module's name (the RTL's, e.g. `pm_selftest_top`).
    fn top(&self) -> &str;
    /// Ports other than the clock, in the module's declaration order.
    fn ports(&self) -> &PortMap;
    /// Combinational outputs for the current state and `inp` (clock low). An active
    /// asynchronous reset in `inp` takes effect here, as it does in the RTL.
    fn eval(&mut self, inp: &[u32], out: &mut [u32]);
    /// The rising clock edge with inputs `inp`.
    fn tick(&mut self, inp: &[u32]);
    /// Internal signals for the model's waveform (none by default).
    fn trace_signals(&self) -> Vec<TraceSignal> {
        Vec::new()
    }
    /// Current values of [`CycleModel::trace_signals`], in the same order.
    fn trace_values(&self, _values: &mut Vec<u64>) {}
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ports_are_packed_per_direction() {
        let m = PortMap::new(vec![
            Port::input("rst_ni", 1),
            Port::input("wide_i", 65),
            Port::output("a_o", 32),
            Port::input("b_i", 8),
            Port::output("c_o", 33),
        ]);
        assert_eq!(m.in_words(), 1 + 3 + 1);
        assert_eq!(m.out_words(), 1 + 2);
        assert_eq!(m.range(3), 4..5);
        assert_eq!(m.range(4), 1..3);
        let mut buf = vec![0u32; 3];
        let h = m.handle("c_o");
        h.set(&mut buf, u64::MAX);
        assert_eq!(h.get(&buf), (1u64 << 33) - 1);
    }
}
