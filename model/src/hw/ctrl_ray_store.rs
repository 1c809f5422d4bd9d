//! Cycle model of `rtl/pm_ctrl_ray_store.sv`, the controller's final-gather ray store and
//! direction-binned reordering (seed section 7.3.3; docs/controller.md, tile flow step 5): the
//! tile's rays in generation order in one [`Sram1r1w`], each appended to its bin's linked list
//! (a second [`Sram1r1w`] of next pointers, head and tail registers per bin), then sent bin by
//! bin, in store order within a bin: the golden model's
//! [`send_order`](crate::controller::reorder::send_order). Stimulus
//! `testbench/src/stim/ctrl_ray_store.rs`, test `testbench/tests/ctrl_ray_store.rs`.

use super::sram_1r1w::Sram1r1w;
use crate::sim::{CycleModel, PortMap, TraceSignal};

/// Rays a tile may hold: `P N_FG` at `N_FG = 64` (the default).
pub const MAX_RAYS: usize = 16384;
/// Bits of a ray index.
pub const PTR_W: usize = 14;
/// Bins of the largest grid (`cfg_bins_i = 8`).
pub const BINS: usize = 64;
/// Bits of a stored ray: pixel 8, direction code 32, `W_IC` 16.
pub const RAY_BITS: usize = 56;

crate::ports! {
    /// Ports of `pm_ctrl_ray_store` with its default `MaxRays`.
    pub struct RayStorePorts {
        rst_ni: input(1),
        cfg_bins_i: input(4),
        in_valid_i: input(1),
        in_ready_o: output(1),
        in_pixel_i: input(8).handshake("in_valid_i", Some("in_ready_o")),
        in_dir_i: input(32).handshake("in_valid_i", Some("in_ready_o")),
        in_w_ic_i: input(16).handshake("in_valid_i", Some("in_ready_o")),
        start_i: input(1),
        sending_o: output(1),
        count_o: output(PTR_W + 1),
        out_valid_o: output(1),
        out_ready_i: input(1),
        out_pixel_o: output(8).handshake("out_valid_o", Some("out_ready_i")),
        out_dir_o: output(32).handshake("out_valid_o", Some("out_ready_i")),
        out_w_ic_o: output(16).handshake("out_valid_o", Some("out_ready_i")),
    }
}

/// The direction bin of the `{phi, theta}` code `d` among `b^2` bins (the RTL's `bin_of`).
pub fn bin_of(d: u32, b: u32) -> usize {
    let t = ((d & 0xffff) * b) >> 16;
    let p = ((d >> 16) * b) >> 16;
    ((t * b + p) & 63) as usize
}

/// A deliberate model fault, for proving that the lockstep catches it where it first shows.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum RayStoreMutation {
    /// Bins 0 and 1 are swept in the opposite order.
    SwapBins,
}

/// The block's registers and memories.
#[derive(Clone, Debug)]
pub struct CtrlRayStore {
    pub p: RayStorePorts,
    pub rays: Sram1r1w,
    pub next: Sram1r1w,
    pub send: bool,
    pub count: usize,
    pub bin: usize,
    pub follow: bool,
    pub out_valid: bool,
    head: [usize; BINS],
    tail: [usize; BINS],
    used: u64,
    pub mutation: Option<RayStoreMutation>,
}

impl Default for CtrlRayStore {
    fn default() -> Self {
        Self::new()
    }
}

impl CtrlRayStore {
    pub fn new() -> Self {
        CtrlRayStore {
            p: RayStorePorts::new(),
            rays: Sram1r1w::new(RAY_BITS, MAX_RAYS),
            next: Sram1r1w::new(PTR_W, MAX_RAYS),
            send: false,
            count: 0,
            bin: 0,
            follow: false,
            out_valid: false,
            head: [0; BINS],
            tail: [0; BINS],
            used: 0,
            mutation: None,
        }
    }

    fn reset(&mut self) {
        self.send = false;
        self.count = 0;
        self.bin = 0;
        self.follow = false;
        self.out_valid = false;
        self.used = 0;
    }

    fn in_ready(&self) -> bool {
        !self.send && self.count != MAX_RAYS
    }

    /// The bin swept at step `k` of the sweep.
    fn swept(&self, k: usize) -> usize {
        match (self.mutation, k) {
            (Some(RayStoreMutation::SwapBins), 0) => 1,
            (Some(RayStoreMutation::SwapBins), 1) => 0,
            _ => k,
        }
    }

    fn cur_ok(&self, nbins: usize) -> bool {
        self.bin != nbins && (self.follow || self.used >> (self.swept(self.bin) & 63) & 1 == 1)
    }

