// The controller top (seed section 7.3.3; docs/controller.md, "Tile flow" and "RTL"): the
// controller blocks composed into the tile flow, stage 3 of issue 12 (irradiance caching on or
// off, cfg_ic_i; importance sampling on or off, cfg_is_i). Per tile, in order:
// - the ray caster's Table 7.2 packets fill the central table (pm_ctrl_tile_store, two tiles in
//   flight: the next tile fills while this one is worked on);
// - request pass, pixel by pixel in address order ({yo, xo}, row-major): the frame buffer is
//   initialised (pm_ctrl_accum OpInit) and the pixel goes to pm_ctrl_req_issue (the caustic
//   request and, with caching or importance sampling, the IS/Ravg request, Table 7.4);
// - the IS/Ravg answers (Table 7.6 type 2, any order) are written by pixel into u_is_store
//   (pm_sram_1r1w, 256 x (16 + 16 C_J): the record radius and the cells); the ray pass
//   starts once every one of them is in;
// - ray pass, the same order (the golden arrival order). With caching (PhIc) a hit pixel is
//   first looked up in pm_ctrl_irr_cache (datapath::ic_lookup; its radius R_avg from
//   u_is_store, cfg_r_fb_i when not a positive normal binary16): each link it hands over (a
//   usable record, its normalised weight w) goes into the link store u_links (pm_sram_1rw,
//   16384 x 72: the dependent pixel, the RGB weight rgb_scale(pixel_weight(W_acc, f_d), w),
//   next) at the head of its record's list (u_heads, pm_sram_1rw, 256 x 14, and rl_q, which
//   records have a list); a pixel with links does not gather, one without (the cache made it
//   a record) does. A final-gathering hit pixel gets N_FG directions: the counter hash
//   controller::rng::hash24 (SplitMix64's finaliser, one 64-bit multiply per cycle) gives
//   (u, v) and, with importance sampling, the cell's uniform (Dim::Cell); the pixel's answer
//   is loaded into pm_ctrl_is_table, which picks the cell and W_IC per ray, and
//   datapath::cell_uv maps (u, v) into the cell; pm_ctrl_fg_dir gives the direction code,
//   pm_ctrl_ray_store stores the ray with its W_IC (without importance sampling the
//   cosine-distributed (u, v) and cfg_w_ic_i);
// - send: the ray store's rays leave direction-binned; each ray's pixel is read back from the
//   central table and the Table 7.5 packet is assembled (origin datapath::fg_origin, W_acc =
//   rgb_scale(pixel_weight(W_acc, f_d), W_IC));
// - the Table 7.6 results (caustic and final-gather, any order) go into pm_ctrl_accum;
// - with caching, when every result is in (PhLink): record by record in address order, its
//   list walked from its head into pm_ctrl_accum's OpLink (the record's irradiance rounded
//   to binary16, times the link's weight, into the dependent pixel's frame buffer);
// - read-out: every pixel's frame buffer leaves rounded to binary16 on pix_*, and the tile's
//   slot is released.
// Bit-exact to the golden tile loop (model/src/render/tile.rs, controller::datapath::ic_lookup
// and fg_ray); cycle model model/src/hw/controller.rs; stimulus
// testbench/src/stim/controller.rs; test testbench/tests/controller.rs.
//
// Not in this stage (the environment must keep them off; the testbench and pmsim refuse
// configurations with them on): edge tiles (every tile has 256 pixels), several pixel samples.
//
// Timing contract:
// - Config (cfg_*_i) is static while any tile is in the controller. cfg_w_ic_i is W_IC
//   without a table (datapath::w_ic(None), the embedded CPU's constant), cfg_seed_i the
//   pass's random seed (tile.rs ctrl_seed), cfg_n_fg_i in 1..64, cfg_bins_i in 1..8;
//   cfg_is_i importance sampling, cfg_floor_i and cfg_kw_i pm_ctrl_is_table's (CtrlConfig
//   floor_q8 and kw); cfg_ic_i irradiance caching, cfg_eps_max_i and cfg_kinv_i
//   pm_ctrl_irr_cache's (CtrlConfig eps_max_q16 and eps_kinv), cfg_r_fb_i the record radius
//   when R_avg is unknown (CtrlConfig r_fallback, a normal binary16). cfg_tile0_i is the frame
//   index of the first tile after reset (the hash's tile coordinate is cfg_tile0_i + tiles_o),
//   so that a frame's tiles can run in groups, each from reset, on several simulators or chips;
//   it must be even (the tag of tile k is k mod 2).
// - eye_*: Table 7.2 packets, tile after tile (tags alternating, tile k's packets carry tag
//   k mod 2), as pm_ctrl_tile_store takes them; eye_ready_o is low while the packet's slot
//   holds an unfinished tile.
// - req_*: Table 7.4 requests, held until req_ready_i, in scan order.
// - ray_*: Table 7.5 rays, held until ray_ready_i; one per cycle at full rate. ray_o is
//   combinational from the central table's read register (the fp16 products).
// - fg_end_*: the tile's last Table 7.5 ray has left (once per tile, also for a tile without
//   rays), held until fg_end_ready_i. The ray caster forwards it behind that ray's Table 7.3
//   hit as the photon gatherer's tile_end (its hashed queues flush); the tile's send phase
//   ends only once it is taken. fg_end_valid_o depends on registers only.
// - res_*: Table 7.6 results of this tile's requests and rays, any order, any delay (the ray
//   pass waits for the IS/Ravg ones, so they must not be held behind the rays' results; one
//   per hit pixel with caching or importance sampling on);
//   res_ready_o depends on registers only (low while the controller's own init or read
//   command takes the accumulator's port).
// - pix_*: the finished tile's pixels, address order, held until pix_ready_i.
// - tiles_o: tiles finished (the hash's tile index of the tile being worked on).
// - Per hit pixel about N_FG (58 + 2) cycles (one pm_ctrl_fg_dir); the hash of the next ray
//   (9 cycles) overlaps the direction unit's work. With importance sampling, per hit pixel a
//   table load (3 C_J = 96 cycles, overlapping the first ray's hash), and per ray 13 hash
//   steps and a sample of 1 + (c + 1) + 26 cycles before the direction unit takes it; the next
//   ray's hash and sample start when the direction unit takes a ray.
// - With caching, per pixel of the ray pass one cycle without a hit; with one, the lookup
//   (pm_ctrl_irr_cache: 1 cycle against an empty list, else one per record and 10 more, and
//   if any is usable 12 divider cycles, then the links) and 2 cycles per link (head read, link
//   and head written); per tile after the results, the walk: 1 cycle per pixel, 2 more per
//   record with a list and 1 per link (the accumulator takes one OpLink a cycle).
`include "pm_assert.svh"

module pm_controller
  import pm_pkg::*;
  import pm_pg_pkg::sin_q14;
  import pm_pg_pkg::cos_q14;
  import pm_pg_pkg::mul_q14;
  import pm_pg_pkg::clamp_nonneg;
  import pm_pg_pkg::PG_CJ;
  import pm_pg_pkg::PG_CJ_THETA;
  import pm_pg_pkg::PG_CJ_PHI;
(
  input  logic           clk_i,
  input  logic           rst_ni,
  input  logic           cfg_caustic_i,
  input  logic [3:0]     cfg_bins_i,
  input  logic [6:0]     cfg_n_fg_i,
  input  logic [15:0]    cfg_w_ic_i,
  input  logic [63:0]    cfg_seed_i,
  input  logic           cfg_is_i,
  input  logic [11:0]    cfg_floor_i,
  input  logic [33:0]    cfg_kw_i,
  input  logic           cfg_ic_i,
  input  logic [19:0]    cfg_eps_max_i,
  input  logic [32:0]    cfg_kinv_i,
  input  logic [15:0]    cfg_r_fb_i,
  input  logic [31:0]    cfg_tile0_i,
  input  logic           eye_valid_i,
  output logic           eye_ready_o,
  input  rc_eye_result_t eye_i,
  output logic           req_valid_o,
  input  logic           req_ready_i,
  output pg_req_bus_t    req_o,
  output logic           ray_valid_o,
  input  logic           ray_ready_i,
  output ctrl_fg_ray_t   ray_o,
  output logic           fg_end_valid_o,
  input  logic           fg_end_ready_i,
  input  logic           res_valid_i,
  output logic           res_ready_o,
  input  pg_res_bus_t    res_i,
  output logic           pix_valid_o,
  input  logic           pix_ready_i,
  output logic           pix_tag_o,
  output logic [7:0]     pix_pixel_o,
  output rgb16_t         pix_rgb_o,
  output logic [31:0]    tiles_o
);

  typedef enum logic [3:0] {
    PhWait,   // the tile's slot fills
    PhRd,     // request pass: read pixel pix_q
    PhPx,     // request pass: init and requests of pixel pix_q
    PhGenRd,  // ray pass: read pixel pix_q (and its IS/Ravg answer), once every answer is in
    PhGen,    // ray pass: the N_FG rays of pixel pix_q (none without a hit)
    PhStart,  // the last ray leaves the direction unit; then the ray store sends
    PhSend,   // rays out, results in
    PhRead,   // read-out, then release
    PhIc,     // ray pass, caching on: pixel pix_q's lookup, its links into the link store
    PhLink    // the records' lists walked into the accumulator (OpLink), caching on
  } phase_e;

  // An IS/Ravg answer as stored: the record radius and the C_J binary16 cells (Table 7.6 type
  // 2 less tag, type and offset).
  localparam int unsigned IsW = 16 + 16 * PG_CJ;

  localparam logic [2:0] OpInit    = 3'd0;
  localparam logic [2:0] OpCaustic = 3'd1;
  localparam logic [2:0] OpFg      = 3'd2;
  localparam logic [2:0] OpLink    = 3'd3;
  localparam logic [2:0] OpRead    = 3'd4;
  localparam logic [63:0] MixC1 = 64'hbf58_476d_1ce4_e5b9;
  localparam logic [63:0] MixC2 = 64'h94d0_49bb_1331_11eb;
  localparam int unsigned CntW = 15;
  // The link store: a tile with k records has at most k (256 - k) <= 128^2 links (each
  // dependent pixel links to at most every record before it). A link: the dependent pixel
  // [7:0], the RGB binary16 weight [55:8], next [71:56] ({valid, 1'b0, index}).
  localparam int unsigned Links = 16384;
  localparam int unsigned LinkAw = 14;
  localparam int unsigned LinkW = 72;

  phase_e        phase_q, phase_d;
  logic          cur_q, cur_d;
  logic [31:0]   tile_q, tile_d;
  logic [8:0]    pix_q, pix_d;
  logic          init_q, init_d, px_q, px_d;
  logic [6:0]    rays_q, rays_d;
  logic [3:0]    hstep_q, hstep_d;
  logic [63:0]   hz_q, hz_d;
  logic [23:0]   hu_q, hu_d, hv_q, hv_d;
  logic          hdone_q, hdone_d;
  logic [7:0]    fgpix_q, fgpix_d;
  logic [CntW-1:0] ncaus_q, ncaus_d, nrays_q, nrays_d, nrecv_q, nrecv_d;
  logic [31:0]   sr_dir_q, sr_dir_d;
  logic [15:0]   sr_wic_q, sr_wic_d;
  logic [15:0]   fgwic_q, fgwic_d;
  logic [23:0]   hc_q, hc_d;
  logic          loaded_q, loaded_d, smp_q, smp_d;
  logic [8:0]    nhit_q, nhit_d, nisr_q, nisr_d;
  logic          end_q, end_d;
  // Irradiance caching: the lookup's query taken, the head read of the link on offer done,
  // the records with a list, the links stored, the walk's step.
  logic          icq_q, icq_d, lk_q, lk_d;
  logic [255:0]  rl_q, rl_d;
  logic [LinkAw:0] nlinks_q, nlinks_d;
  logic [1:0]    lw_q, lw_d;

  // Children's wires.
  logic           ts_rd_valid, ts_rd_ready, ts_out_valid, ts_out_ready;
  logic [7:0]     ts_rd_pixel;
  logic [1:0]     ts_full, ts_release;
  rc_eye_result_t ts_out;
  logic           rq_px_valid, rq_px_ready;
  logic           fg_in_valid, fg_in_ready, fg_out_valid, fg_out_ready;
  logic [15:0]    fg_theta, fg_phi;
  logic           rs_in_valid, rs_in_ready, rs_start, rs_sending;
  logic           rs_out_valid, rs_out_ready;
  logic [7:0]     rs_out_pixel;
  logic [31:0]    rs_out_dir;
  logic [15:0]    rs_out_w_ic;
  /* verilator lint_off UNUSEDSIGNAL */
  logic [14:0]    rs_count;
  /* verilator lint_on UNUSEDSIGNAL */
  logic           ac_valid, ac_ready;
  logic [2:0]     ac_op;
  logic           ac_tag;
  logic [7:0]     ac_pixel;
  rgb16_t         ac_a, ac_b;

  // Irradiance caching: the lookup, the list heads and the link store.
  logic           ic_q_valid, ic_q_ready, ic_out_valid, ic_out_ready, ic_out_last, ic_out_fg;
  logic [7:0]     ic_out_rec;
  logic [15:0]    ic_out_w, ic_r;
  logic           ic_link, ic_end, icadv;
  logic           hd_req, hd_we;
  logic [7:0]     hd_addr;
  logic [LinkAw-1:0] hd_rdata;
  logic           ls_req, ls_we;
  logic [LinkAw-1:0] ls_addr;
  logic [LinkW-1:0] ls_wdata;
  /* verilator lint_off UNUSEDSIGNAL */
  logic [LinkW-1:0] ls_rdata;  // bit 70 is always 0
  /* verilator lint_on UNUSEDSIGNAL */
  logic           need_is;
  // The send-time W_acc products (also a lookup's link weight).
  rgb16_t         wf, wacc;

  // Importance sampling: the tile's IS/Ravg answers, the combined table, the cell's sample.
  logic           res_is, is_we, is_re, is_in;
  logic [IsW-1:0] is_rdata;
  logic           it_load_valid, it_load_ready, it_smp_valid, it_smp_ready;
  logic           it_res_valid, it_res_ready;
  logic [7:0]     it_cell;
  logic [15:0]    it_w_ic;
  logic [23:0]    fu, fv;

  logic own_valid, hit, advance, gadvance, hash_en, res_fire, last_px, send_done, read_done;
  logic end_fire;
  logic [31:0] tile_idx;
  logic [63:0] ctr_u, ctr_v, ctr_c, mx, mk, fin, prod;

  // SplitMix64's finaliser, its last step.
  function automatic logic [63:0] mix_fin(input logic [63:0] z);
    return z ^ (z >> 31);
  endfunction

  // The binary16 as the golden model's saturating encoder gives it back: +inf and NaN become
  // 65504 (link::fp16_sat).
  function automatic logic [15:0] sat16(input logic [15:0] x);
    if (x[14:10] == 5'h1f && !(x[15] && x[9:0] == '0)) begin
      return 16'h7bff;
    end
    return x;
  endfunction

  // One axis of datapath::fg_origin: x + ((n + 2^13) >> 14), clamped to the code range.
  function automatic logic [15:0] origin_axis(input logic [15:0] p, input logic signed [15:0] d);
    logic signed [17:0] s;
    logic signed [17:0] t;
    t = 18'(d) + 18'sd8192;
    s = $signed({2'b0, p}) + (t >>> 14);
    if (s < 0) begin
      return '0;
    end else if (s > 18'sd65535) begin
      return 16'hffff;
    end
    return s[15:0];
  endfunction

  assign hit       = ts_out.flags.hit;
  assign own_valid = (phase_q == PhPx && !init_q) || (phase_q == PhRead && pix_q != 9'd256)
                     || (phase_q == PhLink && lw_q == 2'd2);
  assign advance   = phase_q == PhPx && init_q && px_q;
  assign gadvance  = phase_q == PhGen && (!hit || rays_q == cfg_n_fg_i);
  assign hash_en   = phase_q == PhGen && hit && rays_q != cfg_n_fg_i && !hdone_q;
  assign res_is    = res_i[2:1] == PG_RES_IS_RAVG;
  // An IS/Ravg request per hit pixel with caching or importance sampling on.
  assign need_is   = cfg_is_i || cfg_ic_i;
  // Every IS/Ravg answer of the tile is in (none is asked for with both off).
  assign is_in     = nisr_q == nhit_q;
  assign last_px   = pix_q == 9'd255;
  assign res_ready_o = ac_ready && !own_valid;
  assign res_fire  = res_valid_i && res_ready_o;
  assign is_we     = res_fire && res_is;
  // The last ray has left once the ray store is empty and no ray waits on the table's output.
  assign fg_end_valid_o = phase_q == PhSend && !rs_sending && !ts_out_valid && !end_q;
  assign end_fire  = fg_end_valid_o && fg_end_ready_i;
  assign send_done = phase_q == PhSend && !rs_sending && !ts_out_valid
                     && nrecv_q == ncaus_q + nrays_q && (end_q || end_fire);
  assign read_done = phase_q == PhRead && pix_q == 9'd256 && ac_ready;

  // The counter of hash24: tile << 32 | ofs << 24 | ray << 8 | dim (dim 0 = Cell, 1 = U,
  // 2 = V).
  assign tile_idx = cfg_tile0_i + tile_q;
  assign ctr_u = {tile_idx, 32'b0} | {32'b0, pix_q[7:0], 24'b0} | {49'b0, rays_q, 8'd1};
  assign ctr_v = {tile_idx, 32'b0} | {32'b0, pix_q[7:0], 24'b0} | {49'b0, rays_q, 8'd2};
  assign ctr_c = {tile_idx, 32'b0} | {32'b0, pix_q[7:0], 24'b0} | {49'b0, rays_q, 8'd0};
  assign fin   = mix_fin(hz_q);

  // One multiplier for both mix64 rounds of the uniforms (steps 0..7, step 8 takes v; with
  // importance sampling step 8 also starts the cell's uniform, steps 8..11, step 12 takes it).
  always_comb begin
    logic [63:0] a;
    a = '0;
    unique case (hstep_q)
      4'd0: a = ctr_u;
      4'd4: a = ctr_v;
      4'd8: a = ctr_c;
      default: a = cfg_seed_i ^ fin;
    endcase
    if (hstep_q[0]) begin
      mx = hz_q ^ (hz_q >> 27);
      mk = MixC2;
    end else begin
      mx = a ^ (a >> 30);
      mk = MixC1;
    end
  end
  assign prod = mx * mk;

  // Sequencing.
  always_comb begin
    phase_d  = phase_q;
    cur_d    = cur_q;
    tile_d   = tile_q;
    pix_d    = pix_q;
    init_d   = init_q;
    px_d     = px_q;
    rays_d   = rays_q;
    hstep_d  = hstep_q;
    hz_d     = hz_q;
    hu_d     = hu_q;
    hv_d     = hv_q;
    hdone_d  = hdone_q;
    fgpix_d  = fgpix_q;
    ncaus_d  = ncaus_q;
    nrays_d  = nrays_q;
    nrecv_d  = nrecv_q;
    sr_dir_d = sr_dir_q;
    sr_wic_d = sr_wic_q;
    fgwic_d  = fgwic_q;
    hc_d     = hc_q;
    loaded_d = loaded_q;
    smp_d    = smp_q;
    end_d    = end_q || end_fire;
    nhit_d   = nhit_q;
    nisr_d   = nisr_q;
    icq_d    = icq_q;
    lk_d     = lk_q;
    rl_d     = rl_q;
    nlinks_d = nlinks_q;
    lw_d     = lw_q;
    if (hash_en) begin
      if (hstep_q == 4'd8 && !cfg_is_i) begin
        hv_d    = fin[63:40];
        hdone_d = 1'b1;
        hstep_d = '0;
      end else if (hstep_q == 4'd12) begin
        hc_d    = fin[63:40];
        hdone_d = 1'b1;
        hstep_d = '0;
      end else begin
        if (hstep_q == 4'd8) begin
          hv_d = fin[63:40];
        end
        hz_d    = prod;
        hstep_d = hstep_q + 4'd1;
        if (hstep_q == 4'd4) begin
          hu_d = fin[63:40];
        end
      end
    end
    if (fg_in_valid && fg_in_ready) begin
      hdone_d = 1'b0;
      smp_d   = 1'b0;
      rays_d  = rays_q + 7'd1;
      fgpix_d = pix_q[7:0];
      fgwic_d = cfg_is_i ? it_w_ic : cfg_w_ic_i;
    end
    if (it_load_valid && it_load_ready) begin
      loaded_d = 1'b1;
    end
    if (it_smp_valid && it_smp_ready) begin
      smp_d = 1'b1;
    end
    if (is_we) begin
      nisr_d = nisr_q + 9'd1;
    end
    if (rs_in_valid && rs_in_ready) begin
      nrays_d = nrays_q + 1'b1;
    end
    if (res_fire && !res_is) begin
      nrecv_d = nrecv_q + 1'b1;
    end
    if (ts_rd_valid && ts_rd_ready && phase_q == PhSend) begin
      sr_dir_d = rs_out_dir;
      sr_wic_d = rs_out_w_ic;
    end
    unique case (phase_q)
      PhWait: begin
        if (ts_full[cur_q]) begin
          phase_d = PhRd;
        end
      end
      PhRd: begin
        if (ts_rd_ready) begin
          phase_d = PhPx;
        end
      end
      PhPx: begin
        if (own_valid && ac_ready) begin
          init_d = 1'b1;
        end
        if (rq_px_valid && rq_px_ready) begin
          px_d = 1'b1;
          if (hit && cfg_caustic_i) begin
            ncaus_d = ncaus_q + 1'b1;
          end
          if (hit && need_is) begin
            nhit_d = nhit_q + 9'd1;
          end
        end
        if (advance) begin
          init_d  = 1'b0;
          px_d    = 1'b0;
          pix_d   = last_px ? 9'd0 : pix_q + 9'd1;
          phase_d = last_px ? PhGenRd : PhRd;
        end
      end
      PhGenRd: begin
        if (ts_rd_valid && ts_rd_ready) begin
          phase_d = cfg_ic_i ? PhIc : PhGen;
        end
      end
      PhIc: begin
        if (ic_q_valid && ic_q_ready) begin
          icq_d = 1'b1;
        end
        // A link: its record's head read first, then the link and the new head written.
        if (ic_link) begin
          lk_d = !lk_q;
          if (lk_q) begin
            rl_d[ic_out_rec] = 1'b1;
            nlinks_d = nlinks_q + 1'b1;
          end
        end
        if (ic_end) begin
          icq_d = 1'b0;
          if (ic_out_fg) begin
            phase_d = PhGen;
          end
        end
        if (icadv) begin
          pix_d   = pix_q + 9'd1;
          phase_d = last_px ? PhStart : PhGenRd;
        end
      end
      PhGen: begin
        if (gadvance) begin
          rays_d   = '0;
          loaded_d = 1'b0;
          pix_d   = pix_q + 9'd1;
          phase_d = last_px ? PhStart : PhGenRd;
        end
      end
      PhStart: begin
        if (fg_in_ready) begin
          phase_d = PhSend;
        end
      end
      PhSend: begin
        if (send_done) begin
          phase_d = cfg_ic_i ? PhLink : PhRead;
          pix_d   = '0;
          end_d   = 1'b0;
        end
      end
      PhLink: begin
        // Record by record (pix_q): its head, then its links one per cycle into OpLink.
        unique case (lw_q)
          2'd0: begin
            if (pix_q == 9'd256) begin
              phase_d = PhRead;
              pix_d   = '0;
            end else if (rl_q[pix_q[7:0]]) begin
              lw_d = 2'd1;
            end else begin
              pix_d = pix_q + 9'd1;
            end
          end
          2'd1: lw_d = 2'd2;
          default: begin
            if (own_valid && ac_ready && !ls_rdata[71]) begin
              lw_d  = 2'd0;
              pix_d = pix_q + 9'd1;
            end
          end
        endcase
      end
      default: begin  // PhRead
        if (own_valid && ac_ready) begin
          pix_d = pix_q + 9'd1;
        end
        if (read_done) begin
          phase_d = PhWait;
          pix_d   = '0;
          cur_d   = !cur_q;
          tile_d  = tile_q + 32'd1;
          ncaus_d = '0;
          nrays_d = '0;
          nrecv_d = '0;
          nhit_d  = '0;
          nisr_d  = '0;
          rl_d    = '0;
          nlinks_d = '0;
        end
      end
    endcase
  end

  // The central table and its one read port: the scan's pixel, or the sent ray's pixel.
  assign ts_rd_valid  = phase_q == PhRd || (phase_q == PhGenRd && is_in)
                        || (phase_q == PhSend && rs_out_valid);
  assign ts_rd_pixel  = phase_q == PhSend ? rs_out_pixel : pix_q[7:0];
  assign ts_out_ready = (phase_q == PhSend && ray_ready_i) || advance || gadvance || icadv;
  assign ts_release   = read_done ? (cur_q ? 2'b10 : 2'b01) : 2'b00;

  pm_ctrl_tile_store u_tile_store (
    .clk_i,
    .rst_ni,
    .cfg_pixels_i({9'd256, 9'd256}),
    .eye_valid_i,
    .eye_ready_o,
    .eye_i,
    .full_o      (ts_full),
    .release_i   (ts_release),
    .rd_valid_i  (ts_rd_valid),
    .rd_ready_o  (ts_rd_ready),
    .rd_tag_i    (cur_q),
    .rd_pixel_i  (ts_rd_pixel),
    .out_valid_o (ts_out_valid),
    .out_ready_i (ts_out_ready),
    .out_o       (ts_out)
  );

  assign rq_px_valid = phase_q == PhPx && init_q && !px_q;

  pm_ctrl_req_issue u_req_issue (
    .clk_i,
    .rst_ni,
    .cfg_caustic_i,
    .cfg_is_i     (need_is),
    .px_valid_i   (rq_px_valid),
    .px_ready_o   (rq_px_ready),
    .px_i         (ts_out),
    .req_valid_o,
    .req_ready_i,
    .req_o
  );

  // The tile's IS/Ravg answers by pixel, written as they come, read with the pixel in the
  // ray pass.
  assign is_re = phase_q == PhGenRd && is_in && ts_rd_ready;

  pm_sram_1r1w #(
    .Width(IsW),
    .Depth(256)
  ) u_is_store (
    .clk_i,
    .rst_ni,
    .we_i   (is_we),
    .waddr_i(res_i[10:3]),
    .wdata_i(res_i[PG_RES_IS_RAVG_W-1:11]),
    .re_i   (is_re),
    .raddr_i(pix_q[7:0]),
    .rdata_o(is_rdata)
  );

  // The pixel's combined table, loaded once its word is read; one sample per ray from the
  // cell's uniform.
  assign it_load_valid = phase_q == PhGen && cfg_is_i && hit && !loaded_q;
  assign it_smp_valid  = phase_q == PhGen && cfg_is_i && loaded_q && hdone_q && !smp_q;
  assign it_res_ready  = fg_in_ready && hdone_q;

  pm_ctrl_is_table u_is_table (
    .clk_i,
    .rst_ni,
    .cfg_floor_i,
    .load_valid_i(it_load_valid),
    .load_ready_o(it_load_ready),
    .cells_i     (is_rdata[IsW-1:16]),
    .cfg_kw_i,
    .smp_valid_i (it_smp_valid),
    .smp_ready_o (it_smp_ready),
    .u_i         (hc_q),
    .res_valid_o (it_res_valid),
    .res_ready_i (it_res_ready),
    .cell_o      (it_cell),
    .w_ic_o      (it_w_ic)
  );

  // datapath::cell_uv: the sample's coordinates within the picked cell.
  always_comb begin
    logic [7:0] row, col;
    row = it_cell / 8'(PG_CJ_PHI);
    col = it_cell % 8'(PG_CJ_PHI);
    fu  = hu_q;
    fv  = hv_q;
    if (cfg_is_i) begin
      fu = 24'(({row, hu_q}) / 32'(PG_CJ_THETA));
      fv = 24'(({col, hv_q}) / 32'(PG_CJ_PHI));
    end
  end

  assign fg_in_valid  = hdone_q && (!cfg_is_i || it_res_valid);
  assign fg_out_ready = rs_in_ready;

  pm_ctrl_fg_dir u_fg_dir (
    .clk_i,
    .rst_ni,
    .in_valid_i (fg_in_valid),
    .in_ready_o (fg_in_ready),
    .n_theta_i  (ts_out.n.theta),
    .n_phi_i    (ts_out.n.phi),
    .u_i        (fu),
    .v_i        (fv),
    .out_valid_o(fg_out_valid),
    .out_ready_i(fg_out_ready),
    .theta_o    (fg_theta),
    .phi_o      (fg_phi)
  );

  assign rs_in_valid  = fg_out_valid;
  assign rs_start     = phase_q == PhStart && fg_in_ready;
  assign rs_out_ready = phase_q == PhSend && ts_rd_ready;

  pm_ctrl_ray_store u_ray_store (
    .clk_i,
    .rst_ni,
    .cfg_bins_i,
    .in_valid_i (rs_in_valid),
    .in_ready_o (rs_in_ready),
    .in_pixel_i (fgpix_q),
    .in_dir_i   ({fg_phi, fg_theta}),
    .in_w_ic_i  (fgwic_q),
    .start_i    (rs_start),
    .sending_o  (rs_sending),
    .count_o    (rs_count),
    .out_valid_o(rs_out_valid),
    .out_ready_i(rs_out_ready),
    .out_pixel_o(rs_out_pixel),
    .out_dir_o  (rs_out_dir),
    .out_w_ic_o (rs_out_w_ic)
  );

  // Irradiance caching (datapath::ic_lookup in arrival order, tile.rs step 3): the hit pixel's
  // query (its radius from the IS/Ravg answer, the fallback when not a positive normal
  // binary16); a link is taken in two cycles (its record's head read, then the link written
  // at nlinks_q with next = the old head and the head set to it); the end marker says
  // whether the pixel final-gathers (PhGen) or not (the next pixel).
  assign ic_r = (!is_rdata[15] && is_rdata[14:10] != '0 && is_rdata[14:10] != 5'h1f)
                ? is_rdata[15:0] : cfg_r_fb_i;
  assign ic_q_valid   = phase_q == PhIc && hit && !icq_q;
  assign ic_link      = phase_q == PhIc && ic_out_valid && !ic_out_last;
  assign ic_end       = phase_q == PhIc && ic_out_valid && ic_out_last;
  assign ic_out_ready = ic_end || (ic_link && lk_q);
  assign icadv        = phase_q == PhIc && (!hit || (ic_end && !ic_out_fg));

  pm_ctrl_irr_cache u_irr_cache (
    .clk_i,
    .rst_ni,
    .cfg_enable_i (cfg_ic_i),
    .cfg_eps_max_i,
    .cfg_kinv_i,
    .clear_i      (phase_q == PhWait),
    .q_valid_i    (ic_q_valid),
    .q_ready_o    (ic_q_ready),
    .q_pixel_i    (pix_q[7:0]),
    .q_x_i        (ts_out.x),
    .q_n_i        (ts_out.n),
    .q_r_i        (ic_r),
    .out_valid_o  (ic_out_valid),
    .out_ready_i  (ic_out_ready),
    .out_last_o   (ic_out_last),
    .out_fg_o     (ic_out_fg),
    .out_rec_o    (ic_out_rec),
    .out_w_o      (ic_out_w)
  );

  // The records' list heads (pm_sram_1rw, 256 x 14; rl_q says which records have one this
  // tile): read and written by the links as they come, read by the walk.
  always_comb begin
    hd_req  = 1'b0;
    hd_we   = 1'b0;
    hd_addr = ic_out_rec;
    if (ic_link) begin
      hd_req = 1'b1;
      hd_we  = lk_q;
    end else if (phase_q == PhLink) begin
      hd_addr = pix_q[7:0];
      hd_req  = lw_q == 2'd0 && pix_q != 9'd256 && rl_q[pix_q[7:0]];
    end
  end

  pm_sram_1rw #(
    .Width(LinkAw),
    .Depth(256)
  ) u_heads (
    .clk_i,
    .rst_ni,
    .req_i  (hd_req),
    .we_i   (hd_we),
    .addr_i (hd_addr),
    .wdata_i(nlinks_q[LinkAw-1:0]),
    .rdata_o(hd_rdata)
  );

  // The link store (pm_sram_1rw, Links x 72): written in the lookups' order, read by the
  // walk (the head, then each next while the accumulator takes the links).
  always_comb begin
    ls_req   = 1'b0;
    ls_we    = 1'b0;
    ls_addr  = nlinks_q[LinkAw-1:0];
    ls_wdata = {rl_q[ic_out_rec], 1'b0, rl_q[ic_out_rec] ? hd_rdata : '0, wacc, pix_q[7:0]};
    if (ic_link && lk_q) begin
      ls_req = 1'b1;
      ls_we  = 1'b1;
    end else if (phase_q == PhLink && lw_q == 2'd1) begin
      ls_req  = 1'b1;
      ls_addr = hd_rdata;
    end else if (phase_q == PhLink && lw_q == 2'd2 && ac_ready && ls_rdata[71]) begin
      ls_req  = 1'b1;
      ls_addr = ls_rdata[56 +: LinkAw];
    end
  end

  pm_sram_1rw #(
    .Width(LinkW),
    .Depth(Links)
  ) u_links (
    .clk_i,
    .rst_ni,
    .req_i  (ls_req),
    .we_i   (ls_we),
    .addr_i (ls_addr),
    .wdata_i(ls_wdata),
    .rdata_o(ls_rdata)
  );

  // The accumulator's command port: the controller's own init and read commands first, then
  // the results.
  always_comb begin
    ac_valid = own_valid || (res_valid_i && !res_is);
    ac_op    = OpInit;
    ac_tag   = cur_q;
    ac_pixel = pix_q[7:0];
    ac_a     = ts_out.l_direct;
    ac_b     = '0;
    if (phase_q == PhRead) begin
      ac_op = OpRead;
      ac_a  = '0;
    end else if (phase_q == PhLink) begin
      ac_op    = OpLink;
      ac_pixel = ls_rdata[7:0];
      ac_a     = ls_rdata[55:8];
    end else if (!own_valid) begin
      ac_op    = (res_i[2:1] == PG_RES_FG) ? OpFg : OpCaustic;
      ac_tag   = res_i[0];
      ac_pixel = res_i[10:3];
      ac_a     = res_i[58:11];
      ac_b     = (res_i[2:1] == PG_RES_FG) ? rgb16_t'(res_i[106:59]) : '0;
    end
  end

  pm_ctrl_accum u_accum (
    .clk_i,
    .rst_ni,
    .cmd_valid_i(ac_valid),
    .cmd_ready_o(ac_ready),
    .cmd_op_i   (ac_op),
    .cmd_tag_i  (ac_tag),
    .cmd_pixel_i(ac_pixel),
    .cmd_rec_i  (pix_q[7:0]),
    .cmd_a_i    (ac_a),
    .cmd_b_i    (ac_b),
    .out_valid_o(pix_valid_o),
    .out_ready_i(pix_ready_i),
    .out_tag_o  (pix_tag_o),
    .out_pixel_o(pix_pixel_o),
    .out_rgb_o  (pix_rgb_o)
  );

  // Table 7.5 assembly at send time from the central table's word of the ray's pixel.
  logic signed [15:0] st, ct, sp, cp;
  assign st = sin_q14({1'b0, ts_out.n.theta[15:4]});
  assign ct = cos_q14({1'b0, ts_out.n.theta[15:4]});
  assign sp = sin_q14(ts_out.n.phi[15:3]);
  assign cp = cos_q14(ts_out.n.phi[15:3]);

  for (genvar c = 0; c < 3; c++) begin : g_wacc
    logic [15:0] p0, p1;
    pm_fp16_mul u_wf (
      .a_i   (sat16(ts_out.w_acc[c*16 +: 16])),
      .b_i   (ts_out.f_p.f_d[c*16 +: 16]),
      .prod_o(p0)
    );
    assign wf[c*16 +: 16] = clamp_nonneg(p0);
    // At send time the ray's W_IC; in a lookup the link's weight (rgb_scale(wf, w)).
    pm_fp16_mul u_w (
      .a_i   (wf[c*16 +: 16]),
      .b_i   (phase_q == PhIc ? ic_out_w : sr_wic_q),
      .prod_o(p1)
    );
    assign wacc[c*16 +: 16] = clamp_nonneg(p1);
  end

  always_comb begin
    ray_o         = '0;
    ray_o.tag     = ts_out.tag;
    ray_o.xo_yo   = ts_out.xo_yo;
    ray_o.x.x     = origin_axis(ts_out.x.x, mul_q14(st, cp));
    ray_o.x.y     = origin_axis(ts_out.x.y, mul_q14(st, sp));
    ray_o.x.z     = origin_axis(ts_out.x.z, ct);
    ray_o.omega_i = sr_dir_q;
    ray_o.w_acc   = wacc;
    ray_o.w_ic    = sr_wic_q;
  end
  assign ray_valid_o = phase_q == PhSend && ts_out_valid;
  assign tiles_o     = tile_q;

  always_ff @(posedge clk_i or negedge rst_ni) begin
    if (!rst_ni) begin
      phase_q  <= PhWait;
      cur_q    <= 1'b0;
      tile_q   <= '0;
      pix_q    <= '0;
      init_q   <= 1'b0;
      px_q     <= 1'b0;
      rays_q   <= '0;
      hstep_q  <= '0;
      hz_q     <= '0;
      hu_q     <= '0;
      rl_q     <= '0;
      hdone_q  <= 1'b0;
      fgpix_q  <= '0;
      ncaus_q  <= '0;
      nrays_q  <= '0;
      nrecv_q  <= '0;
      sr_dir_q <= '0;
      sr_wic_q <= '0;
      fgwic_q  <= '0;
      hc_q     <= '0;
      loaded_q <= 1'b0;
      smp_q    <= 1'b0;
      nhit_q   <= '0;
      nisr_q   <= '0;
      end_q    <= 1'b0;
      icq_q    <= 1'b0;
      lk_q     <= 1'b0;
      rl_q     <= '0;
      nlinks_q <= '0;
      lw_q     <= '0;
    end else begin
      phase_q  <= phase_d;
      cur_q    <= cur_d;
      tile_q   <= tile_d;
      pix_q    <= pix_d;
      init_q   <= init_d;
      px_q     <= px_d;
      rays_q   <= rays_d;
      hstep_q  <= hstep_d;
      hz_q     <= hz_d;
      hu_q     <= hu_d;
      hv_q     <= hv_d;
      hdone_q  <= hdone_d;
      fgpix_q  <= fgpix_d;
      ncaus_q  <= ncaus_d;
      nrays_q  <= nrays_d;
      nrecv_q  <= nrecv_d;
      sr_dir_q <= sr_dir_d;
      sr_wic_q <= sr_wic_d;
      fgwic_q  <= fgwic_d;
      hc_q     <= hc_d;
      loaded_q <= loaded_d;
      smp_q    <= smp_d;
      nhit_q   <= nhit_d;
      nisr_q   <= nisr_d;
      end_q    <= end_d;
      icq_q    <= icq_d;
      lk_q     <= lk_d;
      rl_q     <= rl_d;
      nlinks_q <= nlinks_d;
      lw_q     <= lw_d;
    end
  end

  `ASSUME(m_n_fg_range, cfg_n_fg_i != '0 && cfg_n_fg_i <= 7'd64)
  `ASSUME(m_res_stable, res_valid_i && !res_ready_o |=> res_valid_i && $stable(res_i))
  // IS/Ravg results only with importance sampling, one per hit pixel; results are of the tile
  // being worked on.
  `ASSUME(m_res_type, res_valid_i && res_is |-> need_is)
  `ASSUME(m_res_is_expected, is_we |-> nisr_q < nhit_q)
  `ASSUME(m_res_tag, res_valid_i |-> res_i[0] == cur_q)
  `ASSUME(m_res_expected, res_fire && !res_is |-> nrecv_q < ncaus_q + nrays_q)
  // A sample is only offered with the pixel's table loaded and the cell's uniform ready.
  `ASSERT(a_smp_loaded, it_smp_valid |-> loaded_q && hdone_q)
  `ASSERT(a_is_answers_in, phase_q == PhGen || phase_q == PhIc |-> is_in)
  // Irradiance caching: a lookup only with caching on, a link always finds room (at most
  // 128^2 a tile), a record's list only for a record of this tile, the walk only once every
  // result is in, and the lookups' handshakes held.
  `ASSERT(a_ic_on, phase_q == PhIc || phase_q == PhLink |-> cfg_ic_i)
  `ASSERT(a_link_room, ic_link && lk_q |-> nlinks_q < (LinkAw+1)'(Links))
  `ASSERT(a_links_range, nlinks_q <= (LinkAw+1)'(Links))
  `ASSERT(a_ic_query_stable, ic_q_valid && !ic_q_ready |=> ic_q_valid && $stable(pix_q)
    && $stable(ic_r))
  `ASSERT(a_ic_link_held, ic_link && !lk_q |=> ic_link && lk_q && $stable(ic_out_rec)
    && $stable(ic_out_w))
  `ASSERT(a_walk_after_results, phase_q == PhLink |-> nrecv_q == ncaus_q + nrays_q)
  `ASSERT(a_walk_head, phase_q == PhLink && lw_q != 2'd0 |-> rl_q[pix_q[7:0]])
  `ASSERT(a_end_once, end_fire |=> !fg_end_valid_o)
  `ASSERT(a_ray_stable, ray_valid_o && !ray_ready_i |=> ray_valid_o && $stable(ray_o))
  `ASSERT(a_pix_stable, pix_valid_o && !pix_ready_i |=> pix_valid_o && $stable(pix_rgb_o)
    && $stable(pix_pixel_o) && $stable(pix_tag_o))
  `ASSERT(a_req_stable, req_valid_o && !req_ready_i |=> req_valid_o && $stable(req_o))
  // The hash is only stepped while the pixel's packet is on the central table's output.
  `ASSERT(a_hash_pixel, hash_en |-> ts_out_valid)
  `ASSERT(a_fg_pixel, fg_in_valid |-> phase_q == PhGen && ts_out_valid)
  `ASSERT(a_rays_range, rays_q <= cfg_n_fg_i)
  `ASSERT(a_ray_store_room, rs_in_valid |-> rs_in_ready)
  `ASSERT_KNOWN(a_known_ray_valid, ray_valid_o)

endmodule : pm_controller
