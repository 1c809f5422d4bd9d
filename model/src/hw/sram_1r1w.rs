//! Cycle model of `rtl/pm_sram_1r1w.sv`: a two-port SRAM with one write port and one read
//! port, registered read (the word appears the cycle after `re_i`), read-first on a read and a
//! write of the same address in the same cycle, no reset of the array or the read register.
//! Not a block of the seed's chapter but the memory primitive the photon gatherer's queues and
//! cache are to be built on (issue 10). Partners: the stimulus
//! `testbench/src/stim/sram_1r1w.rs` and the lockstep test `testbench/tests/sram_1r1w.rs`.
//!
//! [`Sram1r1w`] takes any width and depth; parents instantiate it as an
//! [`Instance`](crate::sim::Instance), the lockstep test uses its default parameters. Its
//! registers, [`SramArray`], are those of `pm_sram_1rw` (`hw/sram_1rw.rs`) too.

use crate::sim::{CycleModel, PortHandle, PortMap, TraceSignal};

/// Address bits of a `depth`-word array, as the RTL's `AddrW` (`$clog2(Depth)`, at least 1).
pub fn addr_width(depth: usize) -> usize {
    if depth > 1 {
        (usize::BITS - (depth - 1).leading_zeros()) as usize
    } else {
        1
    }
}

/// Mask of the top `u32` of a `width`-bit word.
pub fn top_mask(width: usize) -> u32 {
    match width % 32 {
        0 => u32::MAX,
        r => (1u32 << r) - 1,
    }
}

crate::ports! {
    /// Ports of `pm_sram_1r1w` with `Width = width`, `Depth = depth`.
    pub struct Sram1r1wPorts(width: usize, depth: usize) {
        rst_ni: input(1),
        we_i: input(1),
        waddr_i: input(addr_width(depth)),
        wdata_i: input(width),
        re_i: input(1),
        raddr_i: input(addr_width(depth)),
        rdata_o: output(width),
    }
}

/// Deliberate model bugs for mutation tests (never set outside them).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Sram1r1wMutation {
    /// Read during a write of the same address returns the new word (write-first) instead of
    /// the old one.
    WriteFirst,
}

/// The registers of an SRAM primitive (`pm_sram_1r1w`, `pm_sram_1rw`): the array `mem_q` and
/// the read register `rdata_q`. Words are kept as little-endian `u32`s, `ceil(width / 32)` per
/// entry (the layout of a Verilated port), so any width works; a word's bits above `width` are
/// zero. An address at or above the depth reads zero and writes nothing, as the RTL does in
/// simulation (its assertions flag such an access).
#[derive(Clone, Debug)]
pub struct SramArray {
    width: usize,
    words: usize,
    depth: usize,
    /// Mask of the top `u32` of a word.
    top_mask: u32,
    mem: Vec<u32>,
    rdata: Vec<u32>,
}

impl SramArray {
    /// `depth` words of `width` bits; the array and the read register start zeroed, as
    /// Verilator (`--x-initial 0`) starts the RTL.
    pub fn new(width: usize, depth: usize) -> Self {
        assert!(width > 0 && depth > 0, "an SRAM needs a width and a depth");
        let words = width.div_ceil(32);
        SramArray {
            width,
            words,
            depth,
            top_mask: top_mask(width),
            mem: vec![0; depth * words],
            rdata: vec![0; words],
        }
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

    /// `rdata_q <= mem_q[addr]` (zero out of range).
    #[inline]
    pub fn read(&mut self, addr: usize) {
        let w = self.words;
        if addr < self.depth {
            self.rdata
                .copy_from_slice(&self.mem[addr * w..(addr + 1) * w]);
        } else {
            self.rdata.fill(0);
        }
    }

    /// `mem_q[addr] <= wdata` (dropped out of range).
    #[inline]
    pub fn write(&mut self, addr: usize, wdata: &[u32]) {
        let w = self.words;
        if addr < self.depth {
            let dst = &mut self.mem[addr * w..(addr + 1) * w];
            dst.copy_from_slice(&wdata[..w]);
            dst[w - 1] &= self.top_mask;
        }
    }

    /// `rdata_q <= wdata` (the mutations' wrong read-out).
    pub fn load_rdata(&mut self, wdata: &[u32]) {
        let w = self.words;
        self.rdata.copy_from_slice(&wdata[..w]);
        self.rdata[w - 1] &= self.top_mask;
    }

    /// Drive `rdata_o` (`port`) in `out` from the read register.
    #[inline]
    pub fn drive_rdata(&self, port: PortHandle, out: &mut [u32]) {
        port.words_mut(out).copy_from_slice(&self.rdata);
    }

    /// `rdata_q` for the waveform (up to 64 bits wide).
    pub fn trace_signals(&self) -> Vec<TraceSignal> {
        if self.width > 64 {
            return Vec::new();
        }
        vec![TraceSignal {
            path: "rdata_q".into(),
            width: self.width,
        }]
    }

    /// The value of [`SramArray::trace_signals`].
    pub fn trace_values(&self, values: &mut Vec<u64>) {
        values.clear();
        if self.width <= 64 {
            values.push(crate::sim::get_bits(&self.rdata, 0, self.width));
        }
    }
}

/// Cycle model of `pm_sram_1r1w`: its ports and registers (the registers' accessors, such as
/// [`SramArray::rdata`], through `Deref`).
#[derive(Clone, Debug)]
pub struct Sram1r1w {
    /// The port handles (public so that parents and stimuli share them).
    pub p: Sram1r1wPorts,
    a: SramArray,
    pub mutation: Option<Sram1r1wMutation>,
}

impl std::ops::Deref for Sram1r1w {
    type Target = SramArray;
    fn deref(&self) -> &SramArray {
        &self.a
    }
}

impl Sram1r1w {
    /// The default parameters of `pm_sram_1r1w`, as Verilated alone.
    pub const DEFAULT_WIDTH: usize = 32;
    pub const DEFAULT_DEPTH: usize = 320;

