// Photon gatherer request queues and queue selector (seed section 7.3.4, Figure 7.3): 17 hashed
// final-gather queues of 128 slots, one caustic queue and one importance-sampling/Ravg queue,
// and the selector that drains one queue at a time into a job stream for the photon
// processors. The Rust cycle model is pm_model::gatherer::queues::PgQueues; the rules are in
// docs/gatherer.md, "Queues" and "Selector".
//
// - fg (Table 7.3 rc_fg_hit from the ray caster) goes to hash queue queue_of(y) (hash.rs:
//   (cx + 3 cy + 9 cz) mod 17 of the y cell), or to queue 0 when cfg_reorder_i is low (the
//   "one FIFO" configuration). fg_ready_o is that queue's ready, and low while a tile end is
//   being flushed.
// - req (Table 7.4 pg_req bus from the controller) goes to the caustic queue (type 0) or the
//   IS/Ravg queue (type 1); req_ready_o is that queue's ready.
// - The selector (registers sel_q, sel_valid_q) offers the head of the selected queue on the
//   job port. When the selected queue is empty (or none is selected) it spends one cycle
//   selecting: the fullest final-gather queue (ties to the lowest index), else the fuller of
//   caustic and IS/Ravg (ties to caustic). A final-gather queue is drained until empty; a
//   caustic or IS/Ravg queue until empty or until, after a pop, some final-gather queue holds a
//   request (final gathers have priority whatever the fill).
// - tile_end: a valid/ready marker in the fg stream after a tile's last request. It sets
//   flush_q, which closes the fg input; the marker is accepted (tile_end_ready_o) once every
//   hash queue is empty, i.e. every final gather of the tile has been dispatched.
module pm_pg_queues
  import pm_pkg::*;
