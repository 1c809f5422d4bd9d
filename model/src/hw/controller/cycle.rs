//! The controller top as a [`CycleModel`]: its outputs, its clock edge (the sequencer, the
//! hash, the counters, the children clocked), the edge of the lookup, list heads and link
//! store, and the trace signals. Partners: `settle.rs` (the glue both use),
//! `hw/controller.rs` (the registers).

use super::settle::Glue;
use super::words::{assemble_ray, eye, link_weight_rgb, ray, rgb_bits};
use super::{Controller, ControllerMutation, Phase, CNT_MASK, HEAD_W};
use crate::hw::ctrl_irr_cache::IrrCacheIn;
use crate::num::{QDir, QPos};
use crate::sim::{get_bits, set_bits, CycleModel, PortMap, TraceSignal};

impl Controller {
    /// The clock edge of the lookup, the list heads and the link store (the RTL's u_irr_cache,
    /// u_heads, u_links), from this cycle's registers and glue.
    fn tick_ic(&mut self, inp: &[u32], g: &Glue, drop: bool, flip: bool) {
        let p = self.pp.clone();
        let r = self.r;
        let link_wr = g.ic_link && r.lk;
        let hd_rdata = get_bits(self.u_heads.rdata(), 0, HEAD_W) as u32;
        let lrd = self.u_links.rdata().to_vec();
        let rec = u32::from(self.u_irr_cache.out_rec);
        // The heads: read then written by a link, read by the walk.
        let (hd_req, hd_we, hd_addr) = if g.ic_link {
            (true, r.lk && !drop, rec)
        } else if r.phase == Phase::Link {
            (
                r.lw == 0 && r.pix != 256 && r.rl_bit(r.pix),
                false,
                r.pix & 0xff,
            )
        } else {
            (false, false, rec)
        };
        self.u_heads
            .clock(hd_req, hd_we, hd_addr as usize, &[r.nlinks & 0x3fff]);
        // The link store: written by a link, read by the walk.
        let next = if r.rl_bit(rec) {
            1u64 << 15 | u64::from(hd_rdata)
        } else {
            0
        };
        let w = link_weight_rgb(&g.ts_out, self.u_irr_cache.out_w);
        let mut wb = rgb_bits(w);
        if flip {
            wb ^= 1 << 10 | 1 << 26 | 1 << 42;
        }
        let mut wd = [0u32; 3];
        set_bits(&mut wd, 0, 8, u64::from(r.pix & 0xff));
        set_bits(&mut wd, 8, 48, wb);
        set_bits(&mut wd, 56, 16, next);
        let link = r.phase == Phase::Link;
        if link_wr {
            self.u_links
                .clock(!drop, true, (r.nlinks & 0x3fff) as usize, &wd);
        } else if link && r.lw == 1 {
            self.u_links.clock(true, false, hd_rdata as usize, &wd);
        } else if link && r.lw == 2 && g.ac_ready && get_bits(&lrd, 71, 1) == 1 {
            self.u_links
                .clock(true, false, get_bits(&lrd, 56, 14) as usize, &wd);
        }
        // The lookup.
        let x = get_bits(&g.ts_out, eye::X, 48);
        let n = get_bits(&g.ts_out, eye::N, 32);
        let i = IrrCacheIn {
            enable: g.ic,
            eps_max: p.cfg_eps_max_i.get(inp) as u32,
            kinv: p.cfg_kinv_i.get(inp),
            clear: r.phase == Phase::Wait,
            q_valid: g.ic_q_valid,
            q_pixel: (r.pix & 0xff) as u8,
            q_x: QPos {
                x: x as u16,
                y: (x >> 16) as u16,
                z: (x >> 32) as u16,
            },
            q_n: QDir {
                theta: n as u16,
                phi: (n >> 16) as u16,
            },
            q_r: g.ic_r,
            out_ready: g.ic_end || (g.ic_link && r.lk),
        };
        if p.rst_ni.get(inp) == 1 {
            self.u_irr_cache.tick(&i);
        }
    }
}

impl CycleModel for Controller {
    fn top(&self) -> &str {
        "pm_controller"
    }

    fn ports(&self) -> &PortMap {
        &self.p.map
    }

