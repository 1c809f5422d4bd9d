// The photon gatherer top (pm_photon_gatherer, seed section 7.3.4) built with the processor TEST
// DOUBLE pm_pg_proc_double instead of pm_pg_processor: same ports; the queues, dispatch, shared
// cache and output arbiter are the real ones. Cycle model: PhotonGatherer<ProcDouble>.
module pm_photon_gatherer_double
  import pm_pkg::*;
  import pm_pg_pkg::*;
#(
  localparam int unsigned NumQ  = FG_QUEUES + 2,
  localparam int unsigned SelW  = $clog2(NumQ),
  localparam int unsigned LineW = CACHE_LINE_BYTES * 8,
  localparam int unsigned MshrCntW = $clog2(CACHE_BANKS * CACHE_MSHRS + 1)
) (
  input  logic                     clk_i,
  input  logic                     rst_ni,
  input  logic                     cfg_reorder_i,
  input  logic [PG_CFG_W-1:0]      cfg_i,
  input  logic                     fg_valid_i,
  output logic                     fg_ready_o,
  input  logic [RC_FG_HIT_W-1:0]   fg_i,
  input  logic                     tile_end_valid_i,
  output logic                     tile_end_ready_o,
  input  logic                     req_valid_i,
  output logic                     req_ready_o,
  input  logic [PG_REQ_W-1:0]      req_i,
  output logic                     res_valid_o,
  input  logic                     res_ready_i,
  output logic [PG_RES_W-1:0]      res_o,
  output logic                     mem_req_valid_o,
  input  logic                     mem_req_ready_i,
  output logic [31:0]              mem_req_addr_o,
  output logic [PG_MSHR_ID_W-1:0]  mem_req_id_o,
  input  logic                     mem_rsp_valid_i,
  input  logic [PG_MSHR_ID_W-1:0]  mem_rsp_id_i,
  input  logic [LineW-1:0]         mem_rsp_data_i,
  output logic [31:0]              hits_o,
  output logic [31:0]              misses_o,
  output logic [31:0]              bytes_o,
  output logic [NumQ*8-1:0]        counts_o,
  output logic                     sel_valid_o,
  output logic [SelW-1:0]          sel_o,
  output logic                     flush_o,
  output logic [PG_PROCESSORS-1:0] proc_busy_o,
  output logic [MshrCntW-1:0]      cache_mshrs_o
);

  pm_photon_gatherer #(.ProcDouble(1'b1)) u_gatherer (.*);

endmodule : pm_photon_gatherer_double
