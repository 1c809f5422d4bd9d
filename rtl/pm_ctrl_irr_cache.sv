// The controller's irradiance cache (seed section 7.3.3: "the octree data structure can
// therefore be replaced by a simple unordered list"; chapter 5's records): the tile's record
// list in a registered-read memory, and the lookup of one pixel against it in arrival order.
// Bit-exact to pm_model::controller::datapath::ic_lookup (docs/controller.md, "Hardware
// datapath"); cycle model model/src/hw/ctrl_irr_cache.rs; stimulus
// testbench/src/stim/ctrl_irr_cache.rs; test testbench/tests/ctrl_irr_cache.rs.
//
// A query (q_valid_i && q_ready_o, in StIdle) carries the pixel's offset, position code,
// normal code and record radius (binary16, fallback applied). Its normal is turned into Q1.14
// from the sine ROM once, at the handshake.
// - Pass 1, two cycles per record (StSumRd: memory read; StSumEv: the error
//   eps = |x - x_j| / R_j + sqrt(1 - n.n_j) in Q16.16 and, if eps < eps_max, its weight added
//   to the total).
// - Total 0 (or an empty list): the pixel becomes a record (written at index count) and one
//   end marker leaves with out_fg_o = 1. With cfg_enable_i low every pixel is such an end
//   marker and nothing is stored.
// - Otherwise StDiv: inv = floor(2^40 / total), one quotient bit per cycle (41 cycles); pass 2
//   (StLinkRd, StLinkEv) recomputes each error and emits one link per usable record (out_rec_o
//   = the record's pixel, out_w_o = its normalised binary16 weight) in list order, each held
//   until out_ready_i; then the end marker with out_fg_o = 0.
// clear_i (in StIdle) empties the list for a new tile. The list holds 256 records (a tile's
// pixels); a record beyond that is not stored (the pixel still final-gathers).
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
    StSumRd,
    StSumEv,
    StDiv,
    StLinkRd,
    StLinkEv,
    StLink,
    StEnd
  } state_e;

  localparam int unsigned Records = 256;
  localparam int unsigned DivBits = INV_TOTAL_BITS + 1;

  // A record: pixel, radius, Q1.14 normal, position code.
  typedef struct packed {
    logic [7:0]         pixel;
    logic [15:0]        r;
    logic signed [15:0] n2;
    logic signed [15:0] n1;
    logic signed [15:0] n0;
    logic [47:0]        x;
  } slot_t;

  state_e state_q, state_d;
  slot_t  mem_q [Records];
  slot_t  rdata_q;
  slot_t  wdata;
  logic   we;
  logic [8:0] count_q, count_d;
  logic [8:0] idx_q, idx_d;
  slot_t  qry_q, qry_d;
  logic [47:0] total_q, total_d;
  logic [40:0] rem_q, rem_d;
  logic [40:0] quo_q, quo_d;
  logic [5:0]  dbit_q, dbit_d;
  logic [40:0] inv_q, inv_d;
  logic        last_q, last_d, fg_q, fg_d;
  logic [7:0]  rec_q, rec_d;
  logic [15:0] w_q, w_d;

  assign q_ready_o   = (state_q == StIdle);
  assign out_valid_o = (state_q == StLink) || (state_q == StEnd);
  assign out_last_o  = last_q;
  assign out_fg_o    = fg_q;
  assign out_rec_o   = rec_q;
  assign out_w_o     = w_q;

  // Floor of the square root of a 38-bit value (datapath::isqrt), unrolled.
  function automatic logic [18:0] isqrt38(input logic [37:0] x);
    logic [37:0] rem;
    logic [37:0] root;
    logic [37:0] b;
    rem  = x;
    root = '0;
    b    = 38'd1 << 36;
    for (int i = 0; i < 19; i++) begin
      if (rem >= root + b) begin
        rem  = rem - (root + b);
        root = (root >> 1) + b;
      end else begin
        root = root >> 1;
      end
      b = b >> 2;
    end
    return root[18:0];
  endfunction

  // The error of the query against a record, Q16.16 (datapath::ic_error_q16).
  /* verilator lint_off UNUSEDSIGNAL */
  function automatic logic [19:0] ic_eps(input slot_t q, input slot_t s);
    logic signed [16:0] d0, d1, d2;
    logic [35:0] dd;  // < 2^34
    logic [18:0] dst;
    logic [4:0]  ex;
    logic [5:0]  sh;
    logic [35:0] prod;
    logic [35:0] a;
    logic signed [31:0] dot;
    logic [31:0] om;  // < 2^16
    logic [18:0] b;
    logic [20:0] sum;
    d0   = $signed({1'b0, q.x[15:0]}) - $signed({1'b0, s.x[15:0]});
    d1   = $signed({1'b0, q.x[31:16]}) - $signed({1'b0, s.x[31:16]});
    d2   = $signed({1'b0, q.x[47:32]}) - $signed({1'b0, s.x[47:32]});
    dd   = 36'(d0 * d0) + 36'(d1 * d1) + 36'(d2 * d2);
    dst = isqrt38({dd[33:0], 4'b0});
    ex   = s.r[14:10];
    sh   = 6'(ex) + 6'd2;  // 17 + (ex - 15)
    prod = 36'(dst) * 36'(RINV[s.r[9:0]]);
    a    = (prod + (36'd1 << (sh - 6'd1))) >> sh;
    dot  = dot_q14(q.n0, q.n1, q.n2, s.n0, s.n1, s.n2);
    om   = (dot >= 32'sd16384) ? '0 : 32'(32'sd16384 - dot);
    b    = isqrt38({om[19:0], 18'b0});
    sum  = ((a > 36'(EPS_CAP)) ? 21'(EPS_CAP) : a[20:0]) + 21'(b);
    return (sum > 21'(EPS_CAP)) ? 20'(EPS_CAP) : sum[19:0];
  endfunction
  /* verilator lint_on UNUSEDSIGNAL */

  // The weight of a usable record, Q16.16 (datapath::ic_weight_q16).
  function automatic logic [16:0] ic_weight(input logic [19:0] e, input logic [32:0] kinv);
    logic [53:0] t;
    t = (54'(e) * 54'(kinv) + 54'd32768) >> 16;
    return (t >= 54'd65536) ? 17'd0 : 17'd65536 - 17'(t);
  endfunction

  always_comb begin
    logic [19:0] e;
    logic [16:0] w;
    logic [40:0] b;
    logic [5:0]  bi;
    logic [63:0] lw;
    logic signed [15:0] st, ct, sp, cp;
    logic        last;
    state_d = state_q;
    count_d = count_q;
    idx_d   = idx_q;
    qry_d   = qry_q;
    total_d = total_q;
    rem_d   = rem_q;
    quo_d   = quo_q;
    dbit_d  = dbit_q;
    inv_d   = inv_q;
    last_d  = last_q;
    fg_d    = fg_q;
    rec_d   = rec_q;
    w_d     = w_q;
    we      = 1'b0;
    wdata   = qry_q;
    e = '0; w = '0; b = '0; bi = '0; lw = '0; last = 1'b0;
    st = '0; ct = '0; sp = '0; cp = '0;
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
          total_d = '0;
          idx_d   = '0;
          fg_d    = 1'b1;
          last_d  = 1'b1;
          if (cfg_enable_i && count_q != '0) begin
            state_d = StSumRd;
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
      StSumRd: state_d = StSumEv;
      StSumEv: begin
        e = ic_eps(qry_q, rdata_q);
        if (e < cfg_eps_max_i) begin
          total_d = total_q + 48'(ic_weight(e, cfg_kinv_i));
        end
        idx_d = idx_q + 9'd1;
        if (idx_d == count_q) begin
          idx_d = '0;
          if (total_d == '0) begin
            if (count_q != 9'(Records)) begin
              we      = 1'b1;
              count_d = count_q + 9'd1;
            end
            fg_d    = 1'b1;
            last_d  = 1'b1;
            state_d = StEnd;
          end else begin
            rem_d   = 41'd1 << INV_TOTAL_BITS;
            quo_d   = '0;
            dbit_d  = 6'(DivBits);
            state_d = StDiv;
          end
        end else begin
          state_d = StSumRd;
        end
      end
      StDiv: begin
        bi = dbit_q - 6'd1;
        if ((89'(total_q) << bi) <= 89'(rem_q)) begin
          b     = 41'(total_q) << bi;
          rem_d = rem_q - b;
          quo_d = quo_q | (41'd1 << bi);
        end
        dbit_d = bi;
        if (bi == '0) begin
          inv_d   = quo_d;
          state_d = StLinkRd;
        end
      end
      StLinkRd: state_d = StLinkEv;
      StLinkEv, StLink: begin
        last = (idx_q + 9'd1 == count_q);
        if (state_q == StLinkEv) begin
          e = ic_eps(qry_q, rdata_q);
        end
        if (state_q == StLinkEv && e < cfg_eps_max_i) begin
          w      = ic_weight(e, cfg_kinv_i);
          lw     = (64'(w) * 64'(inv_q) + 64'd8388608) >> 24;
          rec_d  = rdata_q.pixel;
          w_d    = fix_to_fp16(lw, 16);
          last_d = 1'b0;
          state_d = StLink;
        end else if (state_q == StLinkEv || out_ready_i) begin
          if (last) begin
            fg_d    = 1'b0;
            last_d  = 1'b1;
            state_d = StEnd;
          end else begin
            idx_d   = idx_q + 9'd1;
            state_d = StLinkRd;
          end
        end
      end
      StEnd: begin
        if (out_ready_i) begin
          state_d = StIdle;
        end
      end
      default: state_d = StIdle;
    endcase
  end

  // The record list: one registered read, one write per cycle, contents not reset.
  always_ff @(posedge clk_i) begin
    rdata_q <= mem_q[idx_q[7:0]];
    if (we) begin
      mem_q[count_q[7:0]] <= wdata;
    end
  end

  always_ff @(posedge clk_i or negedge rst_ni) begin
    if (!rst_ni) begin
      state_q <= StIdle;
      count_q <= '0;
      idx_q   <= '0;
      qry_q   <= '0;
      total_q <= '0;
      rem_q   <= '0;
      quo_q   <= '0;
      dbit_q  <= '0;
      inv_q   <= '0;
      last_q  <= 1'b0;
      fg_q    <= 1'b0;
      rec_q   <= '0;
      w_q     <= '0;
    end else begin
      state_q <= state_d;
      count_q <= count_d;
      idx_q   <= idx_d;
      qry_q   <= qry_d;
      total_q <= total_d;
      rem_q   <= rem_d;
      quo_q   <= quo_d;
      dbit_q  <= dbit_d;
      inv_q   <= inv_d;
      last_q  <= last_d;
      fg_q    <= fg_d;
      rec_q   <= rec_d;
      w_q     <= w_d;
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
