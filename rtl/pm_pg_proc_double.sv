// TEST DOUBLE of the photon processor (NOT the processor of seed section 7.3.4; that one is
// pm_pg_processor, built separately). It declares exactly the processor's ports (cfg_i and
// mem_rsp_id_i unused, mem_req_id_o tied to 0: one read outstanding) and has a
// trivially checkable behaviour, so that the rest of the photon gatherer (queues, dispatch,
// shared cache, output arbiter) can be run in lockstep before the real processor exists.
// Cycle model and golden answers: pm_model::hw::pg_proc_double (model/src/hw/pg_proc_double.rs).
//
// Per job: n = 1 + job_bits[4:1] record reads, read i at
//   base(kind) + cell * 1024 + ((job_bits[14:9] + 5 i) mod 64) * 16
// where cell = the 12-bit y (final gather, bits 57:10) or x (Table 7.4, bits 57:10) cell
// {z[15:12], y[15:12], x[15:12]} and base = 0 (final gather, IS/Ravg) or 1 << 24 (caustic).
// One read at a time. The result (pg_res bus, 539 bits): tag (bit 0), type = kind (2:1), xo_yo
// (10:3), the XOR of all records read (138:11), n (142:139), zero above.
`include "pm_assert.svh"

module pm_pg_proc_double
  import pm_pkg::*;
  import pm_pg_pkg::*;
(
  input  logic                   clk_i,
  input  logic                   rst_ni,
  input  pg_cfg_t                cfg_i,
  input  logic                   job_valid_i,
  output logic                   job_ready_o,
  input  logic [1:0]             job_kind_i,
  input  logic [JOB_W-1:0]       job_bits_i,
  output logic                   mem_req_valid_o,
  input  logic                   mem_req_ready_i,
  output logic [31:0]            mem_req_addr_o,
  output logic [PG_MEM_ID_W-1:0] mem_req_id_o,
  input  logic                   mem_rsp_valid_i,
  input  logic [PG_MEM_ID_W-1:0] mem_rsp_id_i,
  input  logic [127:0]           mem_rsp_data_i,
  output logic                   res_valid_o,
  input  logic                   res_ready_i,
  output logic [PG_RES_W-1:0]    res_o,
  output logic                   busy_o
);

  typedef enum logic [1:0] {
    PIdle = 2'd0,
    PReq  = 2'd1,
    PWait = 2'd2,
    PRes  = 2'd3
  } pstate_e;

  pstate_e      state_q, state_d;
  logic [1:0]   kind_q, kind_d;
  logic         tag_q, tag_d;
  logic [7:0]   xo_yo_q, xo_yo_d;
  logic [11:0]  cell_q, cell_d;
  logic [5:0]   start_q, start_d;
  logic [4:0]   n_q, n_d, i_q, i_d;
  logic [127:0] acc_q, acc_d;

  /* verilator lint_off UNUSEDSIGNAL */
  logic [47:0] pos;  // only the cell bits are used
  /* verilator lint_on UNUSEDSIGNAL */
  assign pos = job_bits_i[57:10];

  always_comb begin
    state_d = state_q;
    kind_d  = kind_q;
    tag_d   = tag_q;
    xo_yo_d = xo_yo_q;
    cell_d  = cell_q;
    start_d = start_q;
    n_d     = n_q;
    i_d     = i_q;
    acc_d   = acc_q;
    unique case (state_q)
      PIdle: begin
        if (job_valid_i) begin
          kind_d  = job_kind_i;
          tag_d   = job_bits_i[0];
          xo_yo_d = (job_kind_i == 2'd0) ? job_bits_i[8:1] : job_bits_i[9:2];
          cell_d  = {pos[47:44], pos[31:28], pos[15:12]};
          start_d = job_bits_i[14:9];
          n_d     = 5'd1 + 5'(job_bits_i[4:1]);
          i_d     = '0;
          acc_d   = '0;
          state_d = PReq;
        end
      end
      PReq: begin
        if (mem_req_ready_i) begin
          state_d = PWait;
        end
      end
      PWait: begin
        if (mem_rsp_valid_i) begin
          acc_d = acc_q ^ mem_rsp_data_i;
          i_d   = i_q + 1'b1;
          state_d = (i_q + 1'b1 == n_q) ? PRes : PReq;
        end
      end
      PRes: begin
        if (res_ready_i) begin
          state_d = PIdle;
        end
      end
      default: state_d = PIdle;
    endcase
  end

  always_ff @(posedge clk_i or negedge rst_ni) begin
    if (!rst_ni) begin
      state_q <= PIdle;
      kind_q  <= '0;
      tag_q   <= 1'b0;
      xo_yo_q <= '0;
      cell_q  <= '0;
      start_q <= '0;
      n_q     <= '0;
      i_q     <= '0;
      acc_q   <= '0;
    end else begin
      state_q <= state_d;
      kind_q  <= kind_d;
      tag_q   <= tag_d;
      xo_yo_q <= xo_yo_d;
      cell_q  <= cell_d;
      start_q <= start_d;
      n_q     <= n_d;
      i_q     <= i_d;
      acc_q   <= acc_d;
    end
  end

  logic [5:0] slot;
  assign slot = start_q + 6'(5 * i_q);

  assign job_ready_o     = (state_q == PIdle);
  assign busy_o          = (state_q != PIdle);
  assign mem_req_valid_o = (state_q == PReq);
  assign mem_req_addr_o  = (state_q != PReq) ? '0 :
                           ((kind_q == 2'd1) ? 32'h0100_0000 : 32'h0)
                           + {10'd0, cell_q, slot, 4'd0};
  assign mem_req_id_o    = '0;  // one read outstanding: tag 0
  assign res_valid_o     = (state_q == PRes);
  assign res_o           = (state_q != PRes) ? '0 :
                           PG_RES_W'({n_q[3:0], acc_q, xo_yo_q, kind_q, tag_q});

  // The top-level bits of the job, the configuration and the response tag are not used by the
  // double (it has the processor's ports but needs none of these).
  /* verilator lint_off UNUSEDSIGNAL */
  logic unused;
  /* verilator lint_on UNUSEDSIGNAL */
  assign unused = ^{job_bits_i[JOB_W-1:58], n_q[4], cfg_i, mem_rsp_id_i};

`ifndef SYNTHESIS
  `ASSUME(a_rsp_expected,
      mem_rsp_valid_i |-> (state_q == PWait))
  `ASSERT(a_res_stable,
      (res_valid_o && !res_ready_i) |=> (res_valid_o && $stable(res_o)))
`endif

endmodule : pm_pg_proc_double
