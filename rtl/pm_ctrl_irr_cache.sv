// The controller's irradiance cache (seed section 7.3.3: "the octree data structure can
// therefore be replaced by a simple unordered list"; chapter 5's records): the tile's record
// list in SRAM (pm_sram_1r1w, 256 x 120) and the lookup of one pixel against it in arrival
// order, the error evaluation pipelined one record per cycle.
// Bit-exact to pm_model::controller::datapath::ic_lookup (docs/controller.md, "Hardware
// datapath"); cycle model model/src/hw/ctrl_irr_cache.rs; stimulus
// testbench/src/stim/ctrl_irr_cache.rs; test testbench/tests/ctrl_irr_cache.rs.
//
// Timing contract:
// - A query (q_valid_i && q_ready_o, in StIdle) carries the pixel's offset, position code,
//   normal code and record radius (binary16, fallback applied); its inputs are read only at
//   the handshake. Its normal is turned into Q1.14 from the sine ROM there.
// - With cfg_enable_i low every pixel is an end marker (out_fg_o = 1) the cycle after its
//   handshake, and nothing is stored. With it high and an empty list, the same, and the pixel
//   becomes the list's first record.
// - Otherwise pass 1 (StSum) reads one record per cycle (count cycles) into the error
//   pipeline: S1 the squared distance, the normals' dot product and the radius reciprocal
//   RINV; S2-S4 the two restoring square roots (7, 6 and 6 of their 19 steps); S5 the
//   distance times RINV; S6 the rounded shift by the radius exponent, the sum with the normal
//   term, both saturated: eps = |x - x_j| / R_j + sqrt(1 - n.n_j) in Q16.16; S7 eps < eps_max
//   and the weight. A usable record's weight is added to the total and (pixel, weight) is
//   written into the link buffer (pm_sram_1r1w, 256 x 25). StDrain waits for the pipeline to
//   empty (9 cycles after the last read).
// - Total 0: the pixel becomes a record (written at index count) and one end marker leaves
//   with out_fg_o = 1. Otherwise StDiv: inv = floor(2^40 / total), long division four
//   quotient bits per cycle (11 cycles); then pass 2 emits one link per usable record (out_rec_o
//   = the record's pixel, out_w_o = its normalised binary16 weight) in list order, read from
//   the link buffer: the first the cycle after the divider, each next the cycle after the
//   previous one is taken (the buffer is read one entry ahead); each is held until
//   out_ready_i; then the end marker with out_fg_o = 0.
// - clear_i (in StIdle) empties the list for a new tile. The list holds 256 records (a tile's
//   pixels); a record beyond that is not stored (the pixel still final-gathers).
// - out_* depend on registers only; q_ready_o is high in StIdle only.
`include "pm_assert.svh"

module pm_ctrl_irr_cache
  import pm_pg_pkg::*;
  import pm_ctrl_pkg::*;
(
  input  logic        clk_i,
  input  logic        rst_ni,
  input  logic        cfg_enable_i,
  input  logic [19:0] cfg_eps_max_i,
  input  logic [32:0] cfg_kinv_i,
  input  logic        clear_i,
  input  logic        q_valid_i,
  output logic        q_ready_o,
  input  logic [7:0]  q_pixel_i,
  input  logic [47:0] q_x_i,
  /* verilator lint_off UNUSEDSIGNAL */
  input  logic [31:0] q_n_i,  // the ROM angles use theta[15:4] and phi[15:3]
  /* verilator lint_on UNUSEDSIGNAL */
  input  logic [15:0] q_r_i,
  output logic        out_valid_o,
  input  logic        out_ready_i,
  output logic        out_last_o,
  output logic        out_fg_o,
  output logic [7:0]  out_rec_o,
  output logic [15:0] out_w_o
);

  typedef enum logic [2:0] {
    StIdle,
    StSum,
    StDrain,
    StDiv,
    StLinkEv,
    StLink,
    StEnd
  } state_e;

  localparam int unsigned Records = 256;
  localparam int unsigned SlotW   = 120;
  localparam int unsigned LinkW   = 25;
  // Divider cycles: 44 dividend bits (2^40 in bits 43..0), four per cycle.
  localparam int unsigned DivCycles = 11;

  // A record: pixel, radius, Q1.14 normal, position code.
  typedef struct packed {
    logic [7:0]         pixel;
    logic [15:0]        r;
    logic signed [15:0] n2;
    logic signed [15:0] n1;
    logic signed [15:0] n0;
    logic [47:0]        x;
  } slot_t;

  // A usable record of pass 1: its pixel and Q16.16 weight.
  typedef struct packed {
    logic [7:0]  pixel;
    logic [16:0] w;
  } link_t;

  // One restoring square-root step's state.
  typedef struct packed {
    logic [37:0] rem;
    logic [37:0] root;
  } sq_t;

  // Pipeline stage registers (v: the stage holds a record).
  typedef struct packed {
    logic        v;
    logic [33:0] dd;    // squared distance, < 2^34
    logic [19:0] om;    // max(16384 - n.n_j, 0), Q1.14
    logic [15:0] rinv;  // RINV of the radius significand
    logic [4:0]  ex;    // the radius's biased exponent
    logic [7:0]  pixel;
  } s1_t;

  typedef struct packed {
    logic        v;
    sq_t         xs;    // square root of dd 2^4 (the distance in quarter steps)
    sq_t         ns;    // square root of om 2^18 (the normal term)
    logic [15:0] rinv;
    logic [4:0]  ex;
    logic [7:0]  pixel;
  } ssq_t;

  typedef struct packed {
    logic        v;
    logic [35:0] prod;  // distance times RINV
    logic [18:0] b;     // the normal term, Q16.16
    logic [4:0]  ex;
    logic [7:0]  pixel;
  } s5_t;

  typedef struct packed {
    logic        v;
    logic [19:0] e;
    logic [7:0]  pixel;
  } s6_t;

  typedef struct packed {
    logic        v;
    logic        usable;
    logic [16:0] w;
    logic [7:0]  pixel;
  } s7_t;

  state_e state_q, state_d;
  slot_t  rdata, wdata;
  logic   we, re;
  logic [7:0] raddr;
  link_t  lb_rdata, lb_wdata;
  logic   lb_we;
  logic [7:0] lb_raddr;
  logic [8:0] count_q, count_d;
  logic [8:0] idx_q, idx_d;
  logic [8:0] lcount_q, lcount_d;
  logic [8:0] lidx_q, lidx_d;
  logic       rv_q;
  s1_t    s1_q, s1_d;
  ssq_t   s2_q, s2_d, s3_q, s3_d, s4_q, s4_d;
  s5_t    s5_q, s5_d;
  s6_t    s6_q, s6_d;
  s7_t    s7_q, s7_d;
  slot_t  qry_q, qry_d;
  logic [25:0] total_q, total_d;
  logic [25:0] rem_q, rem_d;
  logic [43:0] quo_q, quo_d;
  logic [3:0]  dc_q, dc_d;
  logic [40:0] inv_q, inv_d;
  logic        last_q, last_d, fg_q, fg_d;
  logic [7:0]  rec_q, rec_d;
  logic [15:0] w_q, w_d;
  logic        busy;

  assign q_ready_o   = (state_q == StIdle);
  assign out_valid_o = (state_q == StLink) || (state_q == StEnd);
  assign out_last_o  = last_q;
  assign out_fg_o    = fg_q;
  assign out_rec_o   = rec_q;
  assign out_w_o     = w_q;

  // Restoring square-root steps first .. first + n - 1 of 19 on a 38-bit value
  // (datapath::isqrt; step i tests bit 2^(36 - 2 i)).
  function automatic sq_t sq_steps(input sq_t s, input int first, input int n);
    sq_t t;
    logic [37:0] b;
    t = s;
    for (int i = 0; i < 19; i++) begin
      if (i >= first && i < first + n) begin
        b = 38'd1 << (36 - 2 * i);
        if (t.rem >= t.root + b) begin
          t.rem  = t.rem - (t.root + b);
          t.root = (t.root >> 1) + b;
        end else begin
          t.root = t.root >> 1;
        end
      end
    end
    return t;
  endfunction

  // The weight of a usable record, Q16.16 (datapath::ic_weight_q16).
  function automatic logic [16:0] ic_weight(input logic [19:0] e, input logic [32:0] kinv);
    logic [53:0] t;
    t = (54'(e) * 54'(kinv) + 54'd32768) >> 16;
    return (t >= 54'd65536) ? 17'd0 : 17'd65536 - 17'(t);
  endfunction

  // A link's normalised binary16 weight (datapath::link_weight).
  function automatic logic [15:0] link_w(input logic [16:0] w, input logic [40:0] inv);
    logic [63:0] lw;
    lw = (64'(w) * 64'(inv) + 64'd8388608) >> 24;
    return fix_to_fp16(lw, 16);
  endfunction

  // The error pipeline (pass 1), one record per cycle; no stall.
  always_comb begin
    logic signed [16:0] d0, d1, d2;
    logic signed [31:0] dot;
    /* verilator lint_off UNUSEDSIGNAL */
    logic [31:0] om;  // <= 2^15 + a rounding step
    /* verilator lint_on UNUSEDSIGNAL */
    logic [5:0]  sh;
    logic [35:0] a;
    logic [20:0] sum;
    d0 = $signed({1'b0, qry_q.x[15:0]}) - $signed({1'b0, rdata.x[15:0]});
    d1 = $signed({1'b0, qry_q.x[31:16]}) - $signed({1'b0, rdata.x[31:16]});
    d2 = $signed({1'b0, qry_q.x[47:32]}) - $signed({1'b0, rdata.x[47:32]});
    dot = dot_q14(qry_q.n0, qry_q.n1, qry_q.n2, rdata.n0, rdata.n1, rdata.n2);
    om  = (dot >= 32'sd16384) ? '0 : 32'(32'sd16384 - dot);
    s1_d.v     = rv_q;
    s1_d.dd    = 34'(36'(d0 * d0) + 36'(d1 * d1) + 36'(d2 * d2));
    s1_d.om    = om[19:0];
    s1_d.rinv  = RINV[rdata.r[9:0]];
    s1_d.ex    = rdata.r[14:10];
    s1_d.pixel = rdata.pixel;

    s2_d.v       = s1_q.v;
    s2_d.xs      = sq_steps('{rem: {s1_q.dd, 4'b0}, root: '0}, 0, 7);
    s2_d.ns      = sq_steps('{rem: {s1_q.om, 18'b0}, root: '0}, 0, 7);
    s2_d.rinv    = s1_q.rinv;
    s2_d.ex      = s1_q.ex;
    s2_d.pixel   = s1_q.pixel;

    s3_d         = s2_q;
    s3_d.xs      = sq_steps(s2_q.xs, 7, 6);
    s3_d.ns      = sq_steps(s2_q.ns, 7, 6);

    s4_d         = s3_q;
    s4_d.xs      = sq_steps(s3_q.xs, 13, 6);
    s4_d.ns      = sq_steps(s3_q.ns, 13, 6);

    s5_d.v     = s4_q.v;
    s5_d.prod  = 36'(s4_q.xs.root[18:0]) * 36'(s4_q.rinv);
    s5_d.b     = s4_q.ns.root[18:0];
    s5_d.ex    = s4_q.ex;
    s5_d.pixel = s4_q.pixel;

    sh  = 6'(s5_q.ex) + 6'd2;  // 17 + (ex - 15)
    a   = (s5_q.prod + (36'd1 << (sh - 6'd1))) >> sh;
    sum = ((a > 36'(EPS_CAP)) ? 21'(EPS_CAP) : a[20:0]) + 21'(s5_q.b);
    s6_d.v     = s5_q.v;
    s6_d.e     = (sum > 21'(EPS_CAP)) ? 20'(EPS_CAP) : sum[19:0];
    s6_d.pixel = s5_q.pixel;

    s7_d.v      = s6_q.v;
    s7_d.usable = s6_q.e < cfg_eps_max_i;
    s7_d.w      = ic_weight(s6_q.e, cfg_kinv_i);
    s7_d.pixel  = s6_q.pixel;
  end

  assign busy = rv_q || s1_q.v || s2_q.v || s3_q.v || s4_q.v || s5_q.v || s6_q.v || s7_q.v;

  always_comb begin
    logic signed [15:0] st, ct, sp, cp;
    logic [25:0] r;
    logic [43:0] q;
    state_d  = state_q;
    count_d  = count_q;
    idx_d    = idx_q;
    lcount_d = lcount_q;
    lidx_d   = lidx_q;
    qry_d    = qry_q;
    total_d  = total_q;
    rem_d    = rem_q;
    quo_d    = quo_q;
    dc_d     = dc_q;
    inv_d    = inv_q;
    last_d   = last_q;
    fg_d     = fg_q;
    rec_d    = rec_q;
    w_d      = w_q;
    we       = 1'b0;
    wdata    = qry_q;
    re       = 1'b0;
    raddr    = idx_q[7:0];
    lb_raddr = lidx_q[7:0];
    lb_we    = 1'b0;
    lb_wdata = '{pixel: s7_q.pixel, w: s7_q.w};
    st = '0; ct = '0; sp = '0; cp = '0;
    r = '0; q = '0;
    // Pass 1's tail: a usable record's weight into the total and the link buffer.
    if (s7_q.v && s7_q.usable) begin
      total_d  = total_q + 26'(s7_q.w);
      lb_we    = 1'b1;
      lcount_d = lcount_q + 9'd1;
    end
    unique case (state_q)
      StIdle: begin
        if (clear_i) begin
          count_d = '0;
        end else if (q_valid_i) begin
          st = sin_q14({1'b0, q_n_i[15:4]});
          ct = cos_q14({1'b0, q_n_i[15:4]});
          sp = sin_q14(q_n_i[31:19]);
          cp = cos_q14(q_n_i[31:19]);
          qry_d.pixel = q_pixel_i;
          qry_d.r     = q_r_i;
          qry_d.x     = q_x_i;
          qry_d.n0    = mul_q14(st, cp);
          qry_d.n1    = mul_q14(st, sp);
          qry_d.n2    = ct;
          total_d  = '0;
          lcount_d = '0;
          idx_d    = '0;
          fg_d     = 1'b1;
          last_d   = 1'b1;
          if (cfg_enable_i && count_q != '0) begin
            state_d = StSum;
          end else begin
            state_d = StEnd;
            if (cfg_enable_i && count_q != 9'(Records)) begin
              we      = 1'b1;
              wdata   = qry_d;
              count_d = count_q + 9'd1;
            end
          end
        end
      end
      StSum: begin
        re    = 1'b1;
        idx_d = idx_q + 9'd1;
        if (idx_d == count_q) begin
          state_d = StDrain;
        end
      end
      StDrain: begin
        if (!busy) begin
          if (total_q == '0) begin
            if (count_q != 9'(Records)) begin
              we      = 1'b1;
              count_d = count_q + 9'd1;
            end
            fg_d    = 1'b1;
            last_d  = 1'b1;
            state_d = StEnd;
          end else begin
            rem_d   = '0;
            quo_d   = '0;
            dc_d    = '0;
            state_d = StDiv;
          end
        end
      end
      StDiv: begin
        // floor(2^40 / total): dividend bits 43 - 4 dc .. 40 - 4 dc (only bit 40 is one).
        r = rem_q;
        q = quo_q;
        for (int k = 0; k < 4; k++) begin
          r = {r[24:0], dc_q == '0 && k == 3};
          q = {q[42:0], r >= total_q};
          if (r >= total_q) begin
            r = r - total_q;
          end
        end
        rem_d = r;
        quo_d = q;
        dc_d  = dc_q + 4'd1;
        lidx_d   = '0;
        lb_raddr = '0;
        if (dc_q == 4'(DivCycles - 1)) begin
          inv_d   = q[40:0];
          state_d = StLinkEv;
        end
      end
      StLinkEv: begin
        rec_d   = lb_rdata.pixel;
        w_d     = link_w(lb_rdata.w, inv_q);
        last_d  = 1'b0;
        state_d = StLink;
        lb_raddr = 8'(lidx_q + 9'd1);
      end
      StLink: begin
        if (out_ready_i) begin
          if (lidx_q + 9'd1 == lcount_q) begin
            fg_d    = 1'b0;
            last_d  = 1'b1;
            state_d = StEnd;
          end else begin
            rec_d  = lb_rdata.pixel;
            w_d    = link_w(lb_rdata.w, inv_q);
            lidx_d = lidx_q + 9'd1;
          end
        end
        lb_raddr = 8'(lidx_d + 9'd1);
      end
      StEnd: begin
        if (out_ready_i) begin
          state_d = StIdle;
        end
      end
      default: state_d = StIdle;
    endcase
  end

  // The record list: read in pass 1, written by a new record.
  pm_sram_1r1w #(
    .Width(SlotW),
    .Depth(Records)
  ) u_records (
    .clk_i,
    .rst_ni,
    .we_i   (we),
    .waddr_i(count_q[7:0]),
    .wdata_i(wdata),
    .re_i   (re),
    .raddr_i(raddr),
    .rdata_o(rdata)
  );

  // The usable records of the pixel's pass 1, in list order, read by pass 2 one ahead.
  pm_sram_1r1w #(
    .Width(LinkW),
    .Depth(Records)
  ) u_link_buf (
    .clk_i,
    .rst_ni,
    .we_i   (lb_we),
    .waddr_i(lcount_q[7:0]),
    .wdata_i(lb_wdata),
    .re_i   (1'b1),
    .raddr_i(lb_raddr),
    .rdata_o(lb_rdata)
  );

  always_ff @(posedge clk_i or negedge rst_ni) begin
    if (!rst_ni) begin
      state_q  <= StIdle;
      count_q  <= '0;
      idx_q    <= '0;
      lcount_q <= '0;
      lidx_q   <= '0;
      rv_q     <= 1'b0;
      s1_q     <= '0;
      s2_q     <= '0;
      s3_q     <= '0;
      s4_q     <= '0;
      s5_q     <= '0;
      s6_q     <= '0;
      s7_q     <= '0;
      qry_q    <= '0;
      total_q  <= '0;
      rem_q    <= '0;
      quo_q    <= '0;
      dc_q     <= '0;
      inv_q    <= '0;
      last_q   <= 1'b0;
      fg_q     <= 1'b0;
      rec_q    <= '0;
      w_q      <= '0;
    end else begin
      state_q  <= state_d;
      count_q  <= count_d;
      idx_q    <= idx_d;
      lcount_q <= lcount_d;
      lidx_q   <= lidx_d;
      rv_q     <= re;
      s1_q     <= s1_d;
      s2_q     <= s2_d;
      s3_q     <= s3_d;
      s4_q     <= s4_d;
      s5_q     <= s5_d;
      s6_q     <= s6_d;
      s7_q     <= s7_d;
      qry_q    <= qry_d;
      total_q  <= total_d;
      rem_q    <= rem_d;
      quo_q    <= quo_d;
      dc_q     <= dc_d;
      inv_q    <= inv_d;
      last_q   <= last_d;
      fg_q     <= fg_d;
      rec_q    <= rec_d;
      w_q      <= w_d;
    end
  end

  `ASSUME(m_q_stable, q_valid_i && !q_ready_o |=> q_valid_i && $stable(q_pixel_i)
    && $stable(q_x_i) && $stable(q_n_i) && $stable(q_r_i))
  // The record radius arrives with the fallback applied: a positive normal binary16.
  `ASSUME(m_radius_normal, q_valid_i && q_ready_o && cfg_enable_i |-> q_r_i[14:10] != '0
    && q_r_i[14:10] != 5'h1f && !q_r_i[15])
  `ASSERT(a_out_stable, out_valid_o && !out_ready_i |=> out_valid_o && $stable(out_last_o)
    && $stable(out_fg_o) && $stable(out_rec_o) && $stable(out_w_o))
  `ASSERT(a_count_range, count_q <= 9'(Records))
  `ASSERT_KNOWN(a_known_out_valid, out_valid_o)

endmodule : pm_ctrl_irr_cache
