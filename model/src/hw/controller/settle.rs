//! The controller top's combinational glue ([`Glue`]): the children's inputs driven from the
//! top's inputs, registers and the other children's outputs, each child evaluated once its
//! inputs are known. Partners: `hw/controller.rs` (the top), `cycle.rs` (the outputs and clock edge
//! that use the glue).

use super::hash::{counter, hash_product};
use super::words::eye;
use super::{is_w, Controller, ControllerMutation, Phase, CNT_MASK, RES_IS_AT};
use crate::hw::ctrl_accum::op;
use crate::hw::ctrl_tile_store::pack_pixels;
use crate::params::Params;
use crate::sim::get_bits;

/// Combinational signals of the top for one cycle's inputs.
#[derive(Clone, Copy, Debug, Default)]
pub(super) struct Glue {
    pub(super) hit: bool,
    pub(super) own_valid: bool,
    pub(super) advance: bool,
    pub(super) gadvance: bool,
    pub(super) hash_en: bool,
    pub(super) res_fire: bool,
    pub(super) send_done: bool,
    pub(super) read_done: bool,
    pub(super) end_valid: bool,
    pub(super) end_fire: bool,
    pub(super) res_is: bool,
    pub(super) is_in: bool,
    pub(super) it_load_fire: bool,
    pub(super) it_smp_fire: bool,
    pub(super) it_w_ic: u16,
    pub(super) ts_rd_valid: bool,
    pub(super) ts_rd_ready: bool,
    pub(super) ts_out_valid: bool,
    pub(super) ac_fire_own: bool,
    pub(super) rq_px_fire: bool,
    pub(super) fg_in_fire: bool,
    pub(super) fg_in_ready: bool,
    pub(super) rs_in_fire: bool,
    pub(super) rs_out_dir: u32,
    pub(super) rs_out_w_ic: u16,
    pub(super) rs_sending: bool,
    pub(super) full: u64,
    pub(super) prod: u64,
    pub(super) fin: u64,
    pub(super) ic: bool,
    pub(super) ic_q_valid: bool,
    pub(super) ic_link: bool,
    pub(super) ic_end: bool,
    pub(super) icadv: bool,
    pub(super) ic_r: u16,
    pub(super) ac_ready: bool,
    /// The central table's word on its output (the pixel of the lookup).
    pub(super) ts_out: [u32; 10],
}

