// Combinational IEEE 754 binary16 (fp16) adder.
//
// Models the photon-mapping accelerator's fp16 addition: the exact sum of the
// two operands rounded once to binary16. Rounding rules are those of
// docs/formats.md ("fp16" section):
//   - round to nearest, ties to even; subnormal inputs and outputs are fully
//     supported (no flush to zero), overflow rounds to +-infinity;
//   - every NaN result is the canonical quiet NaN 16'h7E00 (NaN operand or
//     inf + (-inf)), regardless of operand payloads or signs;
//   - x + (-x) = +0, (-0) + (-0) = -0, (+0) + (-0) = +0.
// No exception flags are produced.
//
// Datapath: unpack -> order by magnitude -> align the smaller operand (right
// shift with sticky) -> add/subtract -> normalise (leading-zero count, shift
// limited by the exponent so subnormals fall out naturally) -> round (RNE on
// guard/round/sticky) -> pack.

module pm_fp16_add (
  input  logic [15:0] a_i,
  input  logic [15:0] b_i,
  output logic [15:0] sum_o
);

  localparam logic [15:0] CanonicalNan = 16'h7E00;
  localparam logic [14:0] InfMagnitude = 15'h7C00;

  // Leading-zero count of a 14-bit value (14 when the value is zero).
  function automatic logic [3:0] lzc14(input logic [13:0] val);
    logic [3:0] cnt;
    logic       found;
    cnt   = 4'd14;
    found = 1'b0;
    for (int i = 13; i >= 0; i--) begin
      if (!found && val[i]) begin
        cnt   = 4'(13 - i);
        found = 1'b1;
      end
    end
    return cnt;
  endfunction

  ////////////
  // Unpack //
  ////////////

  logic        a_sign, b_sign;
  logic [4:0]  a_exp, b_exp;
  logic [9:0]  a_frac, b_frac;
  logic        a_nan, b_nan, a_inf, b_inf;
  // Effective exponent (subnormals behave as exponent 1 without hidden bit)
  // and significand including the hidden bit.
  logic [4:0]  a_exp_eff, b_exp_eff;
  logic [10:0] a_mant, b_mant;

  always_comb begin
    a_sign    = a_i[15];
    b_sign    = b_i[15];
    a_exp     = a_i[14:10];
    b_exp     = b_i[14:10];
    a_frac    = a_i[9:0];
    b_frac    = b_i[9:0];
    a_nan     = (a_exp == 5'h1F) && (a_frac != '0);
    b_nan     = (b_exp == 5'h1F) && (b_frac != '0);
    a_inf     = (a_exp == 5'h1F) && (a_frac == '0);
    b_inf     = (b_exp == 5'h1F) && (b_frac == '0);
    a_exp_eff = (a_exp == '0) ? 5'd1 : a_exp;
    b_exp_eff = (b_exp == '0) ? 5'd1 : b_exp;
    a_mant    = {(a_exp != '0), a_frac};
    b_mant    = {(b_exp != '0), b_frac};
  end

  //////////////////////////
  // Order by magnitude   //
  //////////////////////////

  // The encoding is monotonic in magnitude, so comparing {exp, frac} picks
  // the larger operand; the result sign is then the larger operand's sign.
  logic        swap;
  logic        big_sign;
  logic [4:0]  big_exp, small_exp;
  logic [10:0] big_mant, small_mant;
  logic        eff_sub;

  always_comb begin
    swap       = (b_i[14:0] > a_i[14:0]);
    big_sign   = swap ? b_sign    : a_sign;
    big_exp    = swap ? b_exp_eff : a_exp_eff;
    small_exp  = swap ? a_exp_eff : b_exp_eff;
    big_mant   = swap ? b_mant    : a_mant;
    small_mant = swap ? a_mant    : b_mant;
    eff_sub    = a_sign ^ b_sign;
  end

  ///////////
  // Align //
  ///////////

  // Three extra low bits (guard, round, sticky) suffice: when the exponent
  // difference is 2 or more, at most one left shift follows a subtraction, and
  // everything shifted below the sticky position is ORed into it.
  logic [4:0]  exp_diff;
  logic [3:0]  align_shamt;
  logic [27:0] small_shifted;
  logic        align_sticky;
  logic [13:0] small_aligned;

  always_comb begin
    exp_diff      = big_exp - small_exp;
    // Any difference of 14 or more moves the whole significand into sticky.
    align_shamt   = (exp_diff > 5'd14) ? 4'd14 : exp_diff[3:0];
    small_shifted = {small_mant, 3'b000, 14'b0} >> align_shamt;
    align_sticky  = |small_shifted[13:0];
    small_aligned = {small_shifted[27:15], small_shifted[14] | align_sticky};
  end

  //////////////////////
  // Add / subtract   //
  //////////////////////

  logic [14:0] mant_sum;

  always_comb begin
    if (eff_sub) begin
      // big >= small, so this never goes negative.
      mant_sum = {1'b0, big_mant, 3'b000} - {1'b0, small_aligned};
    end else begin
      mant_sum = {1'b0, big_mant, 3'b000} + {1'b0, small_aligned};
    end
  end

  ///////////////
  // Normalise //
  ///////////////

  // norm_mant[13] is the hidden bit, [12:3] the fraction, [2] guard,
  // [1] round, [0] sticky.
  logic [3:0]  lz_cnt;
  logic [3:0]  norm_shamt;
  logic [13:0] norm_mant;
  logic [5:0]  norm_exp;

  always_comb begin
    lz_cnt     = lzc14(mant_sum[13:0]);
    norm_shamt = 4'd0;
    if (mant_sum[14]) begin
      // Carry out of the addition: shift right by one, keep the lost bit.
      norm_mant = {mant_sum[14:2], mant_sum[1] | mant_sum[0]};
      norm_exp  = {1'b0, big_exp} + 6'd1;
    end else begin
      // Do not shift below the minimum exponent: the result is then a
      // subnormal (hidden bit 0) with exponent 1.
      norm_shamt = ({1'b0, lz_cnt} < big_exp) ? lz_cnt : 4'(big_exp - 5'd1);
      norm_mant  = mant_sum[13:0] << norm_shamt;
      norm_exp   = {1'b0, big_exp} - {2'b00, norm_shamt};
    end
  end

  ///////////////////
  // Round & pack  //
  ///////////////////

  logic        round_up;
  logic [15:0] rounded_mag;

  always_comb begin
    round_up = norm_mant[2] & (norm_mant[1] | norm_mant[0] | norm_mant[3]);
    // Adding the significand (with hidden bit) on top of (exponent - 1) makes
    // the hidden bit carry into the exponent field, so a subnormal gets
    // exponent field 0 and a rounding carry moves into the next binade (or
    // into infinity) without special cases.
    rounded_mag = {1'b0, 5'(norm_exp - 6'd1), 10'b0} + {5'b0, norm_mant[13:3]} +
                  {15'b0, round_up};
  end

  ////////////
  // Output //
  ////////////

  always_comb begin
    if (a_nan || b_nan || (a_inf && b_inf && eff_sub)) begin
      sum_o = CanonicalNan;
    end else if (a_inf) begin
      sum_o = a_i;
    end else if (b_inf) begin
      sum_o = b_i;
    end else if (mant_sum == '0) begin
      // Exact zero: -0 only when both operands are negative (-0 + -0);
      // x + (-x) and +0 + -0 give +0.
      sum_o = {a_sign & b_sign, 15'b0};
    end else if (rounded_mag >= {1'b0, InfMagnitude}) begin
      sum_o = {big_sign, InfMagnitude};
    end else begin
      sum_o = {big_sign, rounded_mag[14:0]};
    end
  end

endmodule
