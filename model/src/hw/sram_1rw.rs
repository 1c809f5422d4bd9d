//! Cycle model of `rtl/pm_sram_1rw.sv`: a single-port SRAM, one read or one write per cycle,
//! registered read (the word appears the cycle after the read request), `rdata_o` held during
//! writes and idle cycles, no reset of the array or the read register. Not a block of the
//! seed's chapter but the memory primitive the photon gatherer's cache tags and lines are to be
//! built on (issue 10). Partners: the stimulus `testbench/src/stim/sram_1rw.rs` and the
//! lockstep test `testbench/tests/sram_1rw.rs`.
//!
//! [`Sram1rw`] takes any width and depth; parents instantiate it as an
//! [`Instance`](crate::sim::Instance), the lockstep test uses its default parameters. Its
//! registers are [`SramArray`] (`hw/sram_1r1w.rs`), as `pm_sram_1r1w`'s.

use super::sram_1r1w::{addr_width, SramArray};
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

/// Cycle model of `pm_sram_1rw`: its ports and registers (the registers' accessors, such as
/// [`SramArray::rdata`], through `Deref`).
#[derive(Clone, Debug)]
pub struct Sram1rw {
    /// The port handles (public so that parents and stimuli share them).
    pub p: Sram1rwPorts,
    a: SramArray,
    pub mutation: Option<Sram1rwMutation>,
}

impl std::ops::Deref for Sram1rw {
    type Target = SramArray;
    fn deref(&self) -> &SramArray {
        &self.a
    }
}

impl Sram1rw {
    /// The default parameters of `pm_sram_1rw`, as Verilated alone.
    pub const DEFAULT_WIDTH: usize = 48;
    pub const DEFAULT_DEPTH: usize = 264;

    /// An SRAM of `depth` words of `width` bits ([`SramArray::new`]).
    pub fn new(width: usize, depth: usize) -> Self {
        Sram1rw {
            p: Sram1rwPorts::new(width, depth),
            a: SramArray::new(width, depth),
            mutation: None,
        }
    }

    /// `pm_sram_1rw` with its default parameters.
    pub fn with_defaults() -> Self {
        Self::new(Self::DEFAULT_WIDTH, Self::DEFAULT_DEPTH)
    }

    /// Rising clock edge: a read or a write when `req`.
    #[inline]
    pub fn clock(&mut self, req: bool, we: bool, addr: usize, wdata: &[u32]) {
        if !req {
            return;
        }
        if we {
            if self.mutation == Some(Sram1rwMutation::WriteThrough) {
                self.a.load_rdata(wdata);
            }
            self.a.write(addr, wdata);
        } else {
            self.a.read(addr);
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
        self.a.drive_rdata(self.p.rdata_o, out);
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
        self.a.trace_signals()
    }

    fn trace_values(&self, values: &mut Vec<u64>) {
        self.a.trace_values(values);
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