    fn eval(&mut self, inp: &[u32], out: &mut [u32]) {
        let p = self.pp.clone();
        if p.rst_ni.get(inp) == 0 {
            self.reset();
        }
        let g = self.settle(inp);
        let r = self.r;
        let t = &self.u_tile_store;
        let tp = &t.model.p;
        p.eye_ready_o.wire(out, tp.eye_ready_o, &t.out);
        let q = &self.u_req_issue;
        let qp = &q.model.p;
        p.req_valid_o.wire(out, qp.req_valid_o, &q.out);
        p.req_o.wire(out, qp.req_o, &q.out);
        p.ray_valid_o
            .set(out, (r.phase == Phase::Send && g.ts_out_valid) as u64);
        let mut ray = [0u32; 5];
        assemble_ray(tp.out_o.words(&t.out), r.sr_dir, r.sr_wic, &mut ray);
        if r.phase == Phase::Ic {
            // The second multipliers compute the link's weight in a lookup.
            let w = link_weight_rgb(tp.out_o.words(&t.out), self.u_irr_cache.out_w);
            set_bits(&mut ray, ray::W_ACC, 48, rgb_bits(w));
        }
        if self.mutation == Some(ControllerMutation::WaccBit) {
            ray[ray::W_ACC / 32] ^= 1 << (ray::W_ACC % 32);
        }
        p.ray_o.words_mut(out).copy_from_slice(&ray);
        let a = &self.u_accum;
        let ap = &a.model.p;
        p.res_ready_o
            .set(out, (ap.cmd_ready_o.bit(&a.out) && !g.own_valid) as u64);
        p.pix_valid_o.wire(out, ap.out_valid_o, &a.out);
        p.pix_tag_o.wire(out, ap.out_tag_o, &a.out);
        p.pix_pixel_o.wire(out, ap.out_pixel_o, &a.out);
        p.pix_rgb_o.wire(out, ap.out_rgb_o, &a.out);
        p.tiles_o.set(out, r.tile.into());
        p.fg_end_valid_o.set(out, g.end_valid as u64);
    }

    fn tick(&mut self, inp: &[u32]) {
        let p = self.pp.clone();
        if p.rst_ni.get(inp) == 0 {
            self.reset();
        }
        let g = self.settle(inp);
        let r = self.r;
        let caustic = p.cfg_caustic_i.bit(inp);
        let is = p.cfg_is_i.bit(inp);
        let need_is = is || g.ic;
        // The link mutations, on the run's first link write.
        let first_write = r.phase == Phase::Ic && g.ic_link && r.lk && !self.mutated;
        let drop = first_write && self.mutation == Some(ControllerMutation::DropLink);
        let flip = first_write && self.mutation == Some(ControllerMutation::LinkWeightBit);
        if drop || flip {
            self.mutated = true;
        }
        let mut d = r;
        d.end = r.end || g.end_fire;
        if g.hash_en {
            if r.hstep == 8 && !is {
                d.hv = (g.fin >> 40) as u32;
                d.hdone = true;
                d.hstep = 0;
            } else if r.hstep == 12 {
                d.hc = (g.fin >> 40) as u32;
                d.hdone = true;
                d.hstep = 0;
            } else {
                d.hz = g.prod;
                d.hstep = r.hstep + 1;
                if r.hstep == 4 {
                    d.hu = (g.fin >> 40) as u32;
                }
                if r.hstep == 8 {
                    d.hv = (g.fin >> 40) as u32;
                }
            }
        }
        if g.fg_in_fire {
            d.hdone = false;
            d.smp = false;
            d.rays = r.rays + 1;
            d.fgpix = r.pix & 0xff;
            d.fgwic = if is {
                g.it_w_ic
            } else {
                p.cfg_w_ic_i.get(inp) as u16
            };
        }
        if g.it_load_fire {
            d.loaded = true;
        }
        if g.it_smp_fire {
            d.smp = true;
        }
        if g.res_fire && g.res_is {
            d.nisr = (r.nisr + 1) & 0x1ff;
        }
        if g.rs_in_fire {
            d.nrays = (r.nrays + 1) & CNT_MASK;
        }
        if g.res_fire && !g.res_is {
            d.nrecv = (r.nrecv + 1) & CNT_MASK;
        }
        if g.ts_rd_valid && g.ts_rd_ready && r.phase == Phase::Send {
            d.sr_dir = g.rs_out_dir;
            d.sr_wic = g.rs_out_w_ic;
        }
        match r.phase {
            Phase::Wait => {
                if g.full >> r.cur as u32 & 1 == 1 {
                    d.phase = Phase::Rd;
                }
            }
            Phase::Rd => {
                if g.ts_rd_ready {
                    d.phase = Phase::Px;
                }
            }
            Phase::Px => {
                if g.ac_fire_own {
                    d.init = true;
                }
                if g.rq_px_fire {
                    d.px = true;
                    if g.hit && caustic {
                        d.ncaus = (r.ncaus + 1) & CNT_MASK;
                    }
                    if g.hit && need_is {
                        d.nhit = (r.nhit + 1) & 0x1ff;
                    }
                }
                if g.advance {
                    d.init = false;
                    d.px = false;
                    (d.pix, d.phase) = if r.pix == 255 {
                        (0, Phase::GenRd)
                    } else {
                        (r.pix + 1, Phase::Rd)
                    };
                }
            }
            Phase::GenRd => {
                if g.ts_rd_valid && g.ts_rd_ready {
                    d.phase = if g.ic { Phase::Ic } else { Phase::Gen };
                }
            }
            Phase::Ic => {
                if g.ic_q_valid && self.u_irr_cache.q_ready() {
                    d.icq = true;
                }
                if g.ic_link {
                    d.lk = !r.lk;
                    if r.lk && !drop {
                        let rec = u32::from(self.u_irr_cache.out_rec);
                        d.rl[rec as usize / 64] |= 1 << (rec % 64);
                        d.nlinks = (r.nlinks + 1) & 0x7fff;
                    }
                }
                if g.ic_end {
                    d.icq = false;
                    if self.u_irr_cache.out_fg {
                        d.phase = Phase::Gen;
                    }
                }
                if g.icadv {
                    d.pix = r.pix + 1;
                    d.phase = if r.pix == 255 {
                        Phase::Start
                    } else {
                        Phase::GenRd
                    };
                }
            }
            Phase::Gen => {
                if g.gadvance {
                    d.rays = 0;
                    d.loaded = false;
                    d.pix = r.pix + 1;
                    d.phase = if r.pix == 255 {
                        Phase::Start
                    } else {
                        Phase::GenRd
                    };
                }
            }
            Phase::Start => {
                if g.fg_in_ready {
                    d.phase = Phase::Send;
                }
            }
            Phase::Send => {
                if g.send_done {
                    d.phase = if g.ic { Phase::Link } else { Phase::Read };
                    d.pix = 0;
                    d.end = false;
                }
            }
            Phase::Link => match r.lw {
                0 => {
                    if r.pix == 256 {
                        d.phase = Phase::Read;
                        d.pix = 0;
                    } else if r.rl_bit(r.pix) {
                        d.lw = 1;
                    } else {
                        d.pix = r.pix + 1;
                    }
                }
                1 => d.lw = 2,
                _ => {
                    if g.ac_fire_own && get_bits(self.u_links.rdata(), 71, 1) == 0 {
                        d.lw = 0;
                        d.pix = r.pix + 1;
                    }
                }
            },
            Phase::Read => {
                if g.ac_fire_own {
                    d.pix = r.pix + 1;
                }
                if g.read_done {
                    d.phase = Phase::Wait;
                    d.pix = 0;
                    d.cur = !r.cur;
                    d.tile = r.tile.wrapping_add(1);
                    d.ncaus = 0;
                    d.nrays = 0;
                    d.nrecv = 0;
                    d.nhit = 0;
                    d.nisr = 0;
                    d.rl = [0; 4];
                    d.nlinks = 0;
                }
            }
        }
        self.tick_ic(inp, &g, drop, flip);
        self.u_tile_store.tick();
        self.u_req_issue.tick();
        self.u_fg_dir.tick();
        self.u_ray_store.tick();
        self.u_accum.tick();
        self.u_is_store.tick();
        self.u_is_table.tick();
        if p.rst_ni.get(inp) == 1 {
            self.r = d;
        }
    }

