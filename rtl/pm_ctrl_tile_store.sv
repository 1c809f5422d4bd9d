// The controller's central table (seed section 7.3.3.2, "the central table"): the P = 16 x 16
// pixels of a tile as the ray caster's Table 7.2 packets deliver them, two tiles in flight
// told apart by the packet's tag bit. Everything the controller later needs of a pixel (hit,
// x, n, omega_o, W_acc, L_direct, f_p) is kept in one pm_sram_1r1w word per pixel; the tag
// and the pixel offset are the word's address. The functional side is the golden tile loop's
// central table (model/src/render/tile.rs, PixelState from Link::eye); cycle model
// model/src/hw/ctrl_tile_store.rs; stimulus testbench/src/stim/ctrl_tile_store.rs; test
// testbench/tests/ctrl_tile_store.rs.
//
// Timing contract:
// - cfg_pixels_i[t]: the pixels of the tile in slot t (256, or fewer for a tile at the image's
//   right or bottom edge); it may change only while slot t is empty.
// - Write: eye_valid_i && eye_ready_o stores the packet at {tag, yo, xo} at the edge and
//   counts it in its tile slot. eye_ready_o is low while the packet's slot already holds
//   cfg_pixels_i[tag] pixels (the previous tile of that tag is not released yet): the
//   two-tiles-in-flight backpressure.
// - full_o[t]: slot t holds cfg_pixels_i[t] pixels.
// - release_i[t]: slot t is emptied at the edge (its tile is finished); it takes effect after
//   any write in the same cycle.
// - Read: rd_valid_i && rd_ready_o reads pixel rd_pixel_i of slot rd_tag_i; out_valid_o rises
//   the next cycle with the pixel as a Table 7.2 packet (out_o, reserved flags zero) and holds
//   until out_ready_i. rd_ready_o = !out_valid_o || out_ready_i (one read per cycle at full
//   rate). A read of a pixel written in the same cycle returns the old word (read-first).
`include "pm_assert.svh"

module pm_ctrl_tile_store
  import pm_pkg::*;
(
  input  logic           clk_i,
  input  logic           rst_ni,
  input  logic [1:0][8:0] cfg_pixels_i,
  input  logic           eye_valid_i,
  output logic           eye_ready_o,
  input  rc_eye_result_t eye_i,
  output logic [1:0]     full_o,
  input  logic [1:0]     release_i,
  input  logic           rd_valid_i,
  output logic           rd_ready_o,
  input  logic           rd_tag_i,
  input  logic [7:0]     rd_pixel_i,
  output logic           out_valid_o,
  input  logic           out_ready_i,
  output rc_eye_result_t out_o
);

  // A pixel's word: every field of the packet below the pixel offset's address, the hit flag
  // at bit 0.
  localparam int unsigned WordW = RC_EYE_RESULT_W - 17 + 1;

  logic [1:0][8:0]  count_q, count_d;
  logic             out_valid_q, out_valid_d;
  logic             out_tag_q;
  logic [7:0]       out_pix_q;
  logic             we, re;
  logic [8:0]       waddr;
  logic [WordW-1:0] wdata, rdata;

  assign eye_ready_o = (count_q[eye_i.tag] != cfg_pixels_i[eye_i.tag]);
  assign full_o      = {count_q[1] == cfg_pixels_i[1], count_q[0] == cfg_pixels_i[0]};
  assign rd_ready_o  = !out_valid_q || out_ready_i;
  assign we          = eye_valid_i && eye_ready_o;
  assign re          = rd_valid_i && rd_ready_o;
  assign waddr       = {eye_i.tag, eye_i.xo_yo};
  assign wdata       = {eye_i[RC_EYE_RESULT_W-1:17], eye_i.flags.hit};

  always_comb begin
    for (int t = 0; t < 2; t++) begin
      count_d[t] = count_q[t];
      if (we && eye_i.tag == t[0]) begin
        count_d[t] = count_q[t] + 9'd1;
      end
      if (release_i[t]) begin
        count_d[t] = '0;
      end
    end
    out_valid_d = re || (out_valid_q && !out_ready_i);
  end

  pm_sram_1r1w #(
    .Width(WordW),
    .Depth(512)
  ) u_mem (
    .clk_i,
    .rst_ni,
    .we_i   (we),
    .waddr_i(waddr),
    .wdata_i(wdata),
    .re_i   (re),
    .raddr_i({rd_tag_i, rd_pixel_i}),
    .rdata_o(rdata)
  );

  assign out_valid_o = out_valid_q;
  assign out_o       = {rdata[WordW-1:1], 7'b0, rdata[0], out_pix_q, out_tag_q};

  always_ff @(posedge clk_i or negedge rst_ni) begin
    if (!rst_ni) begin
      count_q     <= '0;
      out_valid_q <= 1'b0;
      out_tag_q   <= 1'b0;
      out_pix_q   <= '0;
    end else begin
      count_q     <= count_d;
      out_valid_q <= out_valid_d;
      if (re) begin
        out_tag_q <= rd_tag_i;
        out_pix_q <= rd_pixel_i;
      end
    end
  end

  `ASSUME(m_eye_stable, eye_valid_i && !eye_ready_o |=> eye_valid_i && $stable(eye_i))
  `ASSUME(m_rd_stable, rd_valid_i && !rd_ready_o |=> rd_valid_i && $stable(rd_tag_i)
    && $stable(rd_pixel_i))
  `ASSUME(m_pixels0_range, cfg_pixels_i[0] != '0 && cfg_pixels_i[0] <= 9'd256)
  `ASSUME(m_pixels1_range, cfg_pixels_i[1] != '0 && cfg_pixels_i[1] <= 9'd256)
  `ASSUME(m_pixels0_stable, count_q[0] != '0 |-> $stable(cfg_pixels_i[0]))
  `ASSUME(m_pixels1_stable, count_q[1] != '0 |-> $stable(cfg_pixels_i[1]))
  `ASSUME(m_reserved_zero, eye_valid_i |-> eye_i.flags.reserved == '0)
  // A slot is released only when nothing is written into it in the same cycle.
  `ASSUME(m_release_quiet, we |-> !release_i[eye_i.tag])
  `ASSERT(a_out_stable, out_valid_o && !out_ready_i |=> out_valid_o && $stable(out_o))
  `ASSERT(a_count0_range, count_q[0] <= cfg_pixels_i[0])
  `ASSERT(a_count1_range, count_q[1] <= cfg_pixels_i[1])
  `ASSERT_KNOWN(a_known_out_valid, out_valid_o)

endmodule : pm_ctrl_tile_store
