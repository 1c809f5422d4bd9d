//! Cycle model of `rtl/pm_ctrl_tile_store.sv`, the controller's central table (seed section
//! 7.3.3.2): the `P = 16 x 16` pixels of a tile from the ray caster's Table 7.2 packets, two
//! tiles in flight (the tag bit), one [`Sram1r1w`] word per pixel at `{tag, yo, xo}`, a pixel
//! count per tile slot (`full_o`, the backpressure on a slot still held) and a read port that
//! gives a pixel back as its Table 7.2 packet. The functional side is the golden tile loop's
//! central table (`render/tile.rs`, `PixelState` from `Link::eye`). Stimulus
//! `testbench/src/stim/ctrl_tile_store.rs`, test `testbench/tests/ctrl_tile_store.rs`.

use super::sram_1r1w::Sram1r1w;
use crate::params::Params;
use crate::ray_caster::packets::EyeResult;
use crate::sim::{get_bits, set_bits, CycleModel, PortMap, TraceSignal};

/// Width of a Table 7.2 packet (`RC_EYE_RESULT_W`), from the packet catalogue.
pub fn eye_w() -> usize {
    // Computed once: the models call it every cycle.
    static W: std::sync::OnceLock<usize> = std::sync::OnceLock::new();
    *W.get_or_init(|| crate::packet::layout::<EyeResult>(&Params::HARDWARE).bits)
}

/// Bits of a stored pixel: the packet above the pixel offset and flags (bit 17 on), and the
/// hit flag.
pub fn word_w() -> usize {
    eye_w() - 17 + 1
}

/// Words of the store: two tile slots of 256 pixels.
pub const DEPTH: usize = 512;

crate::ports! {
    /// Ports of `pm_ctrl_tile_store`.
    pub struct TileStorePorts {
        rst_ni: input(1),
        cfg_pixels_i: input(18),
        eye_valid_i: input(1),
        eye_ready_o: output(1),
        eye_i: input(eye_w()).handshake("eye_valid_i", Some("eye_ready_o")),
        full_o: output(2),
        release_i: input(2),
        rd_valid_i: input(1),
        rd_ready_o: output(1),
        rd_tag_i: input(1).handshake("rd_valid_i", Some("rd_ready_o")),
        rd_pixel_i: input(8).handshake("rd_valid_i", Some("rd_ready_o")),
        out_valid_o: output(1),
        out_ready_i: input(1),
        out_o: output(eye_w()).handshake("out_valid_o", Some("out_ready_i")),
    }
}

/// A deliberate model fault, for proving that the lockstep catches it where it first shows.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum TileStoreMutation {
    /// Reads address the other tile slot (a swapped tag).
    SwapTag,
}

/// The block's registers and memory.
#[derive(Clone, Debug)]
pub struct CtrlTileStore {
    pub p: TileStorePorts,
    pub mem: Sram1r1w,
    pub count: [u32; 2],
    pub out_valid: bool,
    pub out_tag: bool,
    pub out_pix: u8,
    pub mutation: Option<TileStoreMutation>,
    eye_words: usize,
}

impl Default for CtrlTileStore {
    fn default() -> Self {
        Self::new()
    }
}

/// `cfg_pixels_i` as the pixel counts of slots 0 and 1.
fn pixels(v: u64) -> [u32; 2] {
    [(v & 0x1ff) as u32, (v >> 9 & 0x1ff) as u32]
}

/// `cfg_pixels_i` for slots 0 and 1.
pub fn pack_pixels(p: [u32; 2]) -> u64 {
    u64::from(p[0]) | u64::from(p[1]) << 9
}

/// The stored word of a Table 7.2 packet's bits.
pub fn pack_word(eye: &[u32]) -> Vec<u32> {
    let (ew, ww) = (eye_w(), word_w());
    let mut w = vec![0u32; ww.div_ceil(32)];
    set_bits(&mut w, 0, 1, get_bits(eye, 9, 1));
    let mut at = 17;
    while at < ew {
        let n = (ew - at).min(64);
        set_bits(&mut w, at - 16, n, get_bits(eye, at, n));
        at += n;
    }
    w
}

impl CtrlTileStore {
    pub fn new() -> Self {
        let ew = eye_w();
        CtrlTileStore {
            p: TileStorePorts::new(),
            mem: Sram1r1w::new(word_w(), DEPTH),
            count: [0; 2],
            out_valid: false,
            out_tag: false,
            out_pix: 0,
            mutation: None,
            eye_words: ew.div_ceil(32),
        }
    }

    fn reset(&mut self) {
        self.count = [0; 2];
        self.out_valid = false;
        self.out_tag = false;
        self.out_pix = 0;
    }

    fn eye_ready(&self, cfg_pixels: [u32; 2], tag: bool) -> bool {
        self.count[usize::from(tag)] != cfg_pixels[usize::from(tag)]
    }

    fn rd_ready(&self, out_ready: bool) -> bool {
        !self.out_valid || out_ready
    }