    fn trace_signals(&self) -> Vec<TraceSignal> {
        [
            ("phase_q", 4),
            ("cur_q", 1),
            ("tile_q", 32),
            ("pix_q", 9),
            ("rays_q", 7),
            ("hstep_q", 4),
            ("hdone_q", 1),
            ("ncaus_q", 15),
            ("nrays_q", 15),
            ("nrecv_q", 15),
            ("loaded_q", 1),
            ("smp_q", 1),
            ("nhit_q", 9),
            ("nisr_q", 9),
            ("icq_q", 1),
            ("lk_q", 1),
            ("nlinks_q", 15),
            ("lw_q", 2),
            // The sub-blocks' FSM states, under the RTL's instance names.
            ("u_fg_dir.state_q", 3),
            ("u_is_table.state_q", 3),
            ("u_irr_cache.state_q", 3),
        ]
        .into_iter()
        .map(|(n, w)| TraceSignal {
            path: n.to_string(),
            width: w,
        })
        .collect()
    }

    fn trace_values(&self, values: &mut Vec<u64>) {
        let r = &self.r;
        values.clear();
        values.extend([
            r.phase as u64,
            r.cur as u64,
            r.tile.into(),
            r.pix.into(),
            r.rays.into(),
            r.hstep.into(),
            r.hdone as u64,
            r.ncaus.into(),
            r.nrays.into(),
            r.nrecv.into(),
            r.loaded as u64,
            r.smp as u64,
            r.nhit.into(),
            r.nisr.into(),
            r.icq as u64,
            r.lk as u64,
            r.nlinks.into(),
            r.lw.into(),
            self.u_fg_dir.model.unit.state as u64,
            self.u_is_table.model.unit.state as u64,
            self.u_irr_cache.state as u64,
        ]);
    }

    fn describe(&self) -> String {
        format!("{:?}", self.r)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// One value per traced signal, however often it is asked (the harness reuses one buffer
    /// every cycle; appending made a run's memory grow with its length).
    #[test]
    fn trace_values_replace_the_buffer() {
        let m = Controller::new();
        let mut v = vec![7u64; 3];
        m.trace_values(&mut v);
        m.trace_values(&mut v);
        assert_eq!(v.len(), m.trace_signals().len());
    }
}