#(
  parameter int unsigned NumFg    = FG_QUEUES,
  parameter int unsigned FgSlots  = QUEUE_SLOTS,
  parameter int unsigned CisSlots = CIS_QUEUE_SLOTS,
  localparam int unsigned JobW    = (RC_FG_HIT_W > PG_REQ_W) ? RC_FG_HIT_W : PG_REQ_W,
  localparam int unsigned NumQ    = NumFg + 2,
  localparam int unsigned SelW    = $clog2(NumQ),
  localparam int unsigned CntW    = 8
) (
  input  logic                   clk_i,
  input  logic                   rst_ni,
  // Static: 1 = hashed reordering, 0 = every final gather into queue 0.
  input  logic                   cfg_reorder_i,
  // Final-gather hits from the ray caster (Table 7.3).
  input  logic                   fg_valid_i,
  output logic                   fg_ready_o,
  input  logic [RC_FG_HIT_W-1:0] fg_i,
  // Caustic and IS/Ravg requests from the controller (Table 7.4 bus).
  input  logic                   req_valid_i,
  output logic                   req_ready_o,
  input  logic [PG_REQ_W-1:0]    req_i,
  // End-of-tile marker of the fg stream.
  input  logic                   tile_end_valid_i,
  output logic                   tile_end_ready_o,
  // Jobs to the photon processors: kind 0 final gather, 1 caustic, 2 IS/Ravg.
  output logic                   job_valid_o,
  input  logic                   job_ready_i,
  output logic [1:0]             job_kind_o,
  output logic [JobW-1:0]        job_bits_o,
  // Observability: fill of every queue (8 bits each, queue 0 lowest, caustic = NumFg,
  // IS/Ravg = NumFg + 1), the selection and the flush state.
  output logic [NumQ*CntW-1:0]   counts_o,
  output logic                   sel_valid_o,
  output logic [SelW-1:0]        sel_o,
  output logic                   flush_o
);

  localparam int unsigned QC = NumFg;      // caustic queue index
  localparam int unsigned QI = NumFg + 1;  // IS/Ravg queue index
  localparam int unsigned CellW = 16 - HASH_SHIFT;

  logic [NumQ-1:0]       q_push, q_ready, q_valid, q_pop;
  logic [CntW-1:0]       q_count [NumQ];
  logic [JobW-1:0]       q_head  [NumQ];
  logic [SelW-1:0]       sel_q, sel_d, pick;
  logic                  sel_valid_q, sel_valid_d, pick_valid;
  logic                  flush_q, flush_d;
  logic [SelW-1:0]       fg_q_idx;
  logic                  req_is_ravg;
  logic                  fg_any, fg_all_empty, job_hs, sel_is_cis;
  /* verilator lint_off UNUSEDSIGNAL */
  rc_fg_hit_t            fg_pkt;  // only y selects the queue
  /* verilator lint_on UNUSEDSIGNAL */

  // ---------------------------------------------------------------- hash (model: hash.rs)
  function automatic logic [SelW-1:0] fg_hash(input pos3_t y);
    logic [CellW-1:0] cx, cy, cz;
    logic [15:0] s;
    cx = y.x[15:HASH_SHIFT];
    cy = y.y[15:HASH_SHIFT];
    cz = y.z[15:HASH_SHIFT];
    s = 16'(cx) + 16'(3) * 16'(cy) + 16'(9) * 16'(cz);
    return SelW'(s % 16'(NumFg));
  endfunction

  assign fg_pkt      = rc_fg_hit_t'(fg_i);
  assign fg_q_idx    = cfg_reorder_i ? fg_hash(fg_pkt.y) : '0;
  assign req_is_ravg = req_i[PG_REQ_TYPE_LSB];

  // ---------------------------------------------------------------- input routing
  always_comb begin
    q_push = '0;
    if (fg_valid_i && !flush_q) begin
      q_push[fg_q_idx] = 1'b1;
    end
    if (req_valid_i) begin
      q_push[req_is_ravg ? QI : QC] = 1'b1;
    end
  end
  assign fg_ready_o  = !flush_q && q_ready[fg_q_idx];
  assign req_ready_o = q_ready[req_is_ravg ? QI : QC];

  // ---------------------------------------------------------------- the queues
  for (genvar i = 0; i < NumFg; i++) begin : g_fg
    logic [RC_FG_HIT_W-1:0] head;
    logic [$clog2(FgSlots+1)-1:0] cnt;
    pm_fifo #(.Width(RC_FG_HIT_W), .Depth(FgSlots)) u_fifo (
      .clk_i, .rst_ni,
      .valid_i(q_push[i]), .ready_o(q_ready[i]), .data_i(fg_i),
      .valid_o(q_valid[i]), .ready_i(q_pop[i]), .data_o(head),
      .count_o(cnt)
    );
    assign q_head[i]  = JobW'(head);
    assign q_count[i] = CntW'(cnt);
  end

  for (genvar i = QC; i <= QI; i++) begin : g_cis
    logic [PG_REQ_W-1:0] head;
    logic [$clog2(CisSlots+1)-1:0] cnt;
    pm_fifo #(.Width(PG_REQ_W), .Depth(CisSlots)) u_fifo (
      .clk_i, .rst_ni,
      .valid_i(q_push[i]), .ready_o(q_ready[i]), .data_i(req_i),
      .valid_o(q_valid[i]), .ready_i(q_pop[i]), .data_o(head),
      .count_o(cnt)
    );
    assign q_head[i]  = JobW'(head);
    assign q_count[i] = CntW'(cnt);
  end

  // ---------------------------------------------------------------- selector
  // The fullest non-empty final-gather queue (lowest index on ties), else the fuller of the
  // caustic and IS/Ravg queues (caustic on ties).
  always_comb begin
    logic [CntW-1:0] best;
    pick       = '0;
    pick_valid = 1'b0;
    best       = '0;
    for (int unsigned i = 0; i < NumFg; i++) begin
      if (q_count[i] > best) begin
        best       = q_count[i];
        pick       = SelW'(i);
        pick_valid = 1'b1;
      end
    end
    if (!pick_valid) begin
      if (q_count[QC] != '0 && q_count[QC] >= q_count[QI]) begin
        pick       = SelW'(QC);
        pick_valid = 1'b1;
      end else if (q_count[QI] != '0) begin
        pick       = SelW'(QI);
        pick_valid = 1'b1;
      end
    end
  end

  always_comb begin
    fg_any = 1'b0;
    for (int unsigned i = 0; i < NumFg; i++) begin
      fg_any |= q_valid[i];
    end
  end
  assign fg_all_empty = !fg_any;

  assign job_valid_o = sel_valid_q && q_valid[sel_q];
  assign job_hs      = job_valid_o && job_ready_i;
  assign sel_is_cis  = (sel_q == SelW'(QC)) || (sel_q == SelW'(QI));
  assign job_kind_o  = !job_valid_o ? 2'd0 :
                       (sel_q == SelW'(QC)) ? 2'd1 :
                       (sel_q == SelW'(QI)) ? 2'd2 : 2'd0;
  assign job_bits_o  = job_valid_o ? q_head[sel_q] : '0;

  always_comb begin
    q_pop = '0;
    if (job_hs) begin
      q_pop[sel_q] = 1'b1;
    end
  end

  always_comb begin
    sel_d       = sel_q;
    sel_valid_d = sel_valid_q;
    if (!job_valid_o || (job_hs && sel_is_cis && fg_any)) begin
      sel_d       = pick;
      sel_valid_d = pick_valid;
    end
  end

  // ---------------------------------------------------------------- tile end
  assign tile_end_ready_o = flush_q && fg_all_empty;
  always_comb begin
    flush_d = flush_q;
    if (!flush_q && tile_end_valid_i) begin
      flush_d = 1'b1;
    end else if (flush_q && tile_end_valid_i && fg_all_empty) begin
      flush_d = 1'b0;
    end
  end

  always_ff @(posedge clk_i or negedge rst_ni) begin
    if (!rst_ni) begin
      sel_q       <= '0;
      sel_valid_q <= 1'b0;
      flush_q     <= 1'b0;
    end else begin
      sel_q       <= sel_d;
      sel_valid_q <= sel_valid_d;
      flush_q     <= flush_d;
    end
  end

  for (genvar i = 0; i < NumQ; i++) begin : g_counts
    assign counts_o[i*CntW +: CntW] = q_count[i];
  end
  assign sel_valid_o = sel_valid_q;
  assign sel_o       = sel_q;
  assign flush_o     = flush_q;

`ifndef SYNTHESIS
  // Pushes only into queues with room, pops only from the selected non-empty queue.
  a_push_room : assert property (@(posedge clk_i) disable iff (!rst_ni)
      (fg_valid_i && fg_ready_o) |-> q_ready[fg_q_idx]);
  a_req_room : assert property (@(posedge clk_i) disable iff (!rst_ni)
      (req_valid_i && req_ready_o) |-> q_ready[req_is_ravg ? QI : QC]);
  a_pop_nonempty : assert property (@(posedge clk_i) disable iff (!rst_ni)
      job_hs |-> q_valid[sel_q]);
  a_one_pop : assert property (@(posedge clk_i) disable iff (!rst_ni)
      $onehot0(q_pop));
  a_sel_range : assert property (@(posedge clk_i) disable iff (!rst_ni)
      sel_valid_q |-> (int'(sel_q) < NumQ));
  // No final gather enters during a flush.
  a_flush_closed : assert property (@(posedge clk_i) disable iff (!rst_ni)
      flush_q |-> !fg_ready_o);
  // Handshake stability: an offered job stays offered and unchanged until taken; the
  // producers' offers likewise.
  a_job_stable : assert property (@(posedge clk_i) disable iff (!rst_ni)
      (job_valid_o && !job_ready_i) |=> (job_valid_o && $stable(job_bits_o)
                                         && $stable(job_kind_o)));
  a_fg_stable : assert property (@(posedge clk_i) disable iff (!rst_ni)
      (fg_valid_i && !fg_ready_o) |=> (fg_valid_i && $stable(fg_i)));
  a_req_stable : assert property (@(posedge clk_i) disable iff (!rst_ni)
      (req_valid_i && !req_ready_o) |=> (req_valid_i && $stable(req_i)));
  a_tile_end_stable : assert property (@(posedge clk_i) disable iff (!rst_ni)
      (tile_end_valid_i && !tile_end_ready_o) |=> tile_end_valid_i);
  // The marker closes the fg stream: no fg offered alongside it.
  a_tile_end_alone : assert property (@(posedge clk_i) disable iff (!rst_ni)
      tile_end_valid_i |-> !fg_valid_i);
`endif

endmodule : pm_pg_queues
