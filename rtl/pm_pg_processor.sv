// Photon processor of the photon gatherer (seed section 7.3.4, Figure 7.3; results of Table
// 7.6), pipelined and multithreaded: up to Threads gather jobs (final-gather hit of Table 7.3,
// caustic or IS/Ravg request of Table 7.4) in flight, each a hardware thread that walks the
// map's kd-tree heap depth first with at most one record read outstanding (the thread number
// is the read's tag on the memory port of PG_INTERFACES.md; responses may return in any order);
// the records of all threads share one check pipeline and one k-list insertion pipeline that
// accept one record per cycle, and one finish unit that turns a finished thread's sorted list
// into its result with the bit-exact datapath of docs/gatherer.md ("Datapath"). The
// micro-architecture, its timing and the figures are in docs/gatherer.md ("Processor"); the
// cycle model pm_model::hw::pg_processor::PgProcessor mirrors it register for register.
//
// Timing contract:
// - Every output is a function of registers only (no combinational path from any input).
// - Jobs: job_ready_o while some thread is free; a job is taken at a handshake edge by the
//   lowest free thread. The job word is stable until taken (SVA).
// - Memory: mem_req_valid_o/addr/id from a register, held until mem_req_ready_i. A response
//   (mem_rsp_valid_i, id, data) is always accepted, in any cycle after its request's handshake,
//   in any order across ids; at most one per cycle. Its id must be a thread whose read is
//   outstanding (SVA).
// - Results: res_valid_o/res_o from registers, held until res_ready_i; res_o is zero while not
//   valid. busy_o: some thread holds a job or the finish unit is working.
//
// Pipeline (one record or one list read-out op enters S0 per cycle; stages move every cycle):
//   S0  scheduler: a read-out op of the finish unit, else a thread whose response is buffered
//       (round robin); the record is read from the response buffer
//   S1  position differences and their squares, photon-direction sines and cosines (tables)
//   S2  dist2, photon direction, disc dot product; the splitting plane's delta^2
//   S3  front-facing dot product and the acceptance checks; the traversal step of the thread
//       (far child pushed unless already beyond the bound, near child -> REQ, else -> POP);
//       an accepted record enters the insertion pipeline with the thread's list count
//   I0..I7  the k-list in PG_LIST_BANKS bank memories of one PG_LIST_ROW-entry row per
//       thread: at bank b the row is read (issued one stage earlier), the new entry merged by a
//       row-wide compare, the row written back and its largest entry carried to bank b + 1;
//       the bank holding position k - 1 updates the thread's bound. A read-out op returns
//       bank b's row to the finish unit at stage I_b.
// Stack pops (one stack-memory read per cycle, round robin over popping threads) and the
// request register (round robin over threads with a node to read) work beside the pipeline.
`include "pm_assert.svh"

module pm_pg_processor
  import pm_pkg::*;
  import pm_pg_pkg::*;
#(
  parameter int unsigned Threads = PG_THREADS,
  localparam int unsigned ThW    = (Threads > 1) ? $clog2(Threads) : 1
) (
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

  localparam int unsigned Row     = PG_LIST_ROW;
  localparam int unsigned RowIW   = $clog2(PG_LIST_ROW);
  localparam int unsigned Banks   = PG_LIST_BANKS;
  localparam int unsigned SpW     = $clog2(STACK_DEPTH + 1);
  localparam int unsigned SIdxW   = $clog2(STACK_DEPTH);
  localparam int unsigned StkAW   = ThW + SIdxW;
  localparam int unsigned CntW    = $clog2(K_MAX + 1);
  localparam int unsigned RowW    = $clog2(Banks + 1);
  localparam int unsigned CellW   = (PG_CJ > 1) ? $clog2(PG_CJ) : 1;

  // List entry payload: {phi7, theta7, ravg, power.b, power.g, power.r}.
  typedef struct packed {
    logic [6:0]  dphi;
    logic [6:0]  dtheta;
    logic [15:0] ravg;
    logic [15:0] pb;
    logic [15:0] pg;
    logic [15:0] pr;
  } pay_t;

  // List entry: the key (dist2, node) and the payload.
  typedef struct packed {
    logic [33:0] d2;
    logic [31:0] node;
    pay_t        pay;
  } ent_t;
  localparam int unsigned EntW = $bits(ent_t);

  // Thread states.
  typedef enum logic [2:0] {
    ThFree  = 3'd0,  // no job
    ThSetup = 3'd1,  // query normal being computed
    ThReq   = 3'd2,  // th_node_q is to be read
    ThWait  = 3'd3,  // its read is outstanding, buffered or in S1..S3
    ThPop   = 3'd4,  // the next node comes from the stack
    ThPopW  = 3'd5,  // its stack read is in flight
    ThDone  = 3'd6,  // traversal over, waiting for the finish unit
    ThFin   = 3'd7   // the finish unit reads its list
  } th_e;

  // Finish unit states.
  typedef enum logic [3:0] {
    FIdle  = 4'd0,
    FWait  = 4'd1,   // until no op of the thread is left in the pipeline
    FLoad  = 4'd2,   // job word read from the job memory
    FFrame = 4'd3,   // IS/Ravg: the hemisphere frame
    FList  = 4'd4,   // read-out ops every 7 cycles, one list entry consumed per cycle
    FDrain = 4'd5,   // IS/Ravg: the energy-cell pipeline empties
    FR0    = 4'd6,   // radiance: leading one of r^2
    FR1    = 4'd7,   // reciprocal LUT, shift
    FR2    = 4'd8,   // P
    FR3    = 4'd9,   // T = S P
    FR4    = 4'd10,  // U = pow2(T, s)
    FR5    = 4'd11,  // L = U f_d
    FR6    = 4'd12,  // fp_part
    FR7    = 4'd13,  // e_part (final gather)
    FRes   = 4'd14
  } f_e;

  // The fields of a job word.
  typedef struct packed {
    logic        hit;
    logic        tag;
    pix_ofs_t    ofs;
    logic [47:0] x;      // {z, y, x}
    dir2_t       dir;
    logic [47:0] w_acc;  // {b, g, r}
    logic [47:0] f_d;    // {b, g, r}
    logic [15:0] w_ic;
  } job_t;

  function automatic job_t decode_job(input logic [JOB_W-1:0] bits, input logic [1:0] kind);
    rc_fg_hit_t       fg;
    /* verilator lint_off UNUSEDSIGNAL */
    ctrl_pg_caustic_t ca;  // omega_o and the type bits are not needed
    ctrl_pg_is_ravg_t is;
    /* verilator lint_on UNUSEDSIGNAL */
    job_t             j;
    fg = rc_fg_hit_t'(bits[RC_FG_HIT_W-1:0]);
    ca = ctrl_pg_caustic_t'(bits[CTRL_PG_CAUSTIC_W-1:0]);
    is = ctrl_pg_is_ravg_t'(bits[CTRL_PG_IS_RAVG_W-1:0]);
    j  = '0;
    case (kind)
      PG_JOB_FG: begin
        j.hit   = fg.hit;
        j.tag   = fg.tag;
        j.ofs   = fg.xo_yo;
        j.x     = {fg.y.z, fg.y.y, fg.y.x};
        j.dir   = fg.f_p.n;
        j.w_acc = {fg.w_acc.b, fg.w_acc.g, fg.w_acc.r};
        j.f_d   = {fg.f_p.f_d.b, fg.f_p.f_d.g, fg.f_p.f_d.r};
        j.w_ic  = fg.w_ic;
      end
      PG_JOB_CAUSTIC: begin
        j.hit   = 1'b1;
        j.tag   = ca.tag;
        j.ofs   = ca.xo_yo;
        j.x     = {ca.x.z, ca.x.y, ca.x.x};
        j.dir   = ca.f_p.n;
        j.w_acc = {ca.w_acc.b, ca.w_acc.g, ca.w_acc.r};
        j.f_d   = {ca.f_p.f_d.b, ca.f_p.f_d.g, ca.f_p.f_d.r};
      end
      default: begin
        j.hit = 1'b1;
        j.tag = is.tag;
        j.ofs = is.xo_yo;
        j.x   = {is.x.z, is.x.y, is.x.x};
        j.dir = is.n;
      end
    endcase
    return j;
  endfunction

  function automatic pg_map_cfg_t map_of(input pg_cfg_t c, input logic [1:0] kind);
    return (kind == PG_JOB_CAUSTIC) ? c.caustic : c.indirect;
  endfunction

  // Round robin: the first requester at or after ptr (0 if none): the lowest requester at
  // or after ptr if there is one, else the lowest (pointers are below Threads).
  function automatic logic [ThW-1:0] rr_pick(input logic [Threads-1:0] req,
                                             input logic [ThW-1:0] ptr);
    logic [Threads-1:0] at;
    logic [Threads-1:0] sel;
    logic [ThW-1:0]     w;
    at  = req & ({Threads{1'b1}} << ptr);
    sel = (at != '0) ? at : req;
    w   = '0;
    for (int k = Threads - 1; k >= 0; k--) begin
      if (sel[k]) begin
        w = ThW'(k);
      end
    end
    return w;
  endfunction

  function automatic logic [ThW-1:0] rr_next(input logic [ThW-1:0] w);
    return (32'(w) == Threads - 1) ? '0 : w + 1'b1;
  endfunction

  // A list key (dist2, node) below another.
  function automatic logic key_lt(input logic [33:0] ad2, input logic [31:0] anode,
                                  input logic [33:0] bd2, input logic [31:0] bnode);
    return (ad2 < bd2) || (ad2 == bd2 && anode < bnode);
  endfunction

  // The static configuration, registered once (no reset: it is loaded at every edge, the
  // reset's included, and must be stable from the cycle before the first job).
  pg_cfg_t cfg_q;
  always_ff @(posedge clk_i) begin
    cfg_q <= cfg_i;
  end

  ////////////////////////
  // Per-thread state   //
  ////////////////////////
  // Written per thread (the write ports in "Next-state logic", the registers in "Per-thread
  // registers"), never copied whole.
  th_e                th_state_q [Threads];
  logic [1:0]         th_kind_q  [Threads];
  logic [15:0]        th_qx_q    [Threads][3];
  logic signed [15:0] th_qn_q    [Threads][3];
  logic [31:0]        th_node_q  [Threads];
  logic [SpW-1:0]     th_sp_q    [Threads];
  logic [CntW-1:0]    th_cnt_q   [Threads];
  logic               th_full_q  [Threads];
  logic [33:0]        th_bd2_q   [Threads];

  // Per-thread bound: the k-th dist2 once k entries are held, else max_radius^2.
  function automatic logic [63:0] bound_of(input logic full, input logic [33:0] bd2,
                                           input logic [63:0] max_radius2);
    return full ? {30'b0, bd2} : max_radius2;
  endfunction

  //////////////
  // Memories //
  //////////////
  // Registered-read arrays in the style of pm_sram_1r1w (one write and one read per cycle,
  // read-first, contents without reset); written inline until that primitive is on main.
  logic             job_we, job_re;
  logic [ThW-1:0]   job_waddr, job_raddr;
  logic [JOB_W-1:0] job_mem_q [Threads];
  /* verilator lint_off UNUSEDSIGNAL */
  logic [JOB_W-1:0] job_rdata_q;  // fields outside the decoded ones are not needed
  /* verilator lint_on UNUSEDSIGNAL */

  logic             rsp_we, rsp_re;
  logic [ThW-1:0]   rsp_waddr, rsp_raddr;
  logic [127:0]     rsp_mem_q [Threads];
  logic [127:0]     rsp_rdata_q;

  logic             stk_we, stk_re;
  logic [StkAW-1:0] stk_waddr, stk_raddr;
  logic [63:0]      stk_wdata;
  logic [63:0]      stk_mem_q [Threads * STACK_DEPTH];
  logic [63:0]      stk_rdata_q;

  always_ff @(posedge clk_i) begin
    if (job_we) begin
      job_mem_q[job_waddr] <= job_bits_i;
    end
    if (job_re) begin
      job_rdata_q <= job_mem_q[job_raddr];
    end
  end

  always_ff @(posedge clk_i) begin
    if (rsp_we) begin
      rsp_mem_q[rsp_waddr] <= mem_rsp_data_i;
    end
    if (rsp_re) begin
      rsp_rdata_q <= rsp_mem_q[rsp_raddr];
    end
  end

  always_ff @(posedge clk_i) begin
    if (stk_we) begin
      stk_mem_q[stk_waddr] <= stk_wdata;
    end
    if (stk_re) begin
      stk_rdata_q <= stk_mem_q[stk_raddr];
    end
  end

  ///////////////////////
  // Job acceptance    //
  ///////////////////////
  logic [Threads-1:0] th_free;
  logic [ThW-1:0]     jsel;
  logic               job_take;
  // Partly used (the finish reads its fields again from the job memory; nodes and k of the
  // map config).
  /* verilator lint_off UNUSEDSIGNAL */
  job_t               jin;
  pg_map_cfg_t        jmc;
  /* verilator lint_on UNUSEDSIGNAL */
  logic               jzero;

  always_comb begin
    for (int t = 0; t < Threads; t++) begin
      th_free[t] = (th_state_q[t] == ThFree);
    end
    // The lowest free thread.
    jsel = '0;
    for (int t = Threads - 1; t >= 0; t--) begin
      if (th_free[t]) begin
        jsel = ThW'(t);
      end
    end
  end

  // (A separate process: job_ready_o must not appear to depend on job_valid_i.)
  always_comb begin
    job_take = job_valid_i && (th_free != '0);
    jin      = decode_job(job_bits_i, job_kind_i);
    jmc      = map_of(cfg_q, job_kind_i);
    jzero    = (job_kind_i == PG_JOB_FG && !jin.hit) || jmc.nodes == '0 || jmc.k == '0;
  end

  // Setup: the query normal from the sine ROM, once per job (two stages).
  logic               su1_v_q;
  logic [ThW-1:0]     su1_th_q;
  dir2_t              su1_dir_q;
  logic               su2_v_q;
  logic [ThW-1:0]     su2_th_q;
  logic signed [15:0] su2_sc_q [4];  // sin theta, cos theta, sin phi, cos phi
  logic signed [15:0] su1_sc [4];

  always_comb begin
    su1_sc[0] = sin_q14({1'b0, su1_dir_q.theta[15:4]});
    su1_sc[1] = cos_q14({1'b0, su1_dir_q.theta[15:4]});
    su1_sc[2] = sin_q14(su1_dir_q.phi[15:3]);
    su1_sc[3] = cos_q14(su1_dir_q.phi[15:3]);
  end

  //////////////////////
  // Request register //
  //////////////////////
  logic               rq_v_q, rq_v_d;
  logic [31:0]        rq_addr_q, rq_addr_d;
  logic [ThW-1:0]     rq_id_q, rq_id_d;
  logic [ThW-1:0]     rq_ptr_q, rq_ptr_d;
  logic [Threads-1:0] th_req;
  logic [ThW-1:0]     rq_w;
  logic               rq_load;
  /* verilator lint_off UNUSEDSIGNAL */
  pg_map_cfg_t        rq_mc;  // its base
  /* verilator lint_on UNUSEDSIGNAL */

  ///////////////////////////////
  // Response buffer, scheduler //
  ///////////////////////////////
  logic [Threads-1:0] rsp_full_q;
  logic [ThW-1:0]     sc_ptr_q, sc_ptr_d;
  logic [ThW-1:0]     sc_w;
  logic               sc_rec;

  // Read-out request of the finish unit (combinational from its registers).
  logic               ro_v;
  logic [RowW-1:0]    ro_row;

  ////////////////////
  // Check pipeline //
  ////////////////////
  logic               s1_v_q, s1_ro_q;
  logic [ThW-1:0]     s1_th_q;
  logic [RowW-1:0]    s1_row_q;

  logic               s2_v_q, s2_ro_q;
  logic [ThW-1:0]     s2_th_q;
  logic [RowW-1:0]    s2_row_q;
  logic [31:0]        s2_node_q;
  logic signed [16:0] s2_dd_q [3];
  logic [31:0]        s2_sq_q [3];
  logic signed [15:0] s2_psc_q [4];
  pay_t               s2_pay_q;
  logic [1:0]         s2_axis_q;

  logic               s3_v_q, s3_ro_q;
  logic [ThW-1:0]     s3_th_q;
  logic [RowW-1:0]    s3_row_q;
  logic [31:0]        s3_node_q;
  logic [33:0]        s3_d2_q;
  logic signed [15:0] s3_wq_q [3];
  logic [35:0]        s3_disc_q;
  logic [31:0]        s3_b2_q;
  logic               s3_nbit_q;
  logic [1:0]         s3_axis_q;
  pay_t               s3_pay_q;

  // S1: the buffered record against the thread's query position.
  logic [15:0]        s1_rp [3];
  logic signed [16:0] s1_dd [3];
  logic [31:0]        s1_sq [3];
  logic signed [15:0] s1_psc [4];
  pay_t               s1_pay;
  logic [31:0]        s1_node;
  logic [1:0]         s1_axis;

  always_comb begin
    s1_rp[0] = rsp_rdata_q[15:0];
    s1_rp[1] = rsp_rdata_q[31:16];
    s1_rp[2] = rsp_rdata_q[47:32];
    for (int a = 0; a < 3; a++) begin
      s1_dd[a] = $signed({1'b0, s1_rp[a]}) - $signed({1'b0, th_qx_q[s1_th_q][a]});
      s1_sq[a] = 32'($signed(34'(s1_dd[a])) * $signed(34'(s1_dd[a])));
    end
    s1_pay = '{dphi: rsp_rdata_q[127:121], dtheta: rsp_rdata_q[120:114],
               ravg: rsp_rdata_q[111:96], pb: rsp_rdata_q[95:80], pg: rsp_rdata_q[79:64],
               pr: rsp_rdata_q[63:48]};
    s1_psc[0] = PDIR_SIN_T[s1_pay.dtheta];
    s1_psc[1] = PDIR_COS_T[s1_pay.dtheta];
    s1_psc[2] = PDIR_SIN_P[s1_pay.dphi];
    s1_psc[3] = PDIR_COS_P[s1_pay.dphi];
    s1_axis = rsp_rdata_q[113:112];
    s1_node = th_node_q[s1_th_q];
  end

  // S2: dist2, the photon's direction, the disc dot product, the plane's delta^2.
  logic [33:0]        s2_d2;
  logic signed [15:0] s2_wq [3];
  logic signed [35:0] s2_disc_dot;
  logic [35:0]        s2_disc;
  logic [31:0]        s2_b2;
  logic               s2_nbit;

  always_comb begin
    s2_d2 = 34'(s2_sq_q[0]) + 34'(s2_sq_q[1]) + 34'(s2_sq_q[2]);
    s2_wq[0] = mul_q14(s2_psc_q[0], s2_psc_q[3]);
    s2_wq[1] = mul_q14(s2_psc_q[0], s2_psc_q[2]);
    s2_wq[2] = s2_psc_q[1];
    s2_disc_dot = 36'(s2_dd_q[0]) * 36'(th_qn_q[s2_th_q][0])
                + 36'(s2_dd_q[1]) * 36'(th_qn_q[s2_th_q][1])
                + 36'(s2_dd_q[2]) * 36'(th_qn_q[s2_th_q][2]);
    s2_disc = s2_disc_dot[35] ? 36'(-s2_disc_dot) : 36'(s2_disc_dot);
    // delta = x[axis] - p[axis] = -dd[axis]; the near child is 2 node + (delta > 0).
    case (s2_axis_q)
      2'd0:    begin s2_b2 = s2_sq_q[0]; s2_nbit = s2_dd_q[0] < 0; end
      2'd1:    begin s2_b2 = s2_sq_q[1]; s2_nbit = s2_dd_q[1] < 0; end
      2'd2:    begin s2_b2 = s2_sq_q[2]; s2_nbit = s2_dd_q[2] < 0; end
      default: begin s2_b2 = '0;         s2_nbit = 1'b0;          end
    endcase
  end

  // S3: acceptance and the traversal step.
  /* verilator lint_off UNUSEDSIGNAL */
  pg_map_cfg_t        s3_mc;  // the check limits and nodes
  /* verilator lint_on UNUSEDSIGNAL */
  logic signed [35:0] s3_ff_dot;
  logic               s3_acc;
  logic               s3_kids;
  logic [32:0]        s3_near, s3_far;
  logic               s3_near_ok, s3_far_ok, s3_push;
  logic [63:0]        s3_bound;
  logic               s3_rec;

  always_comb begin
    s3_rec     = s3_v_q && !s3_ro_q;
    // Only a record in S3 uses these (the insertion, the stack write, the thread's step), so
    // they are evaluated under s3_rec, with constant defaults (the simulation skips them
    // when S3 holds no record; the same registers).
    s3_mc      = '0;
    s3_ff_dot  = '0;
    s3_acc     = 1'b0;
    s3_kids    = 1'b0;
    s3_near    = '0;
    s3_far     = '0;
    s3_near_ok = 1'b0;
    s3_far_ok  = 1'b0;
    s3_bound   = '0;
    s3_push    = 1'b0;
    if (s3_rec) begin
      s3_mc      = map_of(cfg_q, th_kind_q[s3_th_q]);
      s3_ff_dot  = 36'(s3_wq_q[0]) * 36'(th_qn_q[s3_th_q][0])
                 + 36'(s3_wq_q[1]) * 36'(th_qn_q[s3_th_q][1])
                 + 36'(s3_wq_q[2]) * 36'(th_qn_q[s3_th_q][2]);
      s3_acc     = ({30'b0, s3_d2_q} <= s3_mc.max_radius2)
                && (!s3_mc.ff_en || s3_ff_dot < 0)
                && ({20'b0, s3_disc_q, 8'b0} <= s3_mc.disc_lim);
      s3_kids    = (s3_axis_q != 2'd3) && ({s3_node_q, 1'b0} <= {1'b0, s3_mc.nodes});
      s3_near    = {s3_node_q, s3_nbit_q};
      s3_far     = {s3_node_q, !s3_nbit_q};
      s3_near_ok = s3_kids && (s3_near <= {1'b0, s3_mc.nodes});
      s3_far_ok  = s3_kids && (s3_far <= {1'b0, s3_mc.nodes});
      s3_bound   = bound_of(th_full_q[s3_th_q], th_bd2_q[s3_th_q], s3_mc.max_radius2);
      // A far subtree already beyond the bound is never pushed (the bound only shrinks).
      s3_push    = s3_far_ok && ({32'b0, s3_b2_q} <= s3_bound);
    end
  end

  ////////////////
  // Stack pops //
  ////////////////
  logic               pk_v_q;
  logic [ThW-1:0]     pk_th_q;
  logic [ThW-1:0]     pop_ptr_q, pop_ptr_d;
  logic [Threads-1:0] th_popreq;
  logic [ThW-1:0]     pop_w;
  logic               pop_go;
  logic [63:0]        pk_bound;
  /* verilator lint_off UNUSEDSIGNAL */
  pg_map_cfg_t        pk_mc;  // its max_radius2
  /* verilator lint_on UNUSEDSIGNAL */

  assign pk_mc    = map_of(cfg_q, th_kind_q[pk_th_q]);
  assign pk_bound = bound_of(th_full_q[pk_th_q], th_bd2_q[pk_th_q], pk_mc.max_radius2);

  ///////////////////////////////
  // Insertion pipeline I0..I7 //
  ///////////////////////////////
  logic               iv_q   [Banks];
  logic               iro_q  [Banks];
  logic [ThW-1:0]     ith_q  [Banks];
  logic [RowW-1:0]    irow_q [Banks];
  ent_t               ic_q   [Banks];
  logic               icv_q  [Banks];
  logic [CntW-1:0]    icnt_q [Banks];

  // Stage outputs (towards stage b + 1) and bound updates.
  ent_t               nx_c   [Banks];
  logic               nx_cv  [Banks];
  logic               bupd   [Banks];
  logic [33:0]        bupd_d2 [Banks];
  // Bank b's read for the op entering stage b; the row a read-out op returns.
  logic               bank_re [Banks];
  logic [ThW-1:0]     bank_ra [Banks];
  logic               ro_hit  [Banks];
  pay_t               ro_pay  [Banks][Row];
  logic               ro_any;

  for (genvar b = 0; b < Banks; b++) begin : g_bank
    logic [Row*EntW-1:0] mem_q [Threads];
    logic [Row*EntW-1:0] rdata_q;
    logic [Row*EntW-1:0] wdata;
    logic                we;
    ent_t                e   [Row];
    ent_t                nw  [Row];
    logic                ev  [Row];
    logic                lt  [Row];
    /* verilator lint_off UNUSEDSIGNAL */
    pg_map_cfg_t         mc;  // its k
    /* verilator lint_on UNUSEDSIGNAL */
    logic [7:0]          kk;
    logic [RowIW-1:0]    kpos;
    ent_t                c_out;
    logic                cv_out, upd, hit;
    logic [33:0]         upd_d2;

    always_ff @(posedge clk_i) begin
      if (we) begin
        mem_q[ith_q[b]] <= wdata;
      end
      if (bank_re[b]) begin
        rdata_q <= mem_q[bank_ra[b]];
      end
    end

    always_comb begin
      mc   = map_of(cfg_q, th_kind_q[ith_q[b]]);
      kk   = mc.k - 8'd1;
      kpos = kk[RowIW-1:0];
      // Defaults for a bank without an op: nothing is written, the carry is the stage's own
      // entry, no bound update, no read-out. Only an op at this bank uses the row logic, so it
      // is evaluated under iv_q (the same registers; the simulation skips it when idle).
      e      = '{default: '0};
      nw     = '{default: '0};
      ev     = '{default: 1'b0};
      lt     = '{default: 1'b0};
      wdata  = '0;
      we     = 1'b0;
      c_out  = ic_q[b];
      cv_out = 1'b0;
      upd    = 1'b0;
      upd_d2 = '0;
      hit    = 1'b0;
      if (iv_q[b]) begin
        for (int i = 0; i < Row; i++) begin
          e[i]  = ent_t'(rdata_q[i*EntW +: EntW]);
          ev[i] = (32'(b * Row + i) < 32'(icnt_q[b]));
          lt[i] = ev[i] && key_lt(e[i].d2, e[i].node, ic_q[b].d2, ic_q[b].node);
        end
        // Insertion at the first position whose entry is not below the new key; the entries
        // from there on move up one place, the row's last entry is carried to the next bank.
        nw[0] = lt[0] ? e[0] : ic_q[b];
        for (int i = 1; i < Row; i++) begin
          if (lt[i]) begin
            nw[i] = e[i];
          end else if (lt[i-1]) begin
            nw[i] = ic_q[b];
          end else begin
            nw[i] = e[i-1];
          end
        end
        for (int i = 0; i < Row; i++) begin
          wdata[i*EntW +: EntW] = nw[i];
        end
        we = iv_q[b] && !iro_q[b] && icv_q[b];
        if (we) begin
          c_out  = lt[Row-1] ? ic_q[b] : e[Row-1];
          cv_out = lt[Row-1] || ev[Row-1];
        end else begin
          c_out  = ic_q[b];
          cv_out = 1'b0;
        end
        // The bank holding position k - 1 sets the bound once k entries are held.
        upd    = iv_q[b] && !iro_q[b] && (32'(kk[7:RowIW]) == b)
              && (32'(icnt_q[b]) + 1 >= 32'(mc.k));
        upd_d2 = icv_q[b] ? nw[kpos].d2 : e[kpos].d2;
        hit    = iv_q[b] && iro_q[b] && (32'(irow_q[b]) == b);
      end
    end

    assign nx_c[b]    = c_out;
    assign nx_cv[b]   = cv_out;
    assign bupd[b]    = upd;
    assign bupd_d2[b] = upd_d2;
    assign ro_hit[b]  = hit;
    for (genvar i = 0; i < Row; i++) begin : g_pay
      assign ro_pay[b][i] = e[i].pay;
    end
  end

  // Bank reads: bank 0 for the op in S3, bank b for the op in stage b - 1.
  logic s3_ins;
  assign s3_ins = s3_rec && s3_acc;
  always_comb begin
    bank_re[0] = (s3_ins || (s3_v_q && s3_ro_q && s3_row_q == '0));
    bank_ra[0] = s3_th_q;
    for (int b = 1; b < Banks; b++) begin
      bank_re[b] = iv_q[b-1] && (!iro_q[b-1] || 32'(irow_q[b-1]) == b);
      bank_ra[b] = ith_q[b-1];
    end
  end

  // Ops of a thread anywhere in S1..S3 or the insertion stages.
  function automatic logic inflight(input logic [ThW-1:0] t,
                                    input logic s1v, input logic [ThW-1:0] s1t,
                                    input logic s2v, input logic [ThW-1:0] s2t,
                                    input logic s3v, input logic [ThW-1:0] s3t);
    return (s1v && s1t == t) || (s2v && s2t == t) || (s3v && s3t == t);
  endfunction
  logic               f_inflight;

  /////////////////
  // Finish unit //
  /////////////////
  f_e                 f_st_q, f_st_d, f_st_n;
  logic [ThW-1:0]     f_th_q, f_th_d;
  logic [ThW-1:0]     f_ptr_q, f_ptr_d;
  logic [1:0]         f_kind_q, f_kind_d;
  logic               f_tag_q, f_tag_d;
  pix_ofs_t           f_ofs_q, f_ofs_d;
  logic [15:0]        f_wacc_q [3];
  logic [15:0]        f_wacc_d [3];
  logic [15:0]        f_fd_q [3];
  logic [15:0]        f_fd_d [3];
  logic [15:0]        f_wic_q, f_wic_d;
  logic [CntW-1:0]    f_n_q, f_n_d;
  logic [63:0]        f_r2_q, f_r2_d;
  logic signed [15:0] f_sc_q [4];
  logic signed [15:0] f_sc_d [4];
  logic signed [15:0] f_fr_q [3][3];  // t, b, n
  logic signed [15:0] f_fr_d [3][3];
  logic [RowW-1:0]    f_ronext_q, f_ronext_d;
  logic [2:0]         f_rowait_q, f_rowait_d;
  pay_t               f_row_q [Row];
  pay_t               f_row_d [Row];
  logic               f_rowv_q, f_rowv_d;
  logic [CntW-1:0]    f_idx_q, f_idx_d;
  logic [15:0]        f_sum_q [3];
  logic [15:0]        f_sum_d [3];
  logic [15:0]        f_cell_q [PG_CJ];
  logic [15:0]        f_cell_d [PG_CJ];
  logic [15:0]        f_ravg_q, f_ravg_d;
  logic               f_found_q, f_found_d;
  logic [5:0]         f_e_q, f_e_d;
  logic [9:0]         f_ri_q, f_ri_d;
  logic [15:0]        f_lut_q, f_lut_d;
  logic [15:0]        f_p_q, f_p_d;
  logic signed [9:0]  f_s_q, f_s_d;
  logic [15:0]        f_v_q [3];
  logic [15:0]        f_v_d [3];
  logic [15:0]        f_fp_q [3];
  logic [15:0]        f_fp_d [3];
  logic [15:0]        f_ep_q [3];
  logic [15:0]        f_ep_d [3];

  // Energy-cell pipeline (IS/Ravg): E1 angles and luminance products, E2 direction and first
  // sum, E3 frame dot products and luminance, E4 cell index; the cell is updated after E4.
  logic               e1_v_q, e2_v_q, e3_v_q, e4_v_q;
  logic               e1_v_d, e2_v_d, e3_v_d, e4_v_d;
  logic signed [15:0] e1_sc_q [4];
  logic signed [15:0] e1_sc_d [4];
  logic [15:0]        e1_m_q [3];
  logic [15:0]        e1_m_d [3];
  logic signed [15:0] e2_w_q [3];
  logic signed [15:0] e2_w_d [3];
  logic [15:0]        e2_la_q, e2_la_d, e2_mb_q, e2_mb_d;
  logic signed [31:0] e3_wz_q, e3_wx_q, e3_wy_q, e3_wz_d, e3_wx_d, e3_wy_d;
  logic [15:0]        e3_lum_q, e3_lum_d;
  logic [CellW-1:0]   e4_ix_q, e4_ix_d;
  logic               e4_ok_q, e4_ok_d;
  logic [15:0]        e4_lum_q, e4_lum_d;

  /* verilator lint_off UNUSEDSIGNAL */
  job_t               f_jl;   // the job word being loaded (x and hit are not needed)
  pg_map_cfg_t        f_jmc;  // its map (k, max_radius2)
  pg_map_cfg_t        f_mc;   // the finished job's map (its scale)
  /* verilator lint_on UNUSEDSIGNAL */
  logic               f_is;
  logic               f_cons;
  pay_t               f_ent;
  logic [Threads-1:0] th_done;
  logic [ThW-1:0]     f_w;
  logic [RowW-1:0]    f_rows;

  always_comb begin
    // Each of these is used in one state only and evaluated there, with constant defaults
    // (the simulation skips them in the other states; the same registers): the job word
    // (FLoad), the hand-over pick (FIdle), the in-flight check (FWait).
    f_jl       = '0;
    f_jmc      = '0;
    th_done    = '0;
    f_w        = '0;
    f_inflight = 1'b0;
    if (f_st_q == FLoad) begin
      f_jl  = decode_job(job_rdata_q, th_kind_q[f_th_q]);
      f_jmc = map_of(cfg_q, th_kind_q[f_th_q]);
    end
    if (f_st_q == FIdle) begin
      for (int t = 0; t < Threads; t++) begin
        th_done[t] = (th_state_q[t] == ThDone);
      end
      f_w = rr_pick(th_done, f_ptr_q);
    end
    if (f_st_q == FWait) begin
      f_inflight = inflight(f_th_q, s1_v_q && !s1_ro_q, s1_th_q, s2_v_q && !s2_ro_q, s2_th_q,
                            s3_v_q && !s3_ro_q, s3_th_q);
      for (int b = 0; b < Banks; b++) begin
        if (iv_q[b] && !iro_q[b] && ith_q[b] == f_th_q) begin
          f_inflight = 1'b1;
        end
      end
    end
    f_mc   = map_of(cfg_q, f_kind_q);
    f_is   = (f_kind_q == PG_JOB_IS_RAVG);
    f_rows = RowW'((32'(f_n_q) + Row - 1) / Row);
    // One entry per cycle while its row is held.
    f_cons = (f_st_q == FList) && f_rowv_q && (f_idx_q != f_n_q);
    f_ent  = f_row_q[f_idx_q[RowIW-1:0]];
    ro_any = 1'b0;
    for (int b = 0; b < Banks; b++) begin
      ro_any = ro_any || ro_hit[b];
    end
    ro_v   = (f_st_q == FList) && (f_ronext_q != f_rows) && (f_rowait_q == '0);
    ro_row = f_ronext_q;
  end

  // Energy cell of the E3 direction.
  logic [63:0]        e3_z2;
  logic signed [63:0] e3_wz64;
  logic [CellW-1:0]   e3_row, e3_col, e3_ix;
  logic               e3_col_found;
  logic signed [47:0] e3_cr0, e3_cr1;

  always_comb begin
    // Used only with an op in E3 (e4_ix_d), so evaluated under e3_v_q, constant otherwise.
    e3_wz64      = '0;
    e3_z2        = '0;
    e3_row       = '0;
    e3_col       = '0;
    e3_col_found = 1'b0;
    e3_cr0       = '0;
    e3_cr1       = '0;
    e3_ix        = '0;
    if (e3_v_q) begin
      e3_wz64 = 64'(e3_wz_q);
      e3_z2   = 64'(e3_wz64 * e3_wz64) * 64'(PG_CJ_THETA);
      for (int r = 1; r < PG_CJ_THETA; r++) begin
        if (e3_z2 <= ((64'(PG_CJ_THETA) - 64'(r)) << 28)) begin
          e3_row = e3_row + 1'b1;
        end
      end
      for (int c = 0; c < PG_CJ_PHI; c++) begin
        e3_cr0 = 48'(PHI_BX[c]) * 48'(e3_wy_q) - 48'(PHI_BY[c]) * 48'(e3_wx_q);
        e3_cr1 = 48'(PHI_BX[(c + 1) % PG_CJ_PHI]) * 48'(e3_wy_q)
               - 48'(PHI_BY[(c + 1) % PG_CJ_PHI]) * 48'(e3_wx_q);
        if (!e3_col_found && e3_cr0 >= 0 && e3_cr1 < 0) begin
          e3_col       = CellW'(c);
          e3_col_found = 1'b1;
        end
      end
      e3_ix = CellW'(e3_row * CellW'(PG_CJ_PHI) + e3_col);
    end
  end

  // Radiance operands: the leading one of r^2.
  logic [63:0] f_r2n;
  logic [5:0]  f_r2e;
  /* verilator lint_off UNUSEDSIGNAL */
  logic [63:0] f_r2norm;  // only the 10 bits below the leading one
  /* verilator lint_on UNUSEDSIGNAL */
  always_comb begin
    // Used only in FR0, so evaluated there, constant otherwise.
    f_r2n    = '0;
    f_r2e    = '0;
    f_r2norm = '0;
    if (f_st_q == FR0) begin
      f_r2n = (f_r2_q == '0) ? 64'd1 : f_r2_q;
      for (int b = 0; b < 64; b++) begin
        if (f_r2n[b]) begin
          f_r2e = 6'(b);
        end
      end
      f_r2norm = f_r2n << (6'd63 - f_r2e);
    end
  end

  // fp16 units of the finish unit (one job at a time): three adders, three multipliers,
  // three pow2 units, their operands chosen by the state and the job's kind.
  logic [15:0] add_a [3];
  logic [15:0] add_b [3];
  logic [15:0] add_y [3];
  logic [15:0] mul_a [3];
  logic [15:0] mul_b [3];
  logic [15:0] mul_y [3];
  logic [15:0] pw_y  [3];

  always_comb begin
    if (f_is) begin
      add_a[0] = e1_m_q[0];
      add_b[0] = e1_m_q[1];
      add_a[1] = e2_la_q;
      add_b[1] = e2_mb_q;
      add_a[2] = f_cell_q[e4_ix_q];
      add_b[2] = e4_lum_q;
    end else begin
      add_a[0] = f_sum_q[0];
      add_b[0] = f_ent.pr;
      add_a[1] = f_sum_q[1];
      add_b[1] = f_ent.pg;
      add_a[2] = f_sum_q[2];
      add_b[2] = f_ent.pb;
    end
    for (int c = 0; c < 3; c++) begin
      case (f_st_q)
        FR2: begin
          mul_a[c] = f_mc.scale_mant;
          mul_b[c] = f_lut_q;
        end
        FR3: begin
          mul_a[c] = f_sum_q[c];
          mul_b[c] = f_p_q;
        end
        FR5: begin
          mul_a[c] = f_v_q[c];
          mul_b[c] = f_fd_q[c];
        end
        FR6: begin
          mul_a[c] = f_wacc_q[c];
          mul_b[c] = f_v_q[c];
        end
        FR7: begin
          mul_a[c] = f_wic_q;
          mul_b[c] = f_v_q[c];
        end
        default: begin
          mul_a[c] = '0;
          mul_b[c] = '0;
        end
      endcase
    end
    if (f_st_q == FList) begin
      mul_a[0] = f_ent.pr;
      mul_b[0] = LUMA_R;
      mul_a[1] = f_ent.pg;
      mul_b[1] = LUMA_G;
      mul_a[2] = f_ent.pb;
      mul_b[2] = LUMA_B;
    end
  end

  for (genvar c = 0; c < 3; c++) begin : g_units
    logic [15:0] add_raw, mul_raw;
    pm_fp16_add u_add (
      .a_i   (add_a[c]),
      .b_i   (add_b[c]),
      .sum_o (add_raw)
    );
    pm_fp16_mul u_mul (
      .a_i    (mul_a[c]),
      .b_i    (mul_b[c]),
      .prod_o (mul_raw)
    );
    pm_fp16_pow2 u_pow2 (
      .x_i (f_v_q[c]),
      .s_i (f_s_q),
      .y_o (pw_y[c])
    );
    assign add_y[c] = clamp_nonneg(add_raw);
    assign mul_y[c] = clamp_nonneg(mul_raw);
  end

  //////////////////////
  // Next-state logic //
  //////////////////////
  // The threads' registers are written per thread, never copied whole: each source of a write
  // is a port (an enable, the thread, the data) computed here, and "Per-thread registers"
  // applies the ports in a fixed order, a later port winning on the same thread: setup, the
  // S3 step, the empty-stack end, the pop issue, the popped entry, the bound updates, the
  // finish unit's hand-over and release, then the inputs' effects (job acceptance, request
  // load; the response buffer's flags: the scheduler's clear, then a response's set).
  logic [SIdxW-1:0]   s3_sp;
  logic [SIdxW-1:0]   pop_sp;
  logic [31:0]        rq_addr_n;

  logic signed [15:0] su2_qn [3];    // setup stage 2 (su2_v_q): su2_th_q's query normal
  th_e                s3_st_wd;      // S3 step (s3_rec): s3_th_q's next state,
  logic               s3_node_we;    //   its near child,
  logic               s3_sp_we;      //   its far child pushed,
  logic [SpW-1:0]     s3_sp_wd;
  logic               s3_cnt_we;     //   its record accepted
  logic [CntW-1:0]    s3_cnt_wd;
  logic [Threads-1:0] th_popend;     // empty stack: ThDone
  logic [SpW-1:0]     pop_sp_wd;     // pop issue (pop_go): pop_w's stack pointer
  logic               pk_ok;         // popped entry (pk_v_q): within the bound
  th_e                pk_st_wd;
  logic               f_take;        // finish hand-over: f_w -> ThFin
  logic               f_release;     // finish release: f_th_q -> ThFree
  th_e                jt_st_wd;      // job acceptance (job_take): jsel's state

  always_comb begin
    sc_ptr_d  = sc_ptr_q;
    pop_ptr_d = pop_ptr_q;

    // Setup stage 2: the normal, then the root is read.
    su2_qn[0] = mul_q14(su2_sc_q[0], su2_sc_q[3]);
    su2_qn[1] = mul_q14(su2_sc_q[0], su2_sc_q[2]);
    su2_qn[2] = su2_sc_q[1];

    // Request candidate: the round-robin winner among the threads with a node to read.
    for (int t = 0; t < Threads; t++) begin
      th_req[t] = (th_state_q[t] == ThReq);
    end
    rq_w      = rr_pick(th_req, rq_ptr_q);
    rq_mc     = map_of(cfg_q, th_kind_q[rq_w]);
    rq_addr_n = pg_record_addr(rq_mc.base, th_node_q[rq_w]);

    // Scheduler: a read-out op has priority, else a buffered record (round robin).
    sc_w      = rr_pick(rsp_full_q, sc_ptr_q);
    sc_rec    = !ro_v && (rsp_full_q != '0);
    rsp_re    = sc_rec;
    rsp_raddr = sc_w;
    if (sc_rec) begin
      sc_ptr_d = rr_next(sc_w);
    end

    // S3: the thread's traversal step (far child pushed, near child next or pop).
    s3_st_wd   = s3_near_ok ? ThReq : ThPop;
    s3_node_we = s3_rec && s3_near_ok;
    s3_sp_we   = s3_rec && s3_push;
    s3_sp_wd   = th_sp_q[s3_th_q] + 1'b1;
    s3_cnt_we  = s3_rec && s3_acc && 32'(th_cnt_q[s3_th_q]) < K_MAX;
    s3_cnt_wd  = th_cnt_q[s3_th_q] + 1'b1;
    s3_sp      = th_sp_q[s3_th_q][SIdxW-1:0];
    stk_we     = s3_sp_we;
    stk_waddr  = {s3_th_q, s3_sp};
    stk_wdata  = {s3_far[31:0], s3_b2_q};

    // Stack pops: an empty stack ends the traversal; one read per cycle, round robin.
    for (int t = 0; t < Threads; t++) begin
      th_popreq[t] = (th_state_q[t] == ThPop) && (th_sp_q[t] != '0);
      th_popend[t] = (th_state_q[t] == ThPop) && (th_sp_q[t] == '0);
    end
    pop_w     = rr_pick(th_popreq, pop_ptr_q);
    pop_go    = (th_popreq != '0);
    pop_sp    = SIdxW'(th_sp_q[pop_w] - 1'b1);
    pop_sp_wd = th_sp_q[pop_w] - 1'b1;
    stk_re    = pop_go;
    stk_raddr = {pop_w, pop_sp};
    if (pop_go) begin
      pop_ptr_d = rr_next(pop_w);
    end
    // The popped entry: culled beyond the bound (pop again), else read next.
    pk_ok    = ({32'b0, stk_rdata_q[31:0]} <= pk_bound);
    pk_st_wd = pk_ok ? ThReq : ThPop;

    // Finish unit: thread hand-over and release.
    f_take    = (f_st_q == FIdle) && (th_done != '0);
    f_release = (f_st_q == FList) && (f_idx_q == f_n_q) && (f_ronext_q == f_rows);
  end

  // The inputs' effects: a job is accepted into the lowest free thread, the request register
  // is loaded when it is empty or taken, a response is buffered. (Each touches a thread in a
  // state the ports above leave alone: free, requesting, waiting.)
  always_comb begin
    rq_v_d    = rq_v_q;
    rq_addr_d = rq_addr_q;
    rq_id_d   = rq_id_q;
    rq_ptr_d  = rq_ptr_q;

    job_we    = job_take;
    job_waddr = jsel;
    jt_st_wd  = jzero ? ThDone : ThSetup;

    rq_load = (!rq_v_q || mem_req_ready_i) && (th_req != '0);
    if (!rq_v_q || mem_req_ready_i) begin
      rq_v_d = 1'b0;
    end
    if (rq_load) begin
      rq_v_d    = 1'b1;
      rq_addr_d = rq_addr_n;
      rq_id_d   = rq_w;
      rq_ptr_d  = rr_next(rq_w);
    end

    rsp_we    = mem_rsp_valid_i;
    rsp_waddr = mem_rsp_id_i[ThW-1:0];
  end

  // Per-thread registers: the ports above, in their order (a later write to the same thread
  // wins); a thread no port names holds.
  always_ff @(posedge clk_i or negedge rst_ni) begin
    if (!rst_ni) begin
      for (int t = 0; t < Threads; t++) begin
        th_state_q[t] <= ThFree;
        th_kind_q[t]  <= '0;
        th_qx_q[t]    <= '{16'h0, 16'h0, 16'h0};
        th_qn_q[t]    <= '{16'sh0, 16'sh0, 16'sh0};
        th_node_q[t]  <= '0;
        th_sp_q[t]    <= '0;
        th_cnt_q[t]   <= '0;
        th_full_q[t]  <= 1'b0;
        th_bd2_q[t]   <= '0;
      end
      rsp_full_q <= '0;
    end else begin
      // State.
      if (su2_v_q) begin
        th_state_q[su2_th_q] <= ThReq;
      end
      if (s3_rec) begin
        th_state_q[s3_th_q] <= s3_st_wd;
      end
      for (int t = 0; t < Threads; t++) begin
        if (th_popend[t]) begin
          th_state_q[t] <= ThDone;
        end
      end
      if (pop_go) begin
        th_state_q[pop_w] <= ThPopW;
      end
      if (pk_v_q) begin
        th_state_q[pk_th_q] <= pk_st_wd;
      end
      if (f_take) begin
        th_state_q[f_w] <= ThFin;
      end
      if (f_release) begin
        th_state_q[f_th_q] <= ThFree;
      end
      if (job_take) begin
        th_state_q[jsel] <= jt_st_wd;
      end
      if (rq_load) begin
        th_state_q[rq_w] <= ThWait;
      end
      // Query normal (setup), kind and position (job).
      if (su2_v_q) begin
        for (int a = 0; a < 3; a++) begin
          th_qn_q[su2_th_q][a] <= su2_qn[a];
        end
      end
      if (job_take) begin
        th_kind_q[jsel]  <= job_kind_i;
        th_qx_q[jsel][0] <= jin.x[15:0];
        th_qx_q[jsel][1] <= jin.x[31:16];
        th_qx_q[jsel][2] <= jin.x[47:32];
      end
      // Node.
      if (s3_node_we) begin
        th_node_q[s3_th_q] <= s3_near[31:0];
      end
      if (pk_v_q && pk_ok) begin
        th_node_q[pk_th_q] <= stk_rdata_q[63:32];
      end
      if (job_take) begin
        th_node_q[jsel] <= 32'd1;
      end
      // Stack pointer.
      if (s3_sp_we) begin
        th_sp_q[s3_th_q] <= s3_sp_wd;
      end
      if (pop_go) begin
        th_sp_q[pop_w] <= pop_sp_wd;
      end
      if (job_take) begin
        th_sp_q[jsel] <= '0;
      end
      // List count.
      if (s3_cnt_we) begin
        th_cnt_q[s3_th_q] <= s3_cnt_wd;
      end
      if (job_take) begin
        th_cnt_q[jsel] <= '0;
      end
      // Bound: updates from the insertion pipeline, in bank order.
      for (int b = 0; b < Banks; b++) begin
        if (bupd[b]) begin
          th_full_q[ith_q[b]] <= 1'b1;
          th_bd2_q[ith_q[b]]  <= bupd_d2[b];
        end
      end
      if (job_take) begin
        th_full_q[jsel] <= 1'b0;
        th_bd2_q[jsel]  <= '0;
      end
      // Response buffer flags.
      if (sc_rec) begin
        rsp_full_q[sc_w] <= 1'b0;
      end
      if (mem_rsp_valid_i) begin
        rsp_full_q[mem_rsp_id_i[ThW-1:0]] <= 1'b1;
      end
    end
  end

  // Finish unit next state.
  always_comb begin
    f_st_n     = f_st_q;
    f_th_d     = f_th_q;
    f_ptr_d    = f_ptr_q;
    f_kind_d   = f_kind_q;
    f_tag_d    = f_tag_q;
    f_ofs_d    = f_ofs_q;
    f_wacc_d   = f_wacc_q;
    f_fd_d     = f_fd_q;
    f_wic_d    = f_wic_q;
    f_n_d      = f_n_q;
    f_r2_d     = f_r2_q;
    f_sc_d     = f_sc_q;
    f_fr_d     = f_fr_q;
    f_ronext_d = f_ronext_q;
    f_rowait_d = f_rowait_q;
    f_row_d    = f_row_q;
    f_rowv_d   = f_rowv_q;
    f_idx_d    = f_idx_q;
    f_sum_d    = f_sum_q;
    f_cell_d   = f_cell_q;
    f_ravg_d   = f_ravg_q;
    f_found_d  = f_found_q;
    f_e_d      = f_e_q;
    f_ri_d     = f_ri_q;
    f_lut_d    = f_lut_q;
    f_p_d      = f_p_q;
    f_s_d      = f_s_q;
    f_v_d      = f_v_q;
    f_fp_d     = f_fp_q;
    f_ep_d     = f_ep_q;
    e1_v_d     = 1'b0;
    e1_sc_d    = e1_sc_q;
    e1_m_d     = e1_m_q;
    e2_v_d     = e1_v_q;
    e2_w_d     = e2_w_q;
    e2_la_d    = e2_la_q;
    e2_mb_d    = e2_mb_q;
    e3_v_d     = e2_v_q;
    e3_wz_d    = e3_wz_q;
    e3_wx_d    = e3_wx_q;
    e3_wy_d    = e3_wy_q;
    e3_lum_d   = e3_lum_q;
    e4_v_d     = e3_v_q;
    e4_ix_d    = e4_ix_q;
    e4_ok_d    = e4_ok_q;
    e4_lum_d   = e4_lum_q;
    job_re     = 1'b0;
    job_raddr  = f_th_q;

    // Energy-cell pipeline stages (IS/Ravg).
    if (e1_v_q) begin
      e2_w_d[0] = -mul_q14(e1_sc_q[0], e1_sc_q[3]);
      e2_w_d[1] = -mul_q14(e1_sc_q[0], e1_sc_q[2]);
      e2_w_d[2] = -e1_sc_q[1];
      e2_la_d   = add_y[0];
      e2_mb_d   = e1_m_q[2];
    end
    if (e2_v_q) begin
      e3_wz_d  = dot_q14(e2_w_q[0], e2_w_q[1], e2_w_q[2],
                         f_fr_q[2][0], f_fr_q[2][1], f_fr_q[2][2]);
      e3_wx_d  = dot_q14(e2_w_q[0], e2_w_q[1], e2_w_q[2],
                         f_fr_q[0][0], f_fr_q[0][1], f_fr_q[0][2]);
      e3_wy_d  = dot_q14(e2_w_q[0], e2_w_q[1], e2_w_q[2],
                         f_fr_q[1][0], f_fr_q[1][1], f_fr_q[1][2]);
      e3_lum_d = add_y[1];
    end
    if (e3_v_q) begin
      e4_ix_d  = e3_ix;
      e4_ok_d  = (e3_wz_q > 0);
      e4_lum_d = e3_lum_q;
    end
    if (e4_v_q && e4_ok_q) begin
      f_cell_d[e4_ix_q] = add_y[2];
    end

    // A read-out row arrives.
    for (int b = 0; b < Banks; b++) begin
      if (ro_hit[b]) begin
        for (int i = 0; i < Row; i++) begin
          f_row_d[i] = ro_pay[b][i];
        end
      end
    end

    unique case (f_st_q)
      FIdle: begin
        if (th_done != '0) begin
          f_th_d  = f_w;
          f_ptr_d = rr_next(f_w);
          f_st_n  = FWait;
        end
      end
      FWait: begin
        if (!f_inflight) begin
          job_re = 1'b1;
          f_st_n = FLoad;
        end
      end
      FLoad: begin
        f_kind_d   = th_kind_q[f_th_q];
        f_st_n     = (th_kind_q[f_th_q] == PG_JOB_IS_RAVG) ? FFrame : FList;
        f_tag_d    = f_jl.tag;
        f_ofs_d    = f_jl.ofs;
        f_wacc_d   = '{f_jl.w_acc[15:0], f_jl.w_acc[31:16], f_jl.w_acc[47:32]};
        f_fd_d     = '{f_jl.f_d[15:0], f_jl.f_d[31:16], f_jl.f_d[47:32]};
        f_wic_d    = f_jl.w_ic;
        f_sc_d[0]  = sin_q14({1'b0, f_jl.dir.theta[15:4]});
        f_sc_d[1]  = cos_q14({1'b0, f_jl.dir.theta[15:4]});
        f_sc_d[2]  = sin_q14(f_jl.dir.phi[15:3]);
        f_sc_d[3]  = cos_q14(f_jl.dir.phi[15:3]);
        f_n_d      = (32'(th_cnt_q[f_th_q]) < 32'(f_jmc.k)) ? th_cnt_q[f_th_q] : CntW'(f_jmc.k);
        f_r2_d     = bound_of(th_full_q[f_th_q], th_bd2_q[f_th_q], f_jmc.max_radius2);
        f_ronext_d = '0;
        f_rowait_d = '0;
        f_rowv_d   = 1'b0;
        f_idx_d    = '0;
        f_sum_d    = '{16'h0, 16'h0, 16'h0};
        for (int i = 0; i < PG_CJ; i++) begin
          f_cell_d[i] = 16'h0;
        end
        f_ravg_d   = 16'h7c00;
        f_found_d  = 1'b0;
      end
      FFrame: begin
        // (t, b, n) of the query normal (datapath::hemisphere_frame_q14).
        f_fr_d[0][0] = mul_q14(f_sc_q[1], f_sc_q[3]);
        f_fr_d[0][1] = mul_q14(f_sc_q[1], f_sc_q[2]);
        f_fr_d[0][2] = -f_sc_q[0];
        f_fr_d[1][0] = -f_sc_q[2];
        f_fr_d[1][1] = f_sc_q[3];
        f_fr_d[1][2] = 16'sd0;
        f_fr_d[2][0] = mul_q14(f_sc_q[0], f_sc_q[3]);
        f_fr_d[2][1] = mul_q14(f_sc_q[0], f_sc_q[2]);
        f_fr_d[2][2] = f_sc_q[1];
        f_st_n       = FList;
      end
      FList: begin
        // Read-out ops for rows 0, 1, ... every 7 cycles: row j returns 8 j + 5 cycles after
        // the first, exactly when row j - 1's eighth entry has been consumed.
        if (ro_v) begin
          f_ronext_d = f_ronext_q + 1'b1;
          f_rowait_d = 3'd6;
        end else if (f_rowait_q != '0) begin
          f_rowait_d = f_rowait_q - 1'b1;
        end
        if (f_cons) begin
          f_idx_d = f_idx_q + 1'b1;
          if (f_idx_q[RowIW-1:0] == RowIW'(Row - 1)) begin
            f_rowv_d = 1'b0;
          end
          if (f_is) begin
            e1_v_d     = 1'b1;
            e1_sc_d[0] = PDIR_SIN_T[f_ent.dtheta];
            e1_sc_d[1] = PDIR_COS_T[f_ent.dtheta];
            e1_sc_d[2] = PDIR_SIN_P[f_ent.dphi];
            e1_sc_d[3] = PDIR_COS_P[f_ent.dphi];
            e1_m_d     = mul_y;
            if (!f_found_q && f_ent.ravg != 16'h7c00) begin
              f_ravg_d  = f_ent.ravg;
              f_found_d = 1'b1;
            end
          end else begin
            f_sum_d = add_y;
          end
        end
        if (ro_any) begin
          f_rowv_d = 1'b1;
        end
        if (f_idx_q == f_n_q && f_ronext_q == f_rows) begin
          f_st_n = f_is ? FDrain : FR0;
        end
      end
      FDrain: begin
        if (!(e1_v_q || e2_v_q || e3_v_q || e4_v_q)) begin
          f_st_n = FRes;
        end
      end
      FR0: begin
        f_e_d  = f_r2e;
        f_ri_d = f_r2norm[62:53];
        f_st_n = FR1;
      end
      FR1: begin
        f_lut_d = RECIP_LUT[f_ri_q];
        f_s_d   = 10'($signed({f_mc.scale_exp[7], f_mc.scale_exp}) - $signed({3'b0, f_e_q}));
        f_st_n  = FR2;
      end
      FR2: begin
        f_p_d  = mul_y[0];
        f_st_n = FR3;
      end
      FR3: begin
        f_v_d  = mul_y;
        f_st_n = FR4;
      end
      FR4: begin
        f_v_d  = pw_y;
        f_st_n = FR5;
      end
      FR5: begin
        f_v_d  = mul_y;
        f_st_n = FR6;
      end
      FR6: begin
        f_fp_d = mul_y;
        f_st_n = (f_kind_q == PG_JOB_FG) ? FR7 : FRes;
      end
      FR7: begin
        f_ep_d = mul_y;
        f_st_n = FRes;
      end
      FRes: begin
        // Until res_ready_i (below).
      end
      default: f_st_n = FIdle;
    endcase
  end

  // The result port's handshake ends FRes.
  always_comb begin
    f_st_d = (f_st_q == FRes && res_ready_i) ? FIdle : f_st_n;
  end

  ///////////////
  // Registers //
  ///////////////
  always_ff @(posedge clk_i or negedge rst_ni) begin
    if (!rst_ni) begin
      su1_v_q    <= 1'b0;
      su1_th_q   <= '0;
      su1_dir_q  <= '0;
      su2_v_q    <= 1'b0;
      su2_th_q   <= '0;
      su2_sc_q   <= '{16'sh0, 16'sh0, 16'sh0, 16'sh0};
      rq_v_q     <= 1'b0;
      rq_addr_q  <= '0;
      rq_id_q    <= '0;
      rq_ptr_q   <= '0;
      sc_ptr_q   <= '0;
      pop_ptr_q  <= '0;
      pk_v_q     <= 1'b0;
      pk_th_q    <= '0;
      s1_v_q     <= 1'b0;
      s1_ro_q    <= 1'b0;
      s1_th_q    <= '0;
      s1_row_q   <= '0;
      s2_v_q     <= 1'b0;
      s2_ro_q    <= 1'b0;
      s2_th_q    <= '0;
      s2_row_q   <= '0;
      s2_node_q  <= '0;
      s2_dd_q    <= '{17'sh0, 17'sh0, 17'sh0};
      s2_sq_q    <= '{32'h0, 32'h0, 32'h0};
      s2_psc_q   <= '{16'sh0, 16'sh0, 16'sh0, 16'sh0};
      s2_pay_q   <= '0;
      s2_axis_q  <= '0;
      s3_v_q     <= 1'b0;
      s3_ro_q    <= 1'b0;
      s3_th_q    <= '0;
      s3_row_q   <= '0;
      s3_node_q  <= '0;
      s3_d2_q    <= '0;
      s3_wq_q    <= '{16'sh0, 16'sh0, 16'sh0};
      s3_disc_q  <= '0;
      s3_b2_q    <= '0;
      s3_nbit_q  <= 1'b0;
      s3_axis_q  <= '0;
      s3_pay_q   <= '0;
      for (int b = 0; b < Banks; b++) begin
        iv_q[b]   <= 1'b0;
        iro_q[b]  <= 1'b0;
        ith_q[b]  <= '0;
        irow_q[b] <= '0;
        ic_q[b]   <= '0;
        icv_q[b]  <= 1'b0;
        icnt_q[b] <= '0;
      end
      f_st_q     <= FIdle;
      f_th_q     <= '0;
      f_ptr_q    <= '0;
      f_kind_q   <= '0;
      f_tag_q    <= 1'b0;
      f_ofs_q    <= '0;
      f_wacc_q   <= '{16'h0, 16'h0, 16'h0};
      f_fd_q     <= '{16'h0, 16'h0, 16'h0};
      f_wic_q    <= '0;
      f_n_q      <= '0;
      f_r2_q     <= '0;
      f_sc_q     <= '{16'sh0, 16'sh0, 16'sh0, 16'sh0};
      for (int i = 0; i < 3; i++) begin
        f_fr_q[i] <= '{16'sh0, 16'sh0, 16'sh0};
      end
      f_ronext_q <= '0;
      f_rowait_q <= '0;
      for (int i = 0; i < Row; i++) begin
        f_row_q[i] <= '0;
      end
      f_rowv_q   <= 1'b0;
      f_idx_q    <= '0;
      f_sum_q    <= '{16'h0, 16'h0, 16'h0};
      for (int i = 0; i < PG_CJ; i++) begin
        f_cell_q[i] <= 16'h0;
      end
      f_ravg_q   <= 16'h7c00;
      f_found_q  <= 1'b0;
      f_e_q      <= '0;
      f_ri_q     <= '0;
      f_lut_q    <= '0;
      f_p_q      <= '0;
      f_s_q      <= '0;
      f_v_q      <= '{16'h0, 16'h0, 16'h0};
      f_fp_q     <= '{16'h0, 16'h0, 16'h0};
      f_ep_q     <= '{16'h0, 16'h0, 16'h0};
      e1_v_q     <= 1'b0;
      e2_v_q     <= 1'b0;
      e3_v_q     <= 1'b0;
      e4_v_q     <= 1'b0;
      e1_sc_q    <= '{16'sh0, 16'sh0, 16'sh0, 16'sh0};
      e1_m_q     <= '{16'h0, 16'h0, 16'h0};
      e2_w_q     <= '{16'sh0, 16'sh0, 16'sh0};
      e2_la_q    <= '0;
      e2_mb_q    <= '0;
      e3_wz_q    <= '0;
      e3_wx_q    <= '0;
      e3_wy_q    <= '0;
      e3_lum_q   <= '0;
      e4_ix_q    <= '0;
      e4_ok_q    <= 1'b0;
      e4_lum_q   <= '0;
    end else begin
      // Setup.
      su1_v_q    <= job_take && !jzero;
      su1_th_q   <= jsel;
      su1_dir_q  <= jin.dir;
      su2_v_q    <= su1_v_q;
      su2_th_q   <= su1_th_q;
      su2_sc_q   <= su1_sc;
      // Requests, responses, pops.
      rq_v_q     <= rq_v_d;
      rq_addr_q  <= rq_addr_d;
      rq_id_q    <= rq_id_d;
      rq_ptr_q   <= rq_ptr_d;
      sc_ptr_q   <= sc_ptr_d;
      pop_ptr_q  <= pop_ptr_d;
      pk_v_q     <= pop_go;
      pk_th_q    <= pop_w;
      // Check pipeline.
      s1_v_q     <= ro_v || sc_rec;
      s1_ro_q    <= ro_v;
      s1_th_q    <= ro_v ? f_th_q : sc_w;
      s1_row_q   <= ro_row;
      s2_v_q     <= s1_v_q;
      s2_ro_q    <= s1_ro_q;
      s2_th_q    <= s1_th_q;
      s2_row_q   <= s1_row_q;
      s2_node_q  <= s1_node;
      s2_dd_q    <= s1_dd;
      s2_sq_q    <= s1_sq;
      s2_psc_q   <= s1_psc;
      s2_pay_q   <= s1_pay;
      s2_axis_q  <= s1_axis;
      s3_v_q     <= s2_v_q;
      s3_ro_q    <= s2_ro_q;
      s3_th_q    <= s2_th_q;
      s3_row_q   <= s2_row_q;
      s3_node_q  <= s2_node_q;
      s3_d2_q    <= s2_d2;
      s3_wq_q    <= s2_wq;
      s3_disc_q  <= s2_disc;
      s3_b2_q    <= s2_b2;
      s3_nbit_q  <= s2_nbit;
      s3_axis_q  <= s2_axis_q;
      s3_pay_q   <= s2_pay_q;
      // Insertion pipeline: an accepted record or a read-out op enters I0.
      iv_q[0]    <= s3_ins || (s3_v_q && s3_ro_q);
      iro_q[0]   <= s3_ro_q;
      ith_q[0]   <= s3_th_q;
      irow_q[0]  <= s3_row_q;
      ic_q[0]    <= '{d2: s3_d2_q, node: s3_node_q, pay: s3_pay_q};
      icv_q[0]   <= s3_ins;
      icnt_q[0]  <= th_cnt_q[s3_th_q];
      for (int b = 1; b < Banks; b++) begin
        iv_q[b]   <= iv_q[b-1];
        iro_q[b]  <= iro_q[b-1];
        ith_q[b]  <= ith_q[b-1];
        irow_q[b] <= irow_q[b-1];
        ic_q[b]   <= nx_c[b-1];
        icv_q[b]  <= nx_cv[b-1];
        icnt_q[b] <= icnt_q[b-1];
      end
      // Finish unit.
      f_st_q     <= f_st_d;
      f_th_q     <= f_th_d;
      f_ptr_q    <= f_ptr_d;
      f_kind_q   <= f_kind_d;
      f_tag_q    <= f_tag_d;
      f_ofs_q    <= f_ofs_d;
      f_wacc_q   <= f_wacc_d;
      f_fd_q     <= f_fd_d;
      f_wic_q    <= f_wic_d;
      f_n_q      <= f_n_d;
      f_r2_q     <= f_r2_d;
      f_sc_q     <= f_sc_d;
      f_fr_q     <= f_fr_d;
      f_ronext_q <= f_ronext_d;
      f_rowait_q <= f_rowait_d;
      f_row_q    <= f_row_d;
      f_rowv_q   <= f_rowv_d;
      f_idx_q    <= f_idx_d;
      f_sum_q    <= f_sum_d;
      f_cell_q   <= f_cell_d;
      f_ravg_q   <= f_ravg_d;
      f_found_q  <= f_found_d;
      f_e_q      <= f_e_d;
      f_ri_q     <= f_ri_d;
      f_lut_q    <= f_lut_d;
      f_p_q      <= f_p_d;
      f_s_q      <= f_s_d;
      f_v_q      <= f_v_d;
      f_fp_q     <= f_fp_d;
      f_ep_q     <= f_ep_d;
      e1_v_q     <= e1_v_d;
      e2_v_q     <= e2_v_d;
      e3_v_q     <= e3_v_d;
      e4_v_q     <= e4_v_d;
      e1_sc_q    <= e1_sc_d;
      e1_m_q     <= e1_m_d;
      e2_w_q     <= e2_w_d;
      e2_la_q    <= e2_la_d;
      e2_mb_q    <= e2_mb_d;
      e3_wz_q    <= e3_wz_d;
      e3_wx_q    <= e3_wx_d;
      e3_wy_q    <= e3_wy_d;
      e3_lum_q   <= e3_lum_d;
      e4_ix_q    <= e4_ix_d;
      e4_ok_q    <= e4_ok_d;
      e4_lum_q   <= e4_lum_d;
    end
  end

  /////////////
  // Outputs //
  /////////////
  pg_res_fg_t      o_fg;
  pg_res_caustic_t o_ca;
  pg_res_is_ravg_t o_is;

  always_comb begin
    o_fg         = '0;
    o_fg.tag     = f_tag_q;
    o_fg.ptype   = 2'd0;
    o_fg.xo_yo   = f_ofs_q;
    o_fg.fp_part = '{b: f_fp_q[2], g: f_fp_q[1], r: f_fp_q[0]};
    o_fg.e_part  = '{b: f_ep_q[2], g: f_ep_q[1], r: f_ep_q[0]};
    o_ca         = '0;
    o_ca.tag     = f_tag_q;
    o_ca.ptype   = 2'd1;
    o_ca.xo_yo   = f_ofs_q;
    o_ca.fp_part = '{b: f_fp_q[2], g: f_fp_q[1], r: f_fp_q[0]};
    o_is         = '0;
    o_is.tag     = f_tag_q;
    o_is.ptype   = 2'd2;
    o_is.xo_yo   = f_ofs_q;
    o_is.r_avg   = f_ravg_q;
    for (int i = 0; i < PG_CJ; i++) begin
      o_is.p_li[i] = f_cell_q[i];
    end
    res_o = '0;
    if (f_st_q == FRes) begin
      case (f_kind_q)
        PG_JOB_FG:      res_o = PG_RES_W'(o_fg);
        PG_JOB_CAUSTIC: res_o = PG_RES_W'(o_ca);
        default:        res_o = PG_RES_W'(o_is);
      endcase
    end
  end

  assign job_ready_o     = (th_free != '0);
  assign mem_req_valid_o = rq_v_q;
  assign mem_req_addr_o  = rq_v_q ? rq_addr_q : '0;
  assign mem_req_id_o    = rq_v_q ? PG_MEM_ID_W'(rq_id_q) : '0;
  assign res_valid_o     = (f_st_q == FRes);
  always_comb begin
    busy_o = (f_st_q != FIdle);
    for (int t = 0; t < Threads; t++) begin
      if (th_state_q[t] != ThFree) begin
        busy_o = 1'b1;
      end
    end
  end

`ifndef SYNTHESIS
  // Parameters: every thread's read has its own tag.
  initial begin
    if (Threads < 1 || Threads > (1 << PG_MEM_ID_W)) begin
      $error("pm_pg_processor: Threads = %0d outside 1..2^PG_MEM_ID_W", Threads);
    end
  end
  // Handshakes: an offered request or result stays offered and unchanged until taken.
  `ASSERT(a_req_stable,
      (mem_req_valid_o && !mem_req_ready_i) |=>
        (mem_req_valid_o && $stable(mem_req_addr_o) && $stable(mem_req_id_o)))
  `ASSERT(a_res_stable,
      (res_valid_o && !res_ready_i) |=> (res_valid_o && $stable(res_o)))
  // The job side obeys the same rule (a protocol check on the queue selector).
  `ASSUME(a_job_stable,
      (job_valid_i && !job_ready_o) |=>
        (job_valid_i && $stable(job_bits_i) && $stable(job_kind_i)))
  // A response answers an outstanding read: its thread waits for it, nothing is buffered for
  // it yet, and its request is not still on offer.
  // (Array selects are computed outside the properties: Verilator 5.006 fails on them.)
  logic [ThW-1:0] sva_rsp_th;
  logic           sva_rsp_ok, sva_stk_ok, sva_ro_fin;
  always_comb begin
    sva_rsp_th = mem_rsp_id_i[ThW-1:0];
    sva_rsp_ok = (32'(mem_rsp_id_i) < Threads) && (th_state_q[sva_rsp_th] == ThWait)
              && !rsp_full_q[sva_rsp_th] && !(rq_v_q && rq_id_q == sva_rsp_th);
    sva_stk_ok = (32'(th_sp_q[s3_th_q]) < STACK_DEPTH);
    sva_ro_fin = (th_state_q[f_th_q] == ThFin);
  end
  `ASSUME(a_rsp_expected,
      mem_rsp_valid_i |-> sva_rsp_ok)
  // Records are 16-byte aligned.
  `ASSERT(a_req_aligned,
      mem_req_valid_o |-> (mem_req_addr_o[3:0] == 4'd0))
  // The job's kind is one of the three and agrees with a Table 7.4 word's type bit.
  `ASSUME(a_job_kind,
      (job_valid_i && job_ready_o) |->
        (job_kind_i != 2'd3
         && (job_kind_i == PG_JOB_FG || job_bits_i[1] == (job_kind_i == PG_JOB_IS_RAVG))))
  // Configuration limits; the stack never overflows.
  `ASSUME(a_cfg_k,
      busy_o |-> (cfg_i.indirect.k <= 8'(K_MAX) && cfg_i.caustic.k <= 8'(K_MAX)))
  `ASSERT(a_stack,
      stk_we |-> sva_stk_ok)
  // No read-after-write hazard in the banks: two ops of one thread are never in adjacent
  // stages (a bank's row is read one stage before it is written).
  logic sva_raw;
  always_comb begin
    sva_raw = iv_q[0] && bank_re[0] && (ith_q[0] == s3_th_q);
    for (int b = 1; b < Banks; b++) begin
      if (iv_q[b] && iv_q[b-1] && ith_q[b] == ith_q[b-1]) begin
        sva_raw = 1'b1;
      end
    end
  end
  `ASSERT(a_no_raw,
      !sva_raw)
  // Read-out rows arrive only after the previous row's last entry is being consumed.
  `ASSERT(a_row_order,
      (ro_any && f_rowv_q) |-> (f_cons && f_idx_q[RowIW-1:0] == RowIW'(Row - 1)))
  // Read-out ops belong to the finish unit's thread.
  `ASSERT(a_ro_thread,
      (s3_v_q && s3_ro_q) |-> (s3_th_q == f_th_q && sva_ro_fin))
`endif

endmodule : pm_pg_processor
