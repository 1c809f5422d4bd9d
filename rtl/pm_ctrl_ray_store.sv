// The controller's final-gather ray store and reordering (seed section 7.3.3: "all the final
// gather rays for a tile are generated and stored before being sent to the ray caster";
// docs/controller.md, tile flow step 5): the P R_FG N_FG rays of a tile in generation order in
// one pm_sram_1r1w, each also appended to the linked list of its direction bin (a second
// pm_sram_1r1w of next pointers, head and tail registers per bin), then sent bin by bin in
// store order within a bin: exactly the golden model's stable sort by bin
// (model/src/controller/reorder.rs, send_order; bins = cfg_bins_i^2 over the world (theta,
// phi) codes; cfg_bins_i = 1 is reorder = "none"). Cycle model model/src/hw/ctrl_ray_store.rs;
// stimulus testbench/src/stim/ctrl_ray_store.rs; test testbench/tests/ctrl_ray_store.rs.
//
// A stored ray is the pixel offset (8 bits), its direction code (32) and W_IC (binary16, 16):
// 56 bits, plus a 14-bit next pointer (the chapter's 10 bytes per ray; the Table 7.5 packet's
// origin and W_acc come from the central table at send time).
//
// Timing contract:
// - Fill (in_ready_o high): one ray per cycle (in_valid_i && in_ready_o) is written at index
//   count_o and linked into its bin. start_i (not with in_valid_i) ends the tile's fill.
// - Send: one ray per cycle at full rate on out_*, held until out_ready_i; an empty bin costs
//   one cycle. After the last ray's handshake (or the last bin of an empty tile) the store is
//   empty and in Fill again. sending_o is high from the cycle after start_i until then.
`include "pm_assert.svh"

module pm_ctrl_ray_store #(
  parameter int unsigned MaxRays = 16384,
  localparam int unsigned PtrW = $clog2(MaxRays)
) (
  input  logic            clk_i,
  input  logic            rst_ni,
  input  logic [3:0]      cfg_bins_i,
  input  logic            in_valid_i,
  output logic            in_ready_o,
  input  logic [7:0]      in_pixel_i,
  input  logic [31:0]     in_dir_i,
  input  logic [15:0]     in_w_ic_i,
  input  logic            start_i,
  output logic            sending_o,
  output logic [PtrW:0]   count_o,
  output logic            out_valid_o,
  input  logic            out_ready_i,
  output logic [7:0]      out_pixel_o,
  output logic [31:0]     out_dir_o,
  output logic [15:0]     out_w_ic_o
);

  localparam int unsigned Bins = 64;
  localparam int unsigned WordW = 56;

  logic            send_q, send_d;
  logic [PtrW:0]   count_q, count_d;
  logic [6:0]      bin_q, bin_d;
  logic            follow_q, follow_d;
  logic            out_valid_q, out_valid_d;
  logic [PtrW-1:0] head_q [Bins];
  logic [PtrW-1:0] tail_q [Bins];
  logic [Bins-1:0] used_q, used_d;
  logic [6:0]      nbins;
  logic [5:0]      in_bin;
  logic            in_fire, can_issue, cur_ok, re;
  logic [PtrW-1:0] rd_addr, next_rdata;
  logic [WordW-1:0] ray_rdata;

  // The direction bin of a code (reorder::bin_of): (theta b >> 16) b + (phi b >> 16).
  /* verilator lint_off UNUSEDSIGNAL */
  function automatic logic [5:0] bin_of(input logic [31:0] d, input logic [3:0] b);
    logic [19:0] t;
    logic [19:0] p;
    logic [7:0]  k;
    t = 20'(d[15:0]) * 20'(b);
    p = 20'(d[31:16]) * 20'(b);
    k = 8'(t[19:16]) * 8'(b) + 8'(p[19:16]);
    return k[5:0];
  endfunction
  /* verilator lint_on UNUSEDSIGNAL */

  assign nbins      = 7'(cfg_bins_i) * 7'(cfg_bins_i);
  assign in_ready_o = !send_q && (count_q != (PtrW + 1)'(MaxRays));
  assign in_fire    = in_valid_i && in_ready_o;
  assign in_bin     = bin_of(in_dir_i, cfg_bins_i);
  assign can_issue  = !out_valid_q || out_ready_i;
  assign cur_ok     = (bin_q != nbins) && (follow_q || used_q[bin_q[5:0]]);
  assign rd_addr    = follow_q ? next_rdata : head_q[bin_q[5:0]];
  assign re         = send_q && cur_ok && can_issue;
  assign sending_o  = send_q;
  assign count_o    = count_q;

  always_comb begin
    send_d      = send_q;
    count_d     = count_q;
    bin_d       = bin_q;
    follow_d    = follow_q;
    used_d      = used_q;
    out_valid_d = out_valid_q && !out_ready_i;
    if (!send_q) begin
      if (in_fire) begin
        count_d        = count_q + 1'b1;
        used_d[in_bin] = 1'b1;
      end
      if (start_i) begin
        send_d   = 1'b1;
        bin_d    = '0;
        follow_d = 1'b0;
      end
    end else if (re) begin
      out_valid_d = 1'b1;
      if (rd_addr == tail_q[bin_q[5:0]]) begin
        follow_d = 1'b0;
        bin_d    = bin_q + 7'd1;
      end else begin
        follow_d = 1'b1;
      end
    end else if (!cur_ok && bin_q != nbins) begin
      bin_d = bin_q + 7'd1;
    end
    // Every bin swept and the last ray taken: empty again.
    if (send_q && bin_q == nbins && !out_valid_d) begin
      send_d  = 1'b0;
      count_d = '0;
      used_d  = '0;
    end
  end

  pm_sram_1r1w #(
    .Width(WordW),
    .Depth(MaxRays)
  ) u_rays (
    .clk_i,
    .rst_ni,
    .we_i   (in_fire),
    .waddr_i(count_q[PtrW-1:0]),
    .wdata_i({in_w_ic_i, in_dir_i, in_pixel_i}),
    .re_i   (re),
    .raddr_i(rd_addr),
    .rdata_o(ray_rdata)
  );

  pm_sram_1r1w #(
    .Width(PtrW),
    .Depth(MaxRays)
  ) u_next (
    .clk_i,
    .rst_ni,
    .we_i   (in_fire && used_q[in_bin]),
    .waddr_i(tail_q[in_bin]),
    .wdata_i(count_q[PtrW-1:0]),
    .re_i   (re),
    .raddr_i(rd_addr),
    .rdata_o(next_rdata)
  );

  assign out_valid_o = out_valid_q;
  assign out_pixel_o = ray_rdata[7:0];
  assign out_dir_o   = ray_rdata[39:8];
  assign out_w_ic_o  = ray_rdata[55:40];

  // Head and tail per bin: 64 x 14 bits each, kept in flip-flops (under 1 kbit each).
  always_ff @(posedge clk_i) begin
    if (in_fire) begin
      tail_q[in_bin] <= count_q[PtrW-1:0];
      if (!used_q[in_bin]) begin
        head_q[in_bin] <= count_q[PtrW-1:0];
      end
    end
  end

  always_ff @(posedge clk_i or negedge rst_ni) begin
    if (!rst_ni) begin
      send_q      <= 1'b0;
      count_q     <= '0;
      bin_q       <= '0;
      follow_q    <= 1'b0;
      out_valid_q <= 1'b0;
      used_q      <= '0;
    end else begin
      send_q      <= send_d;
      count_q     <= count_d;
      bin_q       <= bin_d;
      follow_q    <= follow_d;
      out_valid_q <= out_valid_d;
      used_q      <= used_d;
    end
  end

  `ASSUME(m_in_stable, in_valid_i && !in_ready_o |=> in_valid_i && $stable(in_pixel_i)
    && $stable(in_dir_i) && $stable(in_w_ic_i))
  `ASSUME(m_start_alone, start_i |-> !in_valid_i && !send_q)
  `ASSUME(m_bins_range, cfg_bins_i != '0 && cfg_bins_i <= 4'd8)
  `ASSUME(m_bins_stable, send_q |-> $stable(cfg_bins_i))
  `ASSERT(a_out_stable, out_valid_o && !out_ready_i |=> out_valid_o && $stable(out_pixel_o)
    && $stable(out_dir_o) && $stable(out_w_ic_o))
  `ASSERT(a_count_range, count_q <= (PtrW + 1)'(MaxRays))
  `ASSERT(a_bin_range, bin_q <= nbins)
  // A list being followed never leaves the rays stored.
  `ASSERT(a_follow_range, send_q && follow_q |-> (PtrW + 1)'(next_rdata) < count_q)
  `ASSERT_INIT(a_max_rays_pow2, MaxRays == (1 << PtrW))
  `ASSERT_KNOWN(a_known_out_valid, out_valid_o)

endmodule : pm_ctrl_ray_store
