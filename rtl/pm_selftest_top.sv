// Self-test top for the lockstep harness (`pmsim selftest`): a 128-slot pm_fifo (the photon
// gatherer's queue geometry) carrying pairs of binary16 operands into the fp16 adder and
// multiplier, and the packet loopback of every packet of Tables 7.2-7.6.
module pm_selftest_top
  import pm_pkg::*;
(
  input  logic             clk_i,
  input  logic             rst_ni,
  // Operand pairs {b, a}, a in the low half.
  input  logic             in_valid_i,
  output logic             in_ready_o,
  input  logic [31:0]      in_data_i,
  // a + b and a * b of the FIFO's head.
  output logic             out_valid_o,
  input  logic             out_ready_i,
  output fp16_t            out_sum_o,
  output fp16_t            out_prod_o,
  output logic [7:0]       fifo_count_o,
  // Packet loopback.
  input  rc_eye_result_t   rc_eye_result_i,
  output rc_eye_result_t   rc_eye_result_o,
  input  rc_fg_hit_t       rc_fg_hit_i,
  output rc_fg_hit_t       rc_fg_hit_o,
  input  ctrl_pg_caustic_t ctrl_pg_caustic_i,
  output ctrl_pg_caustic_t ctrl_pg_caustic_o,
  input  ctrl_pg_is_ravg_t ctrl_pg_is_ravg_i,
  output ctrl_pg_is_ravg_t ctrl_pg_is_ravg_o,
  input  ctrl_fg_ray_t     ctrl_fg_ray_i,
  output ctrl_fg_ray_t     ctrl_fg_ray_o,
  input  pg_res_fg_t       pg_res_fg_i,
  output pg_res_fg_t       pg_res_fg_o,
  input  pg_res_caustic_t  pg_res_caustic_i,
  output pg_res_caustic_t  pg_res_caustic_o,
  input  pg_res_is_ravg_t  pg_res_is_ravg_i,
  output pg_res_is_ravg_t  pg_res_is_ravg_o
);

  logic [31:0] head;

  pm_fifo #(
    .Width (32),
    .Depth (QUEUE_SLOTS)
  ) u_fifo (
    .clk_i,
    .rst_ni,
    .valid_i (in_valid_i),
    .ready_o (in_ready_o),
    .data_i  (in_data_i),
    .valid_o (out_valid_o),
    .ready_i (out_ready_i),
    .data_o  (head),
    .count_o (fifo_count_o)
  );

  pm_fp16_add u_add (
    .a_i   (head[15:0]),
    .b_i   (head[31:16]),
    .sum_o (out_sum_o)
  );

  pm_fp16_mul u_mul (
    .a_i    (head[15:0]),
    .b_i    (head[31:16]),
    .prod_o (out_prod_o)
  );

  pm_packet_loopback u_loopback (
    .clk_i,
    .rst_ni,
    .rc_eye_result_i,
    .rc_eye_result_o,
    .rc_fg_hit_i,
    .rc_fg_hit_o,
    .ctrl_pg_caustic_i,
    .ctrl_pg_caustic_o,
    .ctrl_pg_is_ravg_i,
    .ctrl_pg_is_ravg_o,
    .ctrl_fg_ray_i,
    .ctrl_fg_ray_o,
    .pg_res_fg_i,
    .pg_res_fg_o,
    .pg_res_caustic_i,
    .pg_res_caustic_o,
    .pg_res_is_ravg_i,
    .pg_res_is_ravg_o
  );

endmodule : pm_selftest_top