    /// The packet on `out_o`: the read word with the registered tag and offset.
    pub fn out_packet(&self) -> Vec<u32> {
        let (ew, ww) = (eye_w(), word_w());
        let r = self.mem.rdata();
        let mut o = vec![0u32; self.eye_words];
        set_bits(&mut o, 0, 1, u64::from(self.out_tag));
        set_bits(&mut o, 1, 8, u64::from(self.out_pix));
        set_bits(&mut o, 9, 1, get_bits(r, 0, 1));
        let mut at = 1;
        while at < ww {
            let n = (ww - at).min(64);
            set_bits(&mut o, at + 16, n, get_bits(r, at, n));
            at += n;
        }
        debug_assert!(ew == ww + 16);
        o
    }
}

impl CycleModel for CtrlTileStore {
    fn top(&self) -> &str {
        "pm_ctrl_tile_store"
    }
    fn ports(&self) -> &PortMap {
        &self.p.map
    }
    fn eval(&mut self, inp: &[u32], out: &mut [u32]) {
        if !self.p.rst_ni.bit(inp) {
            self.reset();
        }
        let p = &self.p;
        let px = pixels(p.cfg_pixels_i.get(inp));
        let tag = get_bits(p.eye_i.words(inp), 0, 1) == 1;
        p.eye_ready_o.set(out, u64::from(self.eye_ready(px, tag)));
        let full = u64::from(self.count[0] == px[0]) | u64::from(self.count[1] == px[1]) << 1;
        p.full_o.set(out, full);
        p.rd_ready_o
            .set(out, u64::from(self.rd_ready(p.out_ready_i.bit(inp))));
        p.out_valid_o.set(out, u64::from(self.out_valid));
        let pkt = self.out_packet();
        p.out_o.words_mut(out).copy_from_slice(&pkt);
    }
    fn tick(&mut self, inp: &[u32]) {
        let in_reset = !self.p.rst_ni.bit(inp);
        if in_reset {
            self.reset();
        }
        let p = self.p.clone();
        let px = pixels(p.cfg_pixels_i.get(inp));
        let eye = p.eye_i.words(inp);
        let tag = get_bits(eye, 0, 1) == 1;
        let we = p.eye_valid_i.bit(inp) && self.eye_ready(px, tag);
        let out_ready = p.out_ready_i.bit(inp);
        let re = p.rd_valid_i.bit(inp) && self.rd_ready(out_ready);
        let mut rtag = p.rd_tag_i.bit(inp);
        if self.mutation == Some(TileStoreMutation::SwapTag) {
            rtag = !rtag;
        }
        let rpix = p.rd_pixel_i.get(inp) as u8;
        let waddr = get_bits(eye, 0, 9) as usize;
        let waddr = (waddr >> 1) | (waddr & 1) << 8;
        let raddr = usize::from(rpix) | usize::from(rtag) << 8;
        let wdata = pack_word(eye);
        self.mem.clock(we, waddr, &wdata, re, raddr);
        if in_reset {
            return;
        }
        let rel = p.release_i.get(inp);
        for t in 0..2 {
            if we && usize::from(tag) == t {
                self.count[t] += 1;
            }
            if rel >> t & 1 == 1 {
                self.count[t] = 0;
            }
        }
        self.out_valid = re || (self.out_valid && !out_ready);
        if re {
            self.out_tag = rtag;
            self.out_pix = rpix;
        }
    }
    fn trace_signals(&self) -> Vec<TraceSignal> {
        let s = |p: &str, width| TraceSignal {
            path: p.to_string(),
            width,
        };
        vec![s("count_q[0]", 9), s("count_q[1]", 9), s("out_valid_q", 1)]
    }
    fn trace_values(&self, values: &mut Vec<u64>) {
        values.clear();
        values.extend([
            u64::from(self.count[0]),
            u64::from(self.count[1]),
            u64::from(self.out_valid),
        ]);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::packet::encode;

    #[test]
    fn widths_follow_the_packet_catalogue() {
        assert_eq!(eye_w(), 305);
        assert_eq!(word_w(), 289);
    }

    /// A packet stored and read back comes out bit for bit (reserved flags are zero).
    #[test]
    fn a_stored_packet_reads_back_unchanged() {
        let mut m = CtrlTileStore::new();
        let e = EyeResult {
            tag: true,
            ofs: crate::packet::PixelOffset { xo: 3, yo: 11 },
            hit: true,
            x: crate::num::QPos {
                x: 1,
                y: 0xffff,
                z: 77,
            },
            ..EyeResult::default()
        };
        let bits = encode(&e, &Params::HARDWARE).unwrap();
        let words = bits.as_raw_slice().to_vec();
        let addr = 256 + 11 * 16 + 3;
        m.mem.clock(true, addr, &pack_word(&words), false, 0);
        m.mem.clock(false, 0, &[], true, addr);
        m.out_tag = true;
        m.out_pix = 11 * 16 + 3;
        assert_eq!(m.out_packet(), words);
    }
}
