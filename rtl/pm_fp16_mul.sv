// Combinational IEEE 754 binary16 (fp16) multiplier.
//
// Models the photon-mapping accelerator's fp16 multiplication: the exact
// product of the two operands rounded once to binary16. Rounding rules are
// those of docs/formats.md ("fp16" section):
//   - round to nearest, ties to even; subnormal inputs and outputs are fully
//     supported (no flush to zero, gradual underflow), overflow rounds to
//     +-infinity;
//   - every NaN result is the canonical quiet NaN 16'h7E00 (NaN operand or
//     0 * inf), regardless of operand payloads or signs;
//   - the product sign is the XOR of the operand signs, also for zeros,
//     underflow to zero and infinities.
// No exception flags are produced.
//
// Datapath: unpack -> 11x11 significand multiply -> normalise left with a
// leading-zero count (handles subnormal operands) -> denormalise right with
// sticky when the exponent is below the normal range -> round (RNE on
// guard/sticky) -> pack.

module pm_fp16_mul (
  input  logic [15:0] a_i,
  input  logic [15:0] b_i,
  output logic [15:0] prod_o
);

  localparam logic [15:0] CanonicalNan = 16'h7E00;
  localparam logic [14:0] InfMagnitude = 15'h7C00;

  // Leading-zero count of a 22-bit value (22 when the value is zero).
  function automatic logic [4:0] lzc22(input logic [21:0] val);
    logic [4:0] cnt;
    logic       found;
    cnt   = 5'd22;
    found = 1'b0;
    for (int i = 21; i >= 0; i--) begin
      if (!found && val[i]) begin
        cnt   = 5'(21 - i);
        found = 1'b1;
      end
    end
    return cnt;
  endfunction

  ////////////
  // Unpack //
  ////////////

  logic        prod_sign;
  logic [4:0]  a_exp, b_exp;
  logic [9:0]  a_frac, b_frac;
  logic        a_nan, b_nan, a_inf, b_inf, a_zero, b_zero;
  // Effective exponent (subnormals behave as exponent 1 without hidden bit)
  // and significand including the hidden bit.
  logic [4:0]  a_exp_eff, b_exp_eff;
  logic [10:0] a_mant, b_mant;

  always_comb begin
    prod_sign = a_i[15] ^ b_i[15];
    a_exp     = a_i[14:10];
    b_exp     = b_i[14:10];
    a_frac    = a_i[9:0];
    b_frac    = b_i[9:0];
    a_nan     = (a_exp == 5'h1F) && (a_frac != '0);
    b_nan     = (b_exp == 5'h1F) && (b_frac != '0);
    a_inf     = (a_exp == 5'h1F) && (a_frac == '0);
    b_inf     = (b_exp == 5'h1F) && (b_frac == '0);
    a_zero    = (a_i[14:0] == '0);
    b_zero    = (b_i[14:0] == '0);
    a_exp_eff = (a_exp == '0) ? 5'd1 : a_exp;
    b_exp_eff = (b_exp == '0) ? 5'd1 : b_exp;
    a_mant    = {(a_exp != '0), a_frac};
    b_mant    = {(b_exp != '0), b_frac};
  end

  //////////////
  // Multiply //
  //////////////

  // Exact 22-bit product; value = mant_prod * 2^(a_exp_eff + b_exp_eff - 50).
  logic [21:0] mant_prod;

  always_comb begin
    mant_prod = 22'(a_mant) * 22'(b_mant);
  end

  ///////////////
  // Normalise //
  ///////////////

  // After the left shift the leading one sits at bit 21 and the biased
  // exponent of the result is exp_sum - lz_cnt - 14. Keeping it as
  // "exp_sum versus lz_cnt + constant" avoids signed arithmetic.
  logic [4:0]  lz_cnt;
  logic [21:0] prod_norm;
  logic [6:0]  exp_sum;
  logic [6:0]  exp_floor;   // exp_sum at which the biased exponent is 1
  logic        exp_overflow;
  logic        exp_subnormal;
  logic [4:0]  exp_biased;  // valid when neither overflow nor subnormal

  always_comb begin
    lz_cnt        = lzc22(mant_prod);
    prod_norm     = mant_prod << lz_cnt;
    exp_sum       = {2'b00, a_exp_eff} + {2'b00, b_exp_eff};
    exp_floor     = {2'b00, lz_cnt} + 7'd15;
    // Biased exponent > 30 means at least 2^16: always infinity.
    exp_overflow  = (exp_sum > exp_floor + 7'd29);
    exp_subnormal = (exp_sum < exp_floor);
    exp_biased    = 5'(exp_sum - exp_floor + 7'd1);
  end

  /////////////////
  // Denormalise //
  /////////////////

  // Below the normal range shift right by (1 - biased exponent) with sticky,
  // so that the single rounding below also implements gradual underflow.
  logic [6:0]  denorm_dist;
  logic [4:0]  denorm_shamt;
  logic [43:0] prod_shifted;
  logic [21:0] prod_aligned;
  logic        denorm_sticky;
  logic [4:0]  res_exp;

  always_comb begin
    denorm_dist   = exp_floor - exp_sum;
    if (!exp_subnormal) begin
      denorm_shamt = 5'd0;
    end else if (denorm_dist >= 7'd22) begin
      // Shifting by 22 or more moves every bit into sticky.
      denorm_shamt = 5'd22;
    end else begin
      denorm_shamt = denorm_dist[4:0];
    end
    prod_shifted  = {prod_norm, 22'b0} >> denorm_shamt;
    prod_aligned  = prod_shifted[43:22];
    denorm_sticky = |prod_shifted[21:0];
    res_exp       = exp_subnormal ? 5'd1 : exp_biased;
  end

  ///////////////////
  // Round & pack  //
  ///////////////////

  // prod_aligned[21] is the hidden bit, [20:11] the fraction, [10] guard and
  // [9:0] plus denorm_sticky the sticky bits.
  logic        guard_bit;
  logic        sticky_bit;
  logic        round_up;
  logic [15:0] rounded_mag;

  always_comb begin
    guard_bit  = prod_aligned[10];
    sticky_bit = (|prod_aligned[9:0]) | denorm_sticky;
    round_up   = guard_bit & (sticky_bit | prod_aligned[11]);
    // Adding the significand (with hidden bit) on top of (exponent - 1) makes
    // the hidden bit carry into the exponent field, so a subnormal gets
    // exponent field 0 and a rounding carry moves into the next binade (or
    // from MAX into infinity) without special cases.
    rounded_mag = {1'b0, res_exp - 5'd1, 10'b0} + {5'b0, prod_aligned[21:11]} +
                  {15'b0, round_up};
  end

  ////////////
  // Output //
  ////////////

  always_comb begin
    if (a_nan || b_nan || (a_inf && b_zero) || (a_zero && b_inf)) begin
      prod_o = CanonicalNan;
    end else if (a_inf || b_inf) begin
      prod_o = {prod_sign, InfMagnitude};
    end else if (a_zero || b_zero) begin
      prod_o = {prod_sign, 15'b0};
    end else if (exp_overflow || (rounded_mag >= {1'b0, InfMagnitude})) begin
      prod_o = {prod_sign, InfMagnitude};
    end else begin
      prod_o = {prod_sign, rounded_mag[14:0]};
    end
  end

endmodule
