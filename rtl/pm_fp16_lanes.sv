// Lanes of the fp16 adder and multiplier side by side, combinational, so that the vector
// runner and the exhaustive checks evaluate several operand pairs per Verilator eval.
module pm_fp16_lanes #(
  parameter int unsigned Lanes = 8
) (
  input  logic [16*Lanes-1:0] a_i,
  input  logic [16*Lanes-1:0] b_i,
  output logic [16*Lanes-1:0] sum_o,
  output logic [16*Lanes-1:0] prod_o
);

  for (genvar l = 0; l < Lanes; l++) begin : g_lane
    pm_fp16_add u_add (
      .a_i   (a_i[16*l +: 16]),
      .b_i   (b_i[16*l +: 16]),
      .sum_o (sum_o[16*l +: 16])
    );
    pm_fp16_mul u_mul (
      .a_i    (a_i[16*l +: 16]),
      .b_i    (b_i[16*l +: 16]),
      .prod_o (prod_o[16*l +: 16])
    );
  end

endmodule : pm_fp16_lanes
