// Exact power-of-two scaling of a non-negative binary16: prod_o = clamp(x_i * 2^s_i) rounded
// once (round to nearest, ties to even), subnormal results kept, results above the largest
// finite value saturate to 65504 (16'h7BFF). Part of the photon gatherer's radiance finish
// (seed section 7.3.4; docs/gatherer.md, "Datapath"); the model is
// pm_model::gatherer::datapath::pow2. Inputs that are NaN, negative or -0 give +0; +inf is
// first clamped to 65504.
module pm_fp16_pow2 (
  input  logic [15:0]       x_i,
  input  logic signed [9:0] s_i,
  output logic [15:0]       y_o
);

  /* verilator lint_off UNUSEDSIGNAL */
  logic [15:0]        x;        // clamped input (sign bit always 0)
  logic signed [11:0] e_r;      // after scaling (low 5 bits packed when normal)
  /* verilator lint_on UNUSEDSIGNAL */
  logic [10:0]        sig;      // significand with the hidden bit
  logic [3:0]         lz;       // leading zeros of sig in 11 bits
  logic [10:0]        nsig;     // normalised: bit 10 set (unless zero)
  logic signed [11:0] e_n;      // biased exponent of nsig
  logic [4:0]         shift;    // right shift into the subnormal range (capped)
  logic [12:0]        ext;      // nsig with guard bits: {nsig, 2'b00}
  logic [12:0]        shifted;
  logic               sticky;
  logic [10:0]        q;
  logic               rnd;
  logic [11:0]        qr;

  // Leading-zero count of an 11-bit value (11 when zero).
  function automatic logic [3:0] lzc11(input logic [10:0] v);
    logic [3:0] c;
    logic       found;
    c     = 4'd11;
    found = 1'b0;
    for (int i = 10; i >= 0; i--) begin
      if (!found && v[i]) begin
        c     = 4'(10 - i);
        found = 1'b1;
      end
    end
    return c;
  endfunction

  always_comb begin
    // Clamp into the non-negative finite domain first.
    if (x_i[15] || (x_i[14:10] == 5'h1f && x_i[9:0] != '0)) begin
      x = 16'h0000;
    end else if (x_i[14:10] == 5'h1f) begin
      x = 16'h7bff;
    end else begin
      x = x_i;
    end
    sig     = (x[14:10] == '0) ? {1'b0, x[9:0]} : {1'b1, x[9:0]};
    lz      = lzc11(sig);
    nsig    = sig << lz;
    e_n     = ((x[14:10] == '0) ? 12'sd1 : $signed({7'b0, x[14:10]})) - $signed({8'b0, lz});
    e_r     = e_n + 12'(s_i);
    shift   = '0;
    ext     = '0;
    shifted = '0;
    sticky  = 1'b0;
    q       = '0;
    rnd     = 1'b0;
    qr      = '0;
    if (sig == '0) begin
      y_o = 16'h0000;
    end else if (e_r >= 12'sd31) begin
      y_o = 16'h7bff;
    end else if (e_r >= 12'sd1) begin
      y_o = {1'b0, e_r[4:0], nsig[9:0]};
    end else begin
      // Subnormal: value = nsig * 2^(e_r - 25); the result's unit is 2^-24, so shift
      // nsig right by 1 - e_r, rounding on the bits shifted out.
      shift = (e_r < -12'sd12) ? 5'd14 : 5'(12'sd1 - e_r);
      ext   = {nsig, 2'b00};
      shifted = ext >> shift;
      sticky  = 1'b0;
      for (int i = 0; i < 13; i++) begin
        if (i < 32'(shift) && ext[i]) begin
          sticky = 1'b1;
        end
      end
      // shifted = {q (11 bits), guard, round}; sticky covers the bits below.
      q   = shifted[12:2];
      rnd = shifted[1] && (shifted[0] || sticky || q[0]);
      qr  = {1'b0, q} + {11'b0, rnd};
      // qr <= 2^10 here; 2^10 packs as the smallest normal (exponent 1, fraction 0).
      y_o = {4'b0, qr};
    end
  end

endmodule : pm_fp16_pow2
