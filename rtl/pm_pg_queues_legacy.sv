// pm_pg_queues (seed section 7.3.4) with the selector and tile-end policies it had before
// issue 10, kept for comparison (docs/gatherer.md, "Selector", "Tile end"): a caustic or
// IS/Ravg queue is re-selected away from after every pop while a hash queue holds a request
// (CisPreempt), and a tile-end marker closes the fg input until every hash queue is empty
// (TileFlush). Same ports as pm_pg_queues. Cycle model: PgQueues with QueuePolicy::LEGACY
// (model/src/hw/pg_queues.rs); lockstep test testbench/tests/pg_queues.rs.
module pm_pg_queues_legacy
  import pm_pkg::*;
#(
  localparam int unsigned JobW = (RC_FG_HIT_W > PG_REQ_W) ? RC_FG_HIT_W : PG_REQ_W,
  localparam int unsigned NumQ = FG_QUEUES + 2,
  localparam int unsigned SelW = $clog2(NumQ),
  localparam int unsigned CntW = 8
) (
  input  logic                   clk_i,
  input  logic                   rst_ni,
  input  logic                   cfg_reorder_i,
  input  logic                   fg_valid_i,
  output logic                   fg_ready_o,
  input  logic [RC_FG_HIT_W-1:0] fg_i,
  input  logic                   req_valid_i,
  output logic                   req_ready_o,
  input  logic [PG_REQ_W-1:0]    req_i,
  input  logic                   tile_end_valid_i,
  output logic                   tile_end_ready_o,
  output logic                   job_valid_o,
  input  logic                   job_ready_i,
  output logic [1:0]             job_kind_o,
  output logic [JobW-1:0]        job_bits_o,
  output logic [NumQ*CntW-1:0]   counts_o,
  output logic                   sel_valid_o,
  output logic [SelW-1:0]        sel_o,
  output logic                   flush_o
);

  pm_pg_queues #(
    .CisPreempt(1'b1),
    .TileFlush (1'b1)
  ) u_queues (
    .clk_i, .rst_ni, .cfg_reorder_i,
    .fg_valid_i, .fg_ready_o, .fg_i,
    .req_valid_i, .req_ready_o, .req_i,
    .tile_end_valid_i, .tile_end_ready_o,
    .job_valid_o, .job_ready_i, .job_kind_o, .job_bits_o,
    .counts_o, .sel_valid_o, .sel_o, .flush_o
  );

endmodule : pm_pg_queues_legacy
