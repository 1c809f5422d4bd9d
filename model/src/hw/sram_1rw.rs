//! Cycle model of `rtl/pm_sram_1rw.sv`: a single-port SRAM, one read or one write per cycle,
//! registered read (the word appears the cycle after the read request), `rdata_o` held during
//! writes and idle cycles, no reset of the array or the read register. Not a block of the
//! seed's chapter but the memory primitive the photon gatherer's cache tags and lines are to be
//! built on (issue 10). Partners: the stimulus `testbench/src/stim/sram_1rw.rs` and the
//! lockstep test `testbench/tests/sram_1rw.rs`.
//!
//! [`Sram1rw`] takes any width and depth; parents instantiate it as an
//! [`Instance`](crate::sim::Instance), the lockstep test uses its default parameters.

use super::sram_1r1w::{addr_width, top_mask};
use crate::sim::{CycleModel, PortMap, TraceSignal};

crate::ports! {
    /// Ports of `pm_sram_1rw` with `Width = width`, `Depth = depth`.
    pub struct Sram1rwPorts(width: usize, depth: usize) {
        rst_ni: input(1),
        req_i: input(1),
        we_i: input(1),
        addr_i: input(addr_width(depth)),
        wdata_i: input(width),
        rdata_o: output(width),
    }
}

/// Deliberate model bugs for mutation tests (never set outside them).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Sram1rwMutation {
    /// A write also puts the written word on `rdata_o` (write-through) instead of holding it.
    WriteThrough,
}

/// The SRAM's registers: the array `mem_q` and the read register `rdata_q`, words as
/// little-endian `u32`s, `ceil(width / 32)` per entry.
#[derive(Clone, Debug)]
pub struct Sram1rw {
    /// The port handles (public so that parents and stimuli share them).
    pub p: Sram1rwPorts,
    width: usize,
    words: usize,
    depth: usize,
    top_mask: u32,
    mem: Vec<u32>,
    rdata: Vec<u32>,
    pub mutation: Option<Sram1rwMutation>,
}

impl Sram1rw {
    /// The default parameters of `pm_sram_1rw`, as Verilated alone.
    pub const DEFAULT_WIDTH: usize = 48;
    pub const DEFAULT_DEPTH: usize = 264;

    /// An SRAM of `depth` words of `width` bits; the array and the read register start zeroed,
    /// as Verilator (`--x-initial 0`) starts the RTL.
    pub fn new(width: usize, depth: usize) -> Self {
        assert!(width > 0 && depth > 0, "an SRAM needs a width and a depth");
        let words = width.div_ceil(32);
        Sram1rw {
            p: Sram1rwPorts::new(width, depth),
            width,
            words,
            depth,
            top_mask: top_mask(width),
            mem: vec![0; depth * words],
            rdata: vec![0; words],
            mutation: None,
        }
    }

    /// `pm_sram_1rw` with its default parameters.
    pub fn with_defaults() -> Self {
        Self::new(Self::DEFAULT_WIDTH, Self::DEFAULT_DEPTH)
    }

    pub fn width(&self) -> usize {
        self.width
    }

    pub fn depth(&self) -> usize {
        self.depth
    }

    /// `rdata_o`: the word registered by the last read.
    #[inline]
    pub fn rdata(&self) -> &[u32] {
        &self.rdata
    }

    /// The array's word at `addr` (for waveforms and tests), `None` out of range.
    pub fn peek(&self, addr: usize) -> Option<&[u32]> {
        let w = self.words;
        (addr < self.depth).then(|| &self.mem[addr * w..(addr + 1) * w])
    }

    /// Rising clock edge. An address at or above the depth reads zero and writes nothing, as
    /// the RTL does in simulation (its assertion flags such an access).
    #[inline]
    pub fn clock(&mut self, req: bool, we: bool, addr: usize, wdata: &[u32]) {
        if !req {
            return;
        }
        let w = self.words;
        if we {
            if self.mutation == Some(Sram1rwMutation::WriteThrough) {
                self.rdata.copy_from_slice(&wdata[..w]);
                self.rdata[w - 1] &= self.top_mask;
            }
            if addr < self.depth {
                let dst = &mut self.mem[addr * w..(addr + 1) * w];
                dst.copy_from_slice(&wdata[..w]);
                dst[w - 1] &= self.top_mask;
            }
        } else if addr < self.depth {
            self.rdata
                .copy_from_slice(&self.mem[addr * w..(addr + 1) * w]);
        } else {
            self.rdata.fill(0);
        }
    }
}

impl CycleModel for Sram1rw {
    fn top(&self) -> &str {
        "pm_sram_1rw"
    }

    fn ports(&self) -> &PortMap {
        &self.p.map
    }

    /// `rdata_o` is the read register; the reset touches nothing (rst_ni only qualifies the
    /// RTL's assertion).
    #[inline]
    fn eval(&mut self, _inp: &[u32], out: &mut [u32]) {
        self.p.rdata_o.words_mut(out).copy_from_slice(&self.rdata);
    }

    #[inline]
    fn tick(&mut self, inp: &[u32]) {
        let p = &self.p;
        let (req, we, addr) = (
            p.req_i.bit(inp),
            p.we_i.bit(inp),
            p.addr_i.get(inp) as usize,
        );
        let wdata = p.wdata_i.words(inp);
        self.clock(req, we, addr, wdata);
    }

    fn trace_signals(&self) -> Vec<TraceSignal> {
        if self.width > 64 {
            return Vec::new();
        }
        vec![TraceSignal {
            path: "rdata_q".into(),
            width: self.width,
        }]
    }

    fn trace_values(&self, values: &mut Vec<u64>) {
        values.clear();
        if self.width <= 64 {
            values.push(crate::sim::get_bits(&self.rdata, 0, self.width));
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn read_is_registered_and_held_over_writes() {
        let mut s = Sram1rw::new(48, 3);
        s.clock(true, true, 2, &[0x1234_5678, 0xffff_abcd]);
        assert_eq!(s.rdata(), &[0, 0]);
        assert_eq!(
            s.peek(2),
            Some(&[0x1234_5678, 0xabcd][..]),
            "masked to 48 bits"
        );
        s.clock(true, false, 2, &[0, 0]);
        assert_eq!(s.rdata(), &[0x1234_5678, 0xabcd]);
        // A write and an idle cycle leave rdata alone.
        s.clock(true, true, 1, &[9, 9]);
        s.clock(false, false, 1, &[0, 0]);
        assert_eq!(s.rdata(), &[0x1234_5678, 0xabcd]);
        // Out of range: zero read, no write.
        s.clock(true, true, 3, &[1, 1]);
        s.clock(true, false, 3, &[0, 0]);
        assert_eq!((s.rdata(), s.peek(3)), (&[0, 0][..], None));
    }

    #[test]
    fn write_through_mutation_changes_rdata_on_a_write() {
        let mut s = Sram1rw::new(32, 4);
        s.mutation = Some(Sram1rwMutation::WriteThrough);
        s.clock(true, true, 0, &[5]);
        assert_eq!(s.rdata(), &[5]);
    }

    #[test]
    fn default_address_width() {
        assert_eq!(addr_width(Sram1rw::DEFAULT_DEPTH), 9);
    }
}