    fn rd_addr(&self) -> usize {
        if self.follow {
            self.next.rdata()[0] as usize
        } else {
            self.head[self.swept(self.bin) & 63]
        }
    }
}

impl CycleModel for CtrlRayStore {
    fn top(&self) -> &str {
        "pm_ctrl_ray_store"
    }
    fn ports(&self) -> &PortMap {
        &self.p.map
    }
    fn eval(&mut self, inp: &[u32], out: &mut [u32]) {
        if !self.p.rst_ni.bit(inp) {
            self.reset();
        }
        let p = &self.p;
        p.in_ready_o.set(out, u64::from(self.in_ready()));
        p.sending_o.set(out, u64::from(self.send));
        p.count_o.set(out, self.count as u64);
        p.out_valid_o.set(out, u64::from(self.out_valid));
        let r = crate::sim::get_bits(self.rays.rdata(), 0, 56);
        p.out_pixel_o.set(out, r & 0xff);
        p.out_dir_o.set(out, r >> 8 & 0xffff_ffff);
        p.out_w_ic_o.set(out, r >> 40);
    }
    fn tick(&mut self, inp: &[u32]) {
        let in_reset = !self.p.rst_ni.bit(inp);
        if in_reset {
            self.reset();
        }
        let p = self.p.clone();
        let b = p.cfg_bins_i.get(inp) as u32;
        let nbins = (b * b) as usize;
        let in_fire = p.in_valid_i.bit(inp) && self.in_ready();
        let dir = p.in_dir_i.get(inp) as u32;
        let in_bin = bin_of(dir, b);
        let out_ready = p.out_ready_i.bit(inp);
        let can_issue = !self.out_valid || out_ready;
        let cur_ok = self.cur_ok(nbins);
        let rd_addr = self.rd_addr();
        let re = self.send && cur_ok && can_issue;
        let used_in = self.used >> in_bin & 1 == 1;
        let word = p.in_pixel_i.get(inp) | u64::from(dir) << 8 | p.in_w_ic_i.get(inp) << 40;
        let wdata = [word as u32, (word >> 32) as u32];
        let cnt = (self.count % MAX_RAYS) as u32;
        self.rays.clock(in_fire, cnt as usize, &wdata, re, rd_addr);
        self.next
            .clock(in_fire && used_in, self.tail[in_bin], &[cnt], re, rd_addr);
        if in_fire {
            self.tail[in_bin] = cnt as usize;
            if !used_in {
                self.head[in_bin] = cnt as usize;
            }
        }
        if in_reset {
            return;
        }
        let (send0, bin0) = (self.send, self.bin);
        let mut out_valid = self.out_valid && !out_ready;
        if !self.send {
            if in_fire {
                self.count += 1;
                self.used |= 1 << in_bin;
            }
            if p.start_i.bit(inp) {
                self.send = true;
                self.bin = 0;
                self.follow = false;
            }
        } else if re {
            out_valid = true;
            if rd_addr == self.tail[self.swept(self.bin) & 63] {
                self.follow = false;
                self.bin += 1;
            } else {
                self.follow = true;
            }
        } else if !cur_ok && self.bin != nbins {
            self.bin += 1;
        }
        // Every bin swept and the last ray taken: empty again.
        if send0 && bin0 == nbins && !out_valid {
            self.send = false;
            self.count = 0;
            self.used = 0;
        }
        self.out_valid = out_valid;
    }
    fn trace_signals(&self) -> Vec<TraceSignal> {
        let s = |p: &str, width| TraceSignal {
            path: p.to_string(),
            width,
        };
        vec![
            s("send_q", 1),
            s("count_q", PTR_W + 1),
            s("bin_q", 7),
            s("follow_q", 1),
        ]
    }
    fn trace_values(&self, values: &mut Vec<u64>) {
        values.clear();
        values.extend([
            u64::from(self.send),
            self.count as u64,
            self.bin as u64,
            u64::from(self.follow),
        ]);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::controller::reorder;
    use crate::num::QDir;

    #[test]
    fn bins_are_the_reorder_units() {
        let mut s = 9u64;
        for b in 1..=8u32 {
            for _ in 0..2000 {
                s = crate::sampling::mix64(s);
                let d = QDir {
                    theta: s as u16,
                    phi: (s >> 16) as u16,
                };
                let code = u32::from(d.theta) | u32::from(d.phi) << 16;
                assert_eq!(bin_of(code, b), reorder::bin_of(d, b) as usize);
            }
        }
    }
}
