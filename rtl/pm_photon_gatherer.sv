// The photon gatherer (seed section 7.3.4, Figure 7.3): request queues and selector
// (pm_pg_queues), dispatch of the selected queue's jobs to NumProc (1 to 16) photon processors
// (round robin over the ready ones), the processors' shared non-blocking cache (pm_pg_cache,
// one tagged record port per processor) in front of the photon-map memory's tagged line port,
// and a round-robin output arbiter onto one Table 7.6 result port. Cycle model:
// pm_model::hw::photon_gatherer::PhotonGatherer (model/src/hw/photon_gatherer.rs, generic over
// the processor model); stimulus testbench/src/stim/photon_gatherer.rs; tests
// testbench/tests/photon_gatherer*.rs.
//
// Timing: every output is a function of registers except the ready outputs (fg_ready_o depends
// on fg_i's hash, as pm_pg_queues states) and res_valid_o/res_o (the output arbiter's grant of
// the processors' registered results). The memory may answer in any order, one line per cycle,
// never before the cycle after it took the request; its answers have no ready.
// Until the pipelined processor lands each processor has one read outstanding, tagged 0.
//
// ProcDouble = 0 (default) instantiates the photon processors pm_pg_processor; ProcDouble = 1
// instantiates pm_pg_proc_double, a TEST DOUBLE declaring the processor's ports (see that file), used
// by pm_photon_gatherer_double to test the rest of the gatherer on its own.
`include "pm_assert.svh"

module pm_photon_gatherer
  import pm_pkg::*;
  import pm_pg_pkg::*;
#(
  parameter int unsigned NumProc    = PG_PROCESSORS,
  parameter bit          ProcDouble = 1'b0,
  localparam int unsigned JobW      = (RC_FG_HIT_W > PG_REQ_W) ? RC_FG_HIT_W : PG_REQ_W,
  localparam int unsigned NumQ      = FG_QUEUES + 2,
  localparam int unsigned SelW      = $clog2(NumQ),
  localparam int unsigned LineW     = CACHE_LINE_BYTES * 8,
  localparam int unsigned IdxW      = (NumProc > 1) ? $clog2(NumProc) : 1,
  localparam int unsigned MemIdW    = PG_MSHR_ID_W,
  localparam int unsigned MshrCntW  = $clog2(CACHE_BANKS * CACHE_MSHRS + 1)
) (
  input  logic                   clk_i,
  input  logic                   rst_ni,
  input  logic                   cfg_reorder_i,
  // Static configuration of the processors (pg_cfg_t: the maps' bases, k, radii, scales).
  input  logic [PG_CFG_W-1:0]    cfg_i,
  // Final-gather hits (Table 7.3) and their end-of-tile marker.
  input  logic                   fg_valid_i,
  output logic                   fg_ready_o,
  input  logic [RC_FG_HIT_W-1:0] fg_i,
  input  logic                   tile_end_valid_i,
  output logic                   tile_end_ready_o,
  // Caustic and IS/Ravg requests (Table 7.4 bus).
  input  logic                   req_valid_i,
  output logic                   req_ready_o,
  input  logic [PG_REQ_W-1:0]    req_i,
  // Results (Table 7.6 bus).
  output logic                   res_valid_o,
  input  logic                   res_ready_i,
  output logic [PG_RES_W-1:0]    res_o,
  // Photon-map memory: tagged line fetches (the tag is the cache's MSHR index).
  output logic                   mem_req_valid_o,
  input  logic                   mem_req_ready_i,
  output logic [31:0]            mem_req_addr_o,
  output logic [MemIdW-1:0]      mem_req_id_o,
  input  logic                   mem_rsp_valid_i,
  input  logic [MemIdW-1:0]      mem_rsp_id_i,
  input  logic [LineW-1:0]       mem_rsp_data_i,
  // Counters and state, for reports and the watchdog.
  output logic [31:0]            hits_o,
  output logic [31:0]            misses_o,
  output logic [31:0]            bytes_o,
  output logic [NumQ*8-1:0]      counts_o,
  output logic                   sel_valid_o,
  output logic [SelW-1:0]        sel_o,
  output logic                   flush_o,
  output logic [NumProc-1:0]     proc_busy_o,
  output logic [MshrCntW-1:0]    cache_mshrs_o
);

  // Queues and selector.
  logic            job_valid, job_ready;
  logic [1:0]      job_kind;
  logic [JobW-1:0] job_bits;
  pm_pg_queues u_queues (
    .clk_i, .rst_ni, .cfg_reorder_i,
    .fg_valid_i, .fg_ready_o, .fg_i,
    .req_valid_i, .req_ready_o, .req_i,
    .tile_end_valid_i, .tile_end_ready_o,
    .job_valid_o(job_valid), .job_ready_i(job_ready),
    .job_kind_o(job_kind), .job_bits_o(job_bits),
    .counts_o, .sel_valid_o, .sel_o, .flush_o
  );

  // Dispatch: the job goes to a ready processor, round robin.
  logic [NumProc-1:0]  p_job_ready, p_job_valid;
  logic                disp_valid;
  /* verilator lint_off UNUSEDSIGNAL */
  logic [IdxW-1:0]     disp_idx;  // the one-hot grant is used instead
  /* verilator lint_on UNUSEDSIGNAL */
  pm_rr_arbiter #(.N(NumProc)) u_dispatch (
    .clk_i, .rst_ni,
    .req_i(job_valid ? p_job_ready : '0),
    .ack_i(disp_valid),
    .gnt_o(p_job_valid),
    .valid_o(disp_valid),
    .idx_o(disp_idx)
  );
  assign job_ready = disp_valid;

  // Processors.
  logic [NumProc-1:0]         p_mreq_valid, p_mreq_ready, p_mrsp_valid;
  logic [NumProc*32-1:0]      p_mreq_addr;
  logic [NumProc*128-1:0]     p_mrsp_data;
  logic [NumProc*PG_MEM_ID_W-1:0] p_mreq_id, p_mrsp_id;
  logic [NumProc-1:0]         p_res_valid, p_res_ready;
  logic [PG_RES_W-1:0]        p_res [NumProc];

  for (genvar p = 0; p < NumProc; p++) begin : g_proc
    // The two processor modules declare the same ports and are wired alike.
    if (ProcDouble) begin : g_double
      pm_pg_proc_double u_proc (
        .clk_i, .rst_ni, .cfg_i(pg_cfg_t'(cfg_i)),
        .job_valid_i(p_job_valid[p]), .job_ready_o(p_job_ready[p]),
        .job_kind_i(job_kind), .job_bits_i(job_bits),
        .mem_req_valid_o(p_mreq_valid[p]), .mem_req_ready_i(p_mreq_ready[p]),
        .mem_req_addr_o(p_mreq_addr[p*32 +: 32]),
        .mem_req_id_o(p_mreq_id[p*PG_MEM_ID_W +: PG_MEM_ID_W]),
        .mem_rsp_valid_i(p_mrsp_valid[p]), .mem_rsp_id_i(p_mrsp_id[p*PG_MEM_ID_W +: PG_MEM_ID_W]),
        .mem_rsp_data_i(p_mrsp_data[p*128 +: 128]),
        .res_valid_o(p_res_valid[p]), .res_ready_i(p_res_ready[p]), .res_o(p_res[p]),
        .busy_o(proc_busy_o[p])
      );
    end else begin : g_real
      pm_pg_processor u_proc (
        .clk_i, .rst_ni, .cfg_i(pg_cfg_t'(cfg_i)),
        .job_valid_i(p_job_valid[p]), .job_ready_o(p_job_ready[p]),
        .job_kind_i(job_kind), .job_bits_i(job_bits),
        .mem_req_valid_o(p_mreq_valid[p]), .mem_req_ready_i(p_mreq_ready[p]),
        .mem_req_addr_o(p_mreq_addr[p*32 +: 32]),
        .mem_req_id_o(p_mreq_id[p*PG_MEM_ID_W +: PG_MEM_ID_W]),
        .mem_rsp_valid_i(p_mrsp_valid[p]), .mem_rsp_id_i(p_mrsp_id[p*PG_MEM_ID_W +: PG_MEM_ID_W]),
        .mem_rsp_data_i(p_mrsp_data[p*128 +: 128]),
        .res_valid_o(p_res_valid[p]), .res_ready_i(p_res_ready[p]), .res_o(p_res[p]),
        .busy_o(proc_busy_o[p])
      );
    end
  end

  // Shared cache.
  /* verilator lint_off UNUSEDSIGNAL */
  logic [31:0] merges;  // not an output of the top
  /* verilator lint_on UNUSEDSIGNAL */
  pm_pg_cache #(.NumPorts(NumProc)) u_cache (
    .clk_i, .rst_ni,
    .req_valid_i(p_mreq_valid), .req_ready_o(p_mreq_ready), .req_addr_i(p_mreq_addr),
    .req_id_i(p_mreq_id),
    .rsp_valid_o(p_mrsp_valid), .rsp_id_o(p_mrsp_id), .rsp_data_o(p_mrsp_data),
    .mem_req_valid_o, .mem_req_ready_i, .mem_req_addr_o, .mem_req_id_o,
    .mem_rsp_valid_i, .mem_rsp_id_i, .mem_rsp_data_i,
    .hits_o, .misses_o, .merges_o(merges), .bytes_o, .mshrs_o(cache_mshrs_o)
  );

  // Results: round robin with lock-in onto the single output.
  logic [NumProc-1:0] out_gnt;
  logic               out_valid;
  logic [IdxW-1:0]    out_idx;
  pm_rr_arbiter #(.N(NumProc)) u_out_arb (
    .clk_i, .rst_ni,
    .req_i(p_res_valid),
    .ack_i(out_valid && res_ready_i),
    .gnt_o(out_gnt),
    .valid_o(out_valid),
    .idx_o(out_idx)
  );
  assign res_valid_o = out_valid;
  assign res_o       = out_valid ? p_res[out_idx] : '0;
  assign p_res_ready = res_ready_i ? out_gnt : '0;

`ifndef SYNTHESIS
  `ASSERT(a_one_dispatch,
      $onehot0(p_job_valid & p_job_ready))
  `ASSERT(a_res_stable,
      (res_valid_o && !res_ready_i) |=> (res_valid_o && $stable(res_o)))
  `ASSERT(a_mem_req_stable,
      (mem_req_valid_o && !mem_req_ready_i) |=>
        (mem_req_valid_o && $stable(mem_req_addr_o) && $stable(mem_req_id_o)))
`endif

endmodule : pm_photon_gatherer