    /// An SRAM of `depth` words of `width` bits ([`SramArray::new`]).
    pub fn new(width: usize, depth: usize) -> Self {
        Sram1r1w {
            p: Sram1r1wPorts::new(width, depth),
            a: SramArray::new(width, depth),
            mutation: None,
        }
    }

    /// `pm_sram_1r1w` with its default parameters.
    pub fn with_defaults() -> Self {
        Self::new(Self::DEFAULT_WIDTH, Self::DEFAULT_DEPTH)
    }

    /// Rising clock edge. The read samples the array before this edge's write lands
    /// (read-first).
    #[inline]
    pub fn clock(&mut self, we: bool, waddr: usize, wdata: &[u32], re: bool, raddr: usize) {
        if re {
            let same = we && waddr == raddr;
            if same && self.mutation == Some(Sram1r1wMutation::WriteFirst) {
                self.a.load_rdata(wdata);
            } else {
                self.a.read(raddr);
            }
        }
        if we {
            self.a.write(waddr, wdata);
        }
    }
}

impl CycleModel for Sram1r1w {
    fn top(&self) -> &str {
        "pm_sram_1r1w"
    }

    fn ports(&self) -> &PortMap {
        &self.p.map
    }

    /// `rdata_o` is the read register; the reset touches nothing (rst_ni only qualifies the
    /// RTL's assertions).
    #[inline]
    fn eval(&mut self, _inp: &[u32], out: &mut [u32]) {
        self.a.drive_rdata(self.p.rdata_o, out);
    }

    #[inline]
    fn tick(&mut self, inp: &[u32]) {
        let p = &self.p;
        let (we, waddr, re, raddr) = (
            p.we_i.bit(inp),
            p.waddr_i.get(inp) as usize,
            p.re_i.bit(inp),
            p.raddr_i.get(inp) as usize,
        );
        let wdata = p.wdata_i.words(inp);
        self.clock(we, waddr, wdata, re, raddr);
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
    use crate::sim::Instance;

    #[test]
    fn read_is_registered_and_read_first() {
        let mut s = Sram1r1w::new(40, 5);
        s.clock(true, 3, &[0xdead_beef, 0xff], false, 0);
        assert_eq!(s.rdata(), &[0, 0], "no read, no change");
        // Read and write of the same address: the old word comes out.
        s.clock(true, 3, &[1, 2], true, 3);
        assert_eq!(s.rdata(), &[0xdead_beef, 0xff]);
        // The new word from the next read on; the top word is masked to 40 bits.
        s.clock(false, 0, &[0, 0], true, 3);
        assert_eq!(s.rdata(), &[1, 2]);
        s.clock(true, 4, &[7, 0x1ff], false, 0);
        assert_eq!(s.rdata(), &[1, 2], "rdata holds while re is low");
        assert_eq!(s.peek(4), Some(&[7, 0xff][..]));
        // Out of range: the read gives zero, the write is dropped.
        s.clock(true, 5, &[9, 9], true, 6);
        assert_eq!(s.rdata(), &[0, 0]);
        assert_eq!(s.peek(5), None);
    }

    /// Through its ports, as a parent drives it: the word read appears the cycle after `re_i`.
    #[test]
    fn as_an_instance_the_read_lands_one_cycle_later() {
        let mut s = Instance::new(Sram1r1w::new(16, 8));
        let p = s.model.p.clone();
        p.rst_ni.set(&mut s.inp, 1);
        p.we_i.set(&mut s.inp, 1);
        p.waddr_i.set(&mut s.inp, 7);
        p.wdata_i.set(&mut s.inp, 0x1_beef);
        s.eval();
        s.tick();
        p.we_i.set(&mut s.inp, 0);
        p.re_i.set(&mut s.inp, 1);
        p.raddr_i.set(&mut s.inp, 7);
        s.eval();
        assert_eq!(p.rdata_o.get(&s.out), 0, "not yet");
        s.tick();
        s.eval();
        assert_eq!(p.rdata_o.get(&s.out), 0xbeef);
    }

    #[test]
    fn write_first_mutation_returns_the_new_word() {
        let mut s = Sram1r1w::new(32, 4);
        s.mutation = Some(Sram1r1wMutation::WriteFirst);
        s.clock(true, 1, &[5], false, 0);
        s.clock(true, 1, &[6], true, 1);
        assert_eq!(s.rdata(), &[6]);
    }

    #[test]
    fn address_widths_follow_clog2() {
        assert_eq!(addr_width(Sram1r1w::DEFAULT_DEPTH), 9);
        assert_eq!(
            [1, 2, 3, 4, 5, 256, 257].map(addr_width),
            [1, 1, 2, 2, 3, 8, 9]
        );
    }
}
