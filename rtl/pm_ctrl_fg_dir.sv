// The controller's final-gather direction unit (seed section 7.3.3, "the final gather rays are
// generated using combined importance sampling"): from the pixel's normal code n and a sample
// (u, v) in Q0.24 of the hemisphere, the world direction's Table 7.5 code (theta, phi).
// Bit-exact to pm_model::controller::datapath::fg_direction (docs/controller.md, "Hardware
// datapath"); cycle model model/src/hw/ctrl_fg_dir.rs; stimulus testbench/src/stim/ctrl_fg_dir.rs;
// test testbench/tests/ctrl_fg_dir.rs.
//
// Datapath, one job at a time:
// - StSqrt (15 cycles): sin_t = isqrt(u << 4) and cos_t = isqrt((2^24 - u) << 4), two restoring
//   square roots, one result bit per cycle. Meanwhile the sine ROM (pm_pg_pkg::SIN_ROM, one
//   registered read per cycle) is read 8 times: sin/cos of the normal's theta >> 4 and phi >> 3
//   (the hemisphere frame) and sin/cos at v >> 11 and the next entry (the interpolated azimuth).
// - StFrame (1 cycle): the interpolated sin/cos of phi = 2 pi v, the local vector, the frame
//   (t, b, n) and the world vector d in Q.20.
// - StPhi (20 cycles): CORDIC vectoring of (dx, dy), pre-rotated by pi when dx < 0.
// - StMag (1 cycle): |(dx, dy)| = K-corrected magnitude; the phi code; theta's pre-rotation.
// - StTheta (20 cycles): CORDIC vectoring of (dz, r); then StDone holds the code.
//
// Timing: in_ready_o = StIdle; a job accepted in cycle c shows out_valid_o from cycle c + 58
// until out_ready_i; the unit returns to StIdle the cycle after the output handshake.
`include "pm_assert.svh"

module pm_ctrl_fg_dir
  import pm_pg_pkg::*;
  import pm_ctrl_pkg::*;
(
  input  logic        clk_i,
  input  logic        rst_ni,
  input  logic        in_valid_i,
  output logic        in_ready_o,
  input  logic [15:0] n_theta_i,
  input  logic [15:0] n_phi_i,
  input  logic [23:0] u_i,
  input  logic [23:0] v_i,
  output logic        out_valid_o,
  input  logic        out_ready_i,
  output logic [15:0] theta_o,
  output logic [15:0] phi_o
);

  typedef enum logic [2:0] {
    StIdle,
    StSqrt,
    StFrame,
    StPhi,
    StMag,
    StTheta,
    StDone
  } state_e;

  localparam int unsigned SqrtIters = 15;
  localparam logic signed [31:0] Half = 32'sd8388608;     // pi in angle units (2^23)
  localparam logic signed [31:0] Quarter = 32'sd4194304;  // pi / 2

  state_e state_q, state_d;
  logic [4:0] cnt_q, cnt_d;
  // The job.
  logic [15:0] nt_q, nt_d, np_q, np_d;
  logic [23:0] v_q, v_d;
  // Two restoring square roots: remainder, root, and the shared bit (a power of 4).
  logic [28:0] srem_q, srem_d, crem_q, crem_d;
  logic [28:0] sroot_q, sroot_d, croot_q, croot_d;
  logic [28:0] bit_q, bit_d;
  // Sine ROM reads and their values (Q1.14, signed).
  logic [11:0] rom_idx;
  logic        rom_neg;
  logic [14:0] rom_q;
  logic        rom_neg_q;
  logic signed [15:0] rom_val;
  logic signed [15:0] fst_q, fct_q, fsp_q, fcp_q, s0_q, s1_q, c0_q, c1_q;
  logic signed [15:0] fst_d, fct_d, fsp_d, fcp_d, s0_d, s1_d, c0_d, c1_d;
  logic [12:0] rom_a;
  // CORDIC.
  logic signed [31:0] x_q, x_d, y_q, y_d, z_q, z_d, z0_q, z0_d;
  logic signed [31:0] dz_q, dz_d;
  logic               zero_q, zero_d;
  logic [15:0] theta_q, theta_d, phi_q, phi_d;

  assign in_ready_o  = (state_q == StIdle);
  assign out_valid_o = (state_q == StDone);
  assign theta_o     = theta_q;
  assign phi_o       = phi_q;

  // Which ROM angle is read in sqrt cycle cnt_q (8 reads: frame st, ct, sp, cp; then the
  // azimuth's s0, s1, c0, c1).
  always_comb begin
    logic [12:0] at, ap, iv;
    at = {1'b0, nt_q[15:4]};
    ap = np_q[15:3];
    iv = v_q[23:11];
    unique case (cnt_q)
      5'd0:    rom_a = at;
      5'd1:    rom_a = at + 13'd2048;
      5'd2:    rom_a = ap;
      5'd3:    rom_a = ap + 13'd2048;
      5'd4:    rom_a = iv;
      5'd5:    rom_a = iv + 13'd1;
      5'd6:    rom_a = iv + 13'd2048;
      default: rom_a = iv + 13'd2049;
    endcase
    rom_idx = rom_a[11] ? 12'd2048 - {1'b0, rom_a[10:0]} : {1'b0, rom_a[10:0]};
    rom_neg = rom_a[12];
  end

  // The ROM: a registered read, no reset (a memory).
  always_ff @(posedge clk_i) begin
    rom_q     <= SIN_ROM[rom_idx];
    rom_neg_q <= rom_neg;
  end
  assign rom_val = rom_neg_q ? -$signed({1'b0, rom_q}) : $signed({1'b0, rom_q});

  function automatic logic signed [15:0] interp(input logic signed [15:0] a,
                                                input logic signed [15:0] b,
                                                input logic [10:0] f);
    /* verilator lint_off UNUSEDSIGNAL */
    logic signed [31:0] t;  // |t| < 2^15
    /* verilator lint_on UNUSEDSIGNAL */
    t = ((32'(b) - 32'(a)) * $signed({21'b0, f}) + 32'sd1024) >>> 11;
    return a + t[15:0];
  endfunction

  always_comb begin
    logic signed [15:0] sinv, cosv, lx, ly, lz;
    logic signed [15:0] t0, t1, t2, b0, b1, n0, n1, n2;
    logic signed [47:0] s0, s1, s2;
    /* verilator lint_off UNUSEDSIGNAL */
    logic signed [47:0] m;  // the magnitude, < 2^24
    /* verilator lint_on UNUSEDSIGNAL */
    logic signed [31:0] xs, ys, zn;
    logic signed [31:0] th;
    state_d = state_q;
    cnt_d   = cnt_q;
    nt_d    = nt_q;
    np_d    = np_q;
    v_d     = v_q;
    srem_d  = srem_q;
    crem_d  = crem_q;
    sroot_d = sroot_q;
    croot_d = croot_q;
    bit_d   = bit_q;
    fst_d   = fst_q;
    fct_d   = fct_q;
    fsp_d   = fsp_q;
    fcp_d   = fcp_q;
    s0_d    = s0_q;
    s1_d    = s1_q;
    c0_d    = c0_q;
    c1_d    = c1_q;
    x_d     = x_q;
    y_d     = y_q;
    z_d     = z_q;
    z0_d    = z0_q;
    dz_d    = dz_q;
    zero_d  = zero_q;
    theta_d = theta_q;
    phi_d   = phi_q;
    sinv = '0; cosv = '0; lx = '0; ly = '0; lz = '0;
    t0 = '0; t1 = '0; t2 = '0; b0 = '0; b1 = '0; n0 = '0; n1 = '0; n2 = '0;
    s0 = '0; s1 = '0; s2 = '0; m = '0; xs = '0; ys = '0; zn = '0; th = '0;
    unique case (state_q)
      StIdle: begin
        if (in_valid_i) begin
          nt_d    = n_theta_i;
          np_d    = n_phi_i;
          v_d     = v_i;
          srem_d  = {1'b0, u_i, 4'b0};
          crem_d  = 29'h1000_0000 - {1'b0, u_i, 4'b0};
          sroot_d = '0;
          croot_d = '0;
          bit_d   = 29'h1000_0000;
          cnt_d   = '0;
          state_d = StSqrt;
        end
      end
      StSqrt: begin
        if (srem_q >= sroot_q + bit_q) begin
          srem_d  = srem_q - (sroot_q + bit_q);
          sroot_d = (sroot_q >> 1) + bit_q;
        end else begin
          sroot_d = sroot_q >> 1;
        end
        if (crem_q >= croot_q + bit_q) begin
          crem_d  = crem_q - (croot_q + bit_q);
          croot_d = (croot_q >> 1) + bit_q;
        end else begin
          croot_d = croot_q >> 1;
        end
        bit_d = bit_q >> 2;
        // The ROM value read in the previous cycle.
        unique case (cnt_q)
          5'd1: fst_d = rom_val;
          5'd2: fct_d = rom_val;
          5'd3: fsp_d = rom_val;
          5'd4: fcp_d = rom_val;
          5'd5: s0_d  = rom_val;
          5'd6: s1_d  = rom_val;
          5'd7: c0_d  = rom_val;
          5'd8: c1_d  = rom_val;
          default: ;
        endcase
        cnt_d = cnt_q + 5'd1;
        if (cnt_q == 5'(SqrtIters - 1)) begin
          state_d = StFrame;
        end
      end
      StFrame: begin
        sinv = interp(s0_q, s1_q, v_q[10:0]);
        cosv = interp(c0_q, c1_q, v_q[10:0]);
        lx = mul_q14(sroot_q[15:0], cosv);
        ly = mul_q14(sroot_q[15:0], sinv);
        lz = croot_q[15:0];
        t0 = mul_q14(fct_q, fcp_q);
        t1 = mul_q14(fct_q, fsp_q);
        t2 = -fst_q;
        b0 = -fsp_q;
        b1 = fcp_q;
        n0 = mul_q14(fst_q, fcp_q);
        n1 = mul_q14(fst_q, fsp_q);
        n2 = fct_q;
        s0 = 48'(t0) * 48'(lx) + 48'(b0) * 48'(ly) + 48'(n0) * 48'(lz) + 48'sd128;
        s1 = 48'(t1) * 48'(lx) + 48'(b1) * 48'(ly) + 48'(n1) * 48'(lz) + 48'sd128;
        s2 = 48'(t2) * 48'(lx) + 48'(n2) * 48'(lz) + 48'sd128;
        s0 = s0 >>> 8;
        s1 = s1 >>> 8;
        s2 = s2 >>> 8;
        dz_d   = s2[31:0];
        zero_d = (s0 == '0) && (s1 == '0);
        if (s0 < 0) begin
          x_d  = -s0[31:0];
          y_d  = -s1[31:0];
          z0_d = Half;
        end else begin
          x_d  = s0[31:0];
          y_d  = s1[31:0];
          z0_d = '0;
        end
        z_d     = '0;
        cnt_d   = '0;
        state_d = StPhi;
      end
      StPhi, StTheta: begin
        xs = x_q >>> cnt_q;
        ys = y_q >>> cnt_q;
        if (y_q >= 0) begin
          x_d = x_q + ys;
          y_d = y_q - xs;
          z_d = z_q + $signed({8'b0, ATAN[cnt_q]});
        end else begin
          x_d = x_q - ys;
          y_d = y_q + xs;
          z_d = z_q - $signed({8'b0, ATAN[cnt_q]});
        end
        cnt_d = cnt_q + 5'd1;
        if (cnt_q == 5'(CORDIC_ITERS - 1)) begin
          cnt_d   = '0;
          if (state_q == StPhi) begin
            state_d = StMag;
          end else begin
            th = (z0_q + z_d + 32'sd64) >>> 7;
            theta_d = (th < 0) ? 16'd0 : (th > 32'sd65535) ? 16'hffff : th[15:0];
            state_d = StDone;
          end
        end
      end
      StMag: begin
        m  = (48'(x_q) * 48'(KINV) + 48'sd524288) >>> KINV_FRAC;
        zn = (z0_q + z_q) & 32'h00ff_ffff;
        zn = (zn + 32'sd128) >>> 8;
        if (zero_q) begin
          m  = '0;
          zn = '0;
        end
        phi_d = zn[15:0];
        if (dz_q < 0) begin
          x_d  = m[31:0];
          y_d  = -dz_q;
          z0_d = Quarter;
        end else begin
          x_d  = dz_q;
          y_d  = m[31:0];
          z0_d = '0;
        end
        z_d     = '0;
        state_d = StTheta;
      end
      StDone: begin
        if (out_ready_i) begin
          state_d = StIdle;
        end
      end
      default: state_d = StIdle;
    endcase
  end

  always_ff @(posedge clk_i or negedge rst_ni) begin
    if (!rst_ni) begin
      state_q <= StIdle;
      cnt_q   <= '0;
      nt_q    <= '0;
      np_q    <= '0;
      v_q     <= '0;
      srem_q  <= '0;
      crem_q  <= '0;
      sroot_q <= '0;
      croot_q <= '0;
      bit_q   <= '0;
      fst_q   <= '0;
      fct_q   <= '0;
      fsp_q   <= '0;
      fcp_q   <= '0;
      s0_q    <= '0;
      s1_q    <= '0;
      c0_q    <= '0;
      c1_q    <= '0;
      x_q     <= '0;
      y_q     <= '0;
      z_q     <= '0;
      z0_q    <= '0;
      dz_q    <= '0;
      zero_q  <= 1'b0;
      theta_q <= '0;
      phi_q   <= '0;
    end else begin
      state_q <= state_d;
      cnt_q   <= cnt_d;
      nt_q    <= nt_d;
      np_q    <= np_d;
      v_q     <= v_d;
      srem_q  <= srem_d;
      crem_q  <= crem_d;
      sroot_q <= sroot_d;
      croot_q <= croot_d;
      bit_q   <= bit_d;
      fst_q   <= fst_d;
      fct_q   <= fct_d;
      fsp_q   <= fsp_d;
      fcp_q   <= fcp_d;
      s0_q    <= s0_d;
      s1_q    <= s1_d;
      c0_q    <= c0_d;
      c1_q    <= c1_d;
      x_q     <= x_d;
      y_q     <= y_d;
      z_q     <= z_d;
      z0_q    <= z0_d;
      dz_q    <= dz_d;
      zero_q  <= zero_d;
      theta_q <= theta_d;
      phi_q   <= phi_d;
    end
  end

  // The environment holds a job stable until it is taken; a result is held until taken.
  `ASSUME(m_in_stable, in_valid_i && !in_ready_o |=> in_valid_i
    && $stable(n_theta_i) && $stable(n_phi_i) && $stable(u_i) && $stable(v_i))
  `ASSERT(a_out_stable, out_valid_o && !out_ready_i |=> out_valid_o && $stable(theta_o)
    && $stable(phi_o))
  `ASSERT_KNOWN(a_known_in_ready, in_ready_o)
  `ASSERT_KNOWN(a_known_out_valid, out_valid_o)

endmodule : pm_ctrl_fg_dir