impl Controller {
    /// Drive the children's inputs from the top's inputs, registers and the other children's
    /// outputs, evaluating each once its inputs are known (register-only outputs first).
    pub(super) fn settle(&mut self, inp: &[u32]) -> Glue {
        let (p, tp, qp, sp, ap, ip) = (
            self.pp.clone(),
            self.tp.clone(),
            self.qp.clone(),
            self.sp.clone(),
            self.ap.clone(),
            self.ip.clone(),
        );
        let r = self.r;
        let rst = p.rst_ni.get(inp);
        let n_fg = p.cfg_n_fg_i.get(inp) as u32;
        let is = p.cfg_is_i.bit(inp);
        let mut g = Glue::default();

        // The IS answer store and the IS table: their outputs used below are register-only.
        let ih = self.u_is_table.model.h.clone();
        {
            let t = &mut self.u_is_table;
            ih.rst_ni.set(&mut t.inp, rst);
            ih.cfg_floor_i.wire(&mut t.inp, p.cfg_floor_i, inp);
            ih.cfg_kw_i.wire(&mut t.inp, p.cfg_kw_i, inp);
            ih.u_i.set(&mut t.inp, r.hc.into());
            ih.load_valid_i.set(&mut t.inp, 0);
            t.eval();
        }
        ip.rst_ni.set(&mut self.u_is_store.inp, rst);
        self.u_is_store.eval();
        {
            let rd = ip.rdata_o.words(&self.u_is_store.out).to_vec();
            let mut cells = vec![0u32; 16 * Params::HARDWARE.c_j() / 32];
            for (k, c) in cells.iter_mut().enumerate() {
                *c = get_bits(&rd, 16 + 32 * k, 32) as u32;
            }
            let t = &mut self.u_is_table;
            ih.cells_i.words_mut(&mut t.inp).copy_from_slice(&cells);
        }
        let it_res_valid = ih.res_valid_o.bit(&self.u_is_table.out);
        let it_cell = ih.cell_o.get(&self.u_is_table.out) as u32;
        g.it_w_ic = ih.w_ic_o.get(&self.u_is_table.out) as u16;
        let (fu, fv) = if is {
            let c = match self.mutation {
                Some(ControllerMutation::CellPick) => it_cell ^ 1,
                _ => it_cell,
            };
            let (ct, cp) = (
                Params::HARDWARE.c_j_theta as u64,
                Params::HARDWARE.c_j_phi as u64,
            );
            let (row, col) = (u64::from(c) / cp, u64::from(c) % cp);
            (
                ((row << 24 | u64::from(r.hu)) / ct) as u32 & 0xff_ffff,
                ((col << 24 | u64::from(r.hv)) / cp) as u32 & 0xff_ffff,
            )
        } else {
            (r.hu, r.hv)
        };
        let fg_in_valid = r.hdone && (!is || it_res_valid);

        // The register-only outputs: evaluate every child with its reset and static inputs.
        {
            let t = &mut self.u_tile_store;
            tp.rst_ni.set(&mut t.inp, rst);
            tp.cfg_pixels_i.set(&mut t.inp, pack_pixels([256, 256]));
            tp.eye_valid_i.wire(&mut t.inp, p.eye_valid_i, inp);
            tp.eye_i.wire(&mut t.inp, p.eye_i, inp);
            tp.rd_tag_i.set(&mut t.inp, r.cur as u64);
        }
        {
            let q = &mut self.u_req_issue;
            qp.rst_ni.set(&mut q.inp, rst);
            qp.cfg_caustic_i.wire(&mut q.inp, p.cfg_caustic_i, inp);
            qp.cfg_is_i
                .set(&mut q.inp, (is || p.cfg_ic_i.bit(inp)) as u64);
            qp.req_ready_i.wire(&mut q.inp, p.req_ready_i, inp);
        }
        {
            let f = &mut self.u_fg_dir;
            let fh = f.model.h.clone();
            fh.rst_ni.set(&mut f.inp, rst);
            fh.u_i.set(&mut f.inp, fu.into());
            fh.v_i.set(&mut f.inp, fv.into());
            fh.in_valid_i.set(&mut f.inp, fg_in_valid as u64);
        }
        {
            let s = &mut self.u_ray_store;
            sp.rst_ni.set(&mut s.inp, rst);
            sp.cfg_bins_i.wire(&mut s.inp, p.cfg_bins_i, inp);
            sp.in_pixel_i.set(&mut s.inp, r.fgpix.into());
            sp.in_w_ic_i.set(&mut s.inp, r.fgwic.into());
        }
        {
            let a = &mut self.u_accum;
            ap.rst_ni.set(&mut a.inp, rst);
            ap.cmd_rec_i.set(&mut a.inp, u64::from(r.pix & 0xff));
            ap.out_ready_i.wire(&mut a.inp, p.pix_ready_i, inp);
        }
        self.u_tile_store.eval();
        self.u_fg_dir.eval();
        self.u_ray_store.eval();
        self.u_accum.eval();

        let fh = self.u_fg_dir.model.h.clone();
        let mut ts_out = [0u32; 10];
        ts_out.copy_from_slice(tp.out_o.words(&self.u_tile_store.out));
        g.ts_out_valid = tp.out_valid_o.bit(&self.u_tile_store.out);
        g.full = tp.full_o.get(&self.u_tile_store.out);
        g.hit = get_bits(&ts_out, eye::HIT, 1) == 1;
        let ac_ready = ap.cmd_ready_o.bit(&self.u_accum.out);
        let rs_out_valid = sp.out_valid_o.bit(&self.u_ray_store.out);
        let rs_out_pixel = sp.out_pixel_o.get(&self.u_ray_store.out);
        g.rs_out_dir = sp.out_dir_o.get(&self.u_ray_store.out) as u32;
        g.rs_out_w_ic = sp.out_w_ic_o.get(&self.u_ray_store.out) as u16;
        g.rs_sending = sp.sending_o.bit(&self.u_ray_store.out);
        let rs_in_ready = sp.in_ready_o.bit(&self.u_ray_store.out);
        g.fg_in_ready = fh.in_ready_o.bit(&self.u_fg_dir.out);
        let fg_out_valid = fh.out_valid_o.bit(&self.u_fg_dir.out);

        let (phase, px_ph) = (r.phase, r.phase == Phase::Px);
        g.own_valid = (px_ph && !r.init)
            || (phase == Phase::Read && r.pix != 256)
            || (phase == Phase::Link && r.lw == 2);
        g.advance = px_ph && r.init && r.px;
        let gen = phase == Phase::Gen;
        g.gadvance = gen && (!g.hit || r.rays == n_fg);
        g.hash_en = gen && g.hit && r.rays != n_fg && !r.hdone;
        let res_valid = p.res_valid_i.bit(inp);
        let res_ready = ac_ready && !g.own_valid;
        g.res_fire = res_valid && res_ready;
        g.res_is = get_bits(p.res_i.words(inp), 1, 2) == 2;
        g.is_in = r.nisr == r.nhit;
        let rays_out = phase == Phase::Send && !g.rs_sending && !g.ts_out_valid;
        g.end_valid = rays_out && !r.end;
        g.end_fire = g.end_valid && p.fg_end_ready_i.bit(inp);
        g.send_done =
            rays_out && r.nrecv == (r.ncaus + r.nrays) & CNT_MASK && (r.end || g.end_fire);
        g.read_done = phase == Phase::Read && r.pix == 256 && ac_ready;

        // The central table's read port and release.
        let ray_ready = p.ray_ready_i.bit(inp);
        g.ts_rd_valid = phase == Phase::Rd
            || (phase == Phase::GenRd && g.is_in)
            || (phase == Phase::Send && rs_out_valid);
        // Irradiance caching: the lookup's handshakes.
        g.ic = p.cfg_ic_i.bit(inp);
        {
            let u = &self.u_irr_cache;
            let icp = phase == Phase::Ic;
            g.ic_q_valid = icp && g.hit && !r.icq;
            g.ic_link = icp && u.out_valid() && !u.out_last;
            g.ic_end = icp && u.out_valid() && u.out_last;
            g.icadv = icp && (!g.hit || (g.ic_end && !u.out_fg));
            let rad = get_bits(ip.rdata_o.words(&self.u_is_store.out), 0, 16) as u16;
            let e = rad >> 10 & 0x1f;
            g.ic_r = if rad & 0x8000 == 0 && e != 0 && e != 31 {
                rad
            } else {
                p.cfg_r_fb_i.get(inp) as u16
            };
        }
        g.ac_ready = ac_ready;
        g.ts_out = ts_out;
        let rd_pixel = if phase == Phase::Send {
            rs_out_pixel
        } else {
            u64::from(r.pix & 0xff)
        };
        let ts_out_ready =
            (phase == Phase::Send && ray_ready) || g.advance || g.gadvance || g.icadv;
        let release = if g.read_done { 1u64 << r.cur as u32 } else { 0 };
        {
            let t = &mut self.u_tile_store;
            tp.rd_valid_i.set(&mut t.inp, g.ts_rd_valid as u64);
            tp.rd_pixel_i.set(&mut t.inp, rd_pixel);
            tp.out_ready_i.set(&mut t.inp, ts_out_ready as u64);
            tp.release_i.set(&mut t.inp, release);
            t.eval();
        }
        g.ts_rd_ready = tp.rd_ready_o.bit(&self.u_tile_store.out);

        // The IS answer store: written by each IS/Ravg result, read with the pixel.
        {
            let m = &mut self.u_is_store;
            let res = p.res_i.words(inp);
            let we = g.res_fire && g.res_is;
            ip.we_i.set(&mut m.inp, we as u64);
            ip.waddr_i.set(&mut m.inp, get_bits(res, 3, 8));
            let wd = ip.wdata_i.words_mut(&mut m.inp);
            for (k, w) in wd.iter_mut().enumerate() {
                let n = (is_w() - 32 * k).min(32);
                *w = get_bits(res, RES_IS_AT + 32 * k, n) as u32;
            }
            let re = phase == Phase::GenRd && g.is_in && g.ts_rd_ready;
            ip.re_i.set(&mut m.inp, re as u64);
            ip.raddr_i.set(&mut m.inp, u64::from(r.pix & 0xff));
        }

        // The IS table: load the pixel's answer, one sample per ray.
        {
            let t = &mut self.u_is_table;
            let load = gen && is && g.hit && !r.loaded;
            let smp = gen && is && r.loaded && r.hdone && !r.smp;
            ih.load_valid_i.set(&mut t.inp, load as u64);
            ih.smp_valid_i.set(&mut t.inp, smp as u64);
            ih.res_ready_i
                .set(&mut t.inp, (g.fg_in_ready && r.hdone) as u64);
            t.eval();
            g.it_load_fire = load && ih.load_ready_o.bit(&t.out);
            g.it_smp_fire = smp && ih.smp_ready_o.bit(&t.out);
        }

        // The ray store.
        let rs_start = phase == Phase::Start && g.fg_in_ready;
        {
            let s = &mut self.u_ray_store;
            sp.in_valid_i.set(&mut s.inp, fg_out_valid as u64);
            sp.in_dir_i.set(
                &mut s.inp,
                fh.phi_o.get(&self.u_fg_dir.out) << 16 | fh.theta_o.get(&self.u_fg_dir.out),
            );
            sp.start_i.set(&mut s.inp, rs_start as u64);
            sp.out_ready_i
                .set(&mut s.inp, (phase == Phase::Send && g.ts_rd_ready) as u64);
            s.eval();
        }
        g.rs_in_fire = fg_out_valid && rs_in_ready;

        // The direction unit.
        {
            let f = &mut self.u_fg_dir;
            fh.n_theta_i.set(&mut f.inp, get_bits(&ts_out, eye::N, 16));
            fh.n_phi_i
                .set(&mut f.inp, get_bits(&ts_out, eye::N + 16, 16));
            fh.out_ready_i.set(&mut f.inp, rs_in_ready as u64);
            f.eval();
        }
        g.fg_in_fire = fg_in_valid && g.fg_in_ready;

        // The accumulator's command port: own commands first, then results.
        {
            let a = &mut self.u_accum;
            let res = p.res_i.words(inp);
            let mut cop = op::INIT;
            let mut tag = r.cur as u64;
            let mut pixel = u64::from(r.pix & 0xff);
            let mut ca = get_bits(&ts_out, eye::L_DIRECT, 48);
            let mut cb = 0;
            let lrd = self.u_links.rdata();
            if phase == Phase::Read {
                cop = op::READ;
                ca = 0;
            } else if phase == Phase::Link {
                cop = op::LINK;
                pixel = get_bits(lrd, 0, 8);
                ca = get_bits(lrd, 8, 48);
            } else if !g.own_valid {
                let fg = get_bits(res, 1, 2) == 0;
                cop = if fg { op::FG } else { op::CAUSTIC };
                tag = get_bits(res, 0, 1);
                pixel = get_bits(res, 3, 8);
                ca = get_bits(res, 11, 48);
                cb = if fg { get_bits(res, 59, 48) } else { 0 };
            }
            ap.cmd_valid_i
                .set(&mut a.inp, (g.own_valid || (res_valid && !g.res_is)) as u64);
            ap.cmd_op_i.set(&mut a.inp, cop);
            ap.cmd_tag_i.set(&mut a.inp, tag);
            ap.cmd_pixel_i.set(&mut a.inp, pixel);
            ap.cmd_a_i.set(&mut a.inp, ca);
            ap.cmd_b_i.set(&mut a.inp, cb);
            a.eval();
        }
        g.ac_fire_own = g.own_valid && ac_ready;

        // The request issue.
        {
            let q = &mut self.u_req_issue;
            qp.px_valid_i
                .set(&mut q.inp, (px_ph && r.init && !r.px) as u64);
            qp.px_i.words_mut(&mut q.inp).copy_from_slice(&ts_out);
            q.eval();
            g.rq_px_fire = px_ph && r.init && !r.px && qp.px_ready_o.bit(&q.out);
        }

        // The hash's multiplier.
        let seed = p.cfg_seed_i.get(inp);
        let tile = (p.cfg_tile0_i.get(inp) as u32).wrapping_add(r.tile);
        let dim_v = match self.mutation {
            Some(ControllerMutation::HashDim) => 1,
            _ => 2,
        };
        g.fin = r.hz ^ (r.hz >> 31);
        g.prod = hash_product(
            r.hstep,
            r.hz,
            counter(tile, r.pix, r.rays, 1),
            counter(tile, r.pix, r.rays, dim_v),
            counter(tile, r.pix, r.rays, 0),
            seed,
        );
        g
    }
}
