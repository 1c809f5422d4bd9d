// The controller's result accumulation (seed section 7.3.3; docs/controller.md, tile flow
// steps 6 and 7 and "Frame buffer"): per pixel of the two tiles in flight, the frame buffer
// and the irradiance as exact sums of binary16 values (integers in units of 2^-24, 48 bits per
// channel, saturating), in two pm_sram_1r1w; Table 7.6 results added in any order, the linked
// lists' contributions weight x E_j (binary16 products, E_j the record's irradiance rounded
// once) added to the dependent pixels, and the finished pixel read out rounded to binary16.
// Bit-exact to the golden tile loop's accumulators (model/src/render/accum.rs, tile.rs step 6,
// controller::datapath::rgb_mul); cycle model model/src/hw/ctrl_accum.rs; stimulus
// testbench/src/stim/ctrl_accum.rs; test testbench/tests/ctrl_accum.rs.
//
// Commands (cmd_op_i), each on pixel {cmd_tag_i, cmd_pixel_i}:
// - OpInit: frame buffer = L_direct (cmd_a_i), irradiance = 0 (the Table 7.2 packet).
// - OpCaustic: frame buffer += fp_part (cmd_a_i) (a Table 7.6 caustic result).
// - OpFg: frame buffer += fp_part (cmd_a_i), irradiance += e_part (cmd_b_i) (a Table 7.6
//   final-gather result).
// - OpLink: frame buffer += mul(weight (cmd_a_i), E) with E the irradiance of record pixel
//   {cmd_tag_i, cmd_rec_i} rounded to binary16 (one link of a record's list).
// - OpRead: out_rgb_o = the frame buffer rounded to binary16 (the finished pixel).
//
// Timing contract: a command is read from both memories at its handshake and completed the
// next cycle (stage 1: the sums, the write back); a command in stage 1 and the one behind it
// may name the same pixel (the write of the cycle before is forwarded). A read's pixel is on
// out_*_o from the cycle after stage 1 until out_ready_i; cmd_ready_o is low while a read is
// in stage 1 or its result waits.
`include "pm_assert.svh"

module pm_ctrl_accum
  import pm_pkg::*;
  import pm_pg_pkg::clamp_nonneg;
  import pm_ctrl_pkg::fix_to_fp16;
(
  input  logic        clk_i,
  input  logic        rst_ni,
  input  logic        cmd_valid_i,
  output logic        cmd_ready_o,
  input  logic [2:0]  cmd_op_i,
  input  logic        cmd_tag_i,
  input  logic [7:0]  cmd_pixel_i,
  input  logic [7:0]  cmd_rec_i,
  input  rgb16_t      cmd_a_i,
  input  rgb16_t      cmd_b_i,
  output logic        out_valid_o,
  input  logic        out_ready_i,
  output logic        out_tag_o,
  output logic [7:0]  out_pixel_o,
  output rgb16_t      out_rgb_o
);

  localparam logic [2:0] OpInit    = 3'd0;
  localparam logic [2:0] OpCaustic = 3'd1;
  localparam logic [2:0] OpFg      = 3'd2;
  localparam logic [2:0] OpLink    = 3'd3;
  localparam logic [2:0] OpRead    = 3'd4;

  localparam int unsigned AccW = 48;
  localparam int unsigned WordW = 3 * AccW;
  // units(65504): any sum at or above it rounds to 65504.
  localparam logic [AccW-1:0] UnitsMax = AccW'(2047) << 29;

  typedef logic [AccW-1:0] acc_t;

  logic             cmd_fire;
  logic             s1_v_q;
  logic [2:0]       s1_op_q;
  logic [8:0]       s1_fb_q, s1_irr_q;
  rgb16_t           s1_a_q, s1_b_q;
  logic             wbf_v_q, wbi_v_q;
  logic [8:0]       wbf_addr_q, wbi_addr_q;
  logic [WordW-1:0] wbf_data_q, wbi_data_q;
  logic [WordW-1:0] fb_rdata, irr_rdata, fb_base, irr_base, fb_new, irr_new;
  logic             fb_we, irr_we;
  logic             out_valid_q, out_valid_d;
  logic             out_tag_q;
  logic [7:0]       out_pixel_q;
  rgb16_t           out_rgb_q, out_rgb_d;
  logic [15:0]      e16 [3];
  logic [15:0]      prod [3];

  // Exact units of a binary16 (accum::units): negative 0, inf and NaN as 65504's.
  function automatic acc_t units(input logic [15:0] x);
    if (x[15]) begin
      return '0;
    end else if (x[14:10] == 5'h1f) begin
      return UnitsMax;
    end else if (x[14:10] == '0) begin
      return AccW'(x[9:0]);
    end
    return AccW'({1'b1, x[9:0]}) << (x[14:10] - 5'd1);
  endfunction

  // An exact sum rounded to binary16, saturating at 65504 (accum::from_units).
  function automatic logic [15:0] from_units(input acc_t u);
    if (u >= UnitsMax) begin
      return 16'h7bff;
    end
    return fix_to_fp16(64'(u), 24);
  endfunction

  function automatic acc_t sat_add(input acc_t a, input acc_t b);
    logic [AccW:0] s;
    s = {1'b0, a} + {1'b0, b};
    return s[AccW] ? '1 : s[AccW-1:0];
  endfunction

  assign cmd_ready_o = !out_valid_q && !(s1_v_q && s1_op_q == OpRead);
  assign cmd_fire    = cmd_valid_i && cmd_ready_o;

  pm_sram_1r1w #(
    .Width(WordW),
    .Depth(512)
  ) u_fb (
    .clk_i,
    .rst_ni,
    .we_i   (fb_we),
    .waddr_i(s1_fb_q),
    .wdata_i(fb_new),
    .re_i   (cmd_fire),
    .raddr_i({cmd_tag_i, cmd_pixel_i}),
    .rdata_o(fb_rdata)
  );

  pm_sram_1r1w #(
    .Width(WordW),
    .Depth(512)
  ) u_irr (
    .clk_i,
    .rst_ni,
    .we_i   (irr_we),
    .waddr_i(s1_irr_q),
    .wdata_i(irr_new),
    .re_i   (cmd_fire),
    .raddr_i({cmd_tag_i, cmd_op_i == OpLink ? cmd_rec_i : cmd_pixel_i}),
    .rdata_o(irr_rdata)
  );

  // Stage 1: the words as of the last write, forwarded over the read-first memories.
  assign fb_base  = (wbf_v_q && wbf_addr_q == s1_fb_q) ? wbf_data_q : fb_rdata;
  assign irr_base = (wbi_v_q && wbi_addr_q == s1_irr_q) ? wbi_data_q : irr_rdata;

  for (genvar c = 0; c < 3; c++) begin : g_link
    logic [15:0] p;
    assign e16[c] = from_units(irr_base[c*AccW +: AccW]);
    pm_fp16_mul u_mul (
      .a_i   (s1_a_q[c*16 +: 16]),
      .b_i   (e16[c]),
      .prod_o(p)
    );
    assign prod[c] = clamp_nonneg(p);
  end

  always_comb begin
    fb_new      = fb_base;
    irr_new     = irr_base;
    fb_we       = 1'b0;
    irr_we      = 1'b0;
    out_valid_d = out_valid_q && !out_ready_i;
    out_rgb_d   = out_rgb_q;
    if (s1_v_q) begin
      for (int c = 0; c < 3; c++) begin
        unique case (s1_op_q)
          OpInit: begin
            fb_new[c*AccW +: AccW]  = units(s1_a_q[c*16 +: 16]);
            irr_new[c*AccW +: AccW] = '0;
          end
          OpCaustic: begin
            fb_new[c*AccW +: AccW] = sat_add(fb_base[c*AccW +: AccW],
                                             units(s1_a_q[c*16 +: 16]));
          end
          OpFg: begin
            fb_new[c*AccW +: AccW]  = sat_add(fb_base[c*AccW +: AccW],
                                              units(s1_a_q[c*16 +: 16]));
            irr_new[c*AccW +: AccW] = sat_add(irr_base[c*AccW +: AccW],
                                              units(s1_b_q[c*16 +: 16]));
          end
          OpLink: begin
            fb_new[c*AccW +: AccW] = sat_add(fb_base[c*AccW +: AccW], units(prod[c]));
          end
          default: begin
            out_rgb_d[c*16 +: 16] = from_units(fb_base[c*AccW +: AccW]);
          end
        endcase
      end
      fb_we  = (s1_op_q != OpRead);
      irr_we = (s1_op_q == OpInit) || (s1_op_q == OpFg);
      if (s1_op_q == OpRead) begin
        out_valid_d = 1'b1;
      end
    end
  end

  assign out_valid_o = out_valid_q;
  assign out_tag_o   = out_tag_q;
  assign out_pixel_o = out_pixel_q;
  assign out_rgb_o   = out_rgb_q;

  always_ff @(posedge clk_i or negedge rst_ni) begin
    if (!rst_ni) begin
      s1_v_q      <= 1'b0;
      s1_op_q     <= '0;
      s1_fb_q     <= '0;
      s1_irr_q    <= '0;
      s1_a_q      <= '0;
      s1_b_q      <= '0;
      wbf_v_q     <= 1'b0;
      wbi_v_q     <= 1'b0;
      wbf_addr_q  <= '0;
      wbi_addr_q  <= '0;
      wbf_data_q  <= '0;
      wbi_data_q  <= '0;
      out_valid_q <= 1'b0;
      out_tag_q   <= 1'b0;
      out_pixel_q <= '0;
      out_rgb_q   <= '0;
    end else begin
      s1_v_q <= cmd_fire;
      if (cmd_fire) begin
        s1_op_q  <= cmd_op_i;
        s1_fb_q  <= {cmd_tag_i, cmd_pixel_i};
        s1_irr_q <= {cmd_tag_i, cmd_op_i == OpLink ? cmd_rec_i : cmd_pixel_i};
        s1_a_q   <= cmd_a_i;
        s1_b_q   <= cmd_b_i;
      end
      wbf_v_q <= fb_we;
      wbi_v_q <= irr_we;
      if (fb_we) begin
        wbf_addr_q <= s1_fb_q;
        wbf_data_q <= fb_new;
      end
      if (irr_we) begin
        wbi_addr_q <= s1_irr_q;
        wbi_data_q <= irr_new;
      end
      out_valid_q <= out_valid_d;
      out_rgb_q   <= out_rgb_d;
      if (s1_v_q && s1_op_q == OpRead) begin
        out_tag_q   <= s1_fb_q[8];
        out_pixel_q <= s1_fb_q[7:0];
      end
    end
  end

  `ASSUME(m_cmd_stable, cmd_valid_i && !cmd_ready_o |=> cmd_valid_i && $stable(cmd_op_i)
    && $stable(cmd_tag_i) && $stable(cmd_pixel_i) && $stable(cmd_rec_i) && $stable(cmd_a_i)
    && $stable(cmd_b_i))
  `ASSUME(m_op_range, cmd_valid_i |-> cmd_op_i <= OpRead)
  `ASSERT(a_out_stable, out_valid_o && !out_ready_i |=> out_valid_o && $stable(out_tag_o)
    && $stable(out_pixel_o) && $stable(out_rgb_o))
  // A read result never overwrites one still waiting.
  `ASSERT(a_read_free, s1_v_q && s1_op_q == OpRead |-> !out_valid_q)
  `ASSERT_KNOWN(a_known_out_valid, out_valid_o)

endmodule : pm_ctrl_accum
