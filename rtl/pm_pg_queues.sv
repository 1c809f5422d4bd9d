// Photon gatherer request queues and queue selector (seed section 7.3.4, Figure 7.3): 17 hashed
// final-gather queues of 128 slots, one caustic queue and one importance-sampling/Ravg queue,
// and the selector that drains one queue at a time into a job stream for the photon
// processors. Cycle model pm_model::hw::pg_queues::PgQueues (model/src/hw/pg_queues.rs),
// stimulus testbench/src/stim/pg_queues.rs, lockstep test testbench/tests/pg_queues.rs; the
// policy's untimed reference is pm_model::gatherer::queues::HashedQueues. Rules in
// docs/gatherer.md, "Queues" and "Selector".
//
// Storage. The 17 hash queues are regions of one NumFg*FgSlots-entry array (queue q owns
// entries q*FgSlots ..), the caustic and IS/Ravg queues regions of one 2*CisSlots-entry array;
// each queue has a read pointer, a write pointer and a fill count in flip-flops. At most one
// final gather and one controller request are pushed, and one job popped, per cycle, so each
// array needs exactly one write port and one read port: a registered-read, read-first 1R1W
// memory without reset of its contents (the contract of pm_sram_1r1w; the two arrays below are
// written in that style until the primitive is on main, then become its instances).
//
// Head prefetch. Every cycle the array that holds the next cycle's selected queue reads that
// queue's head after this cycle's pop (raddr = base + rptr, advanced by one when the selected
// queue is popped now), so the read register holds the selected head when it is offered. A
// push that writes the very slot being read (the queue is, or is about to become, empty) is
// caught by a bypass register that holds the pushed word for one cycle (read-first memory).
//
// Timing contract:
// - fg (Table 7.3 rc_fg_hit) goes to hash queue queue_of(y) (hash.rs: (cx + 3 cy + 9 cz)
//   mod 17 of the y cell), or to queue 0 when cfg_reorder_i is low (the "one FIFO"
//   configuration). fg_ready_o = that queue is not full (and, with TileFlush, no flush is in
//   progress): combinational in fg_i, independent of job_ready_i.
// - req (Table 7.4 pg_req) goes to the caustic queue (type 0) or the IS/Ravg queue (type 1);
//   req_ready_o = that queue is not full.
// - No fall-through: a word pushed at an edge can be offered from the next cycle on. A full
//   queue takes no push even in a cycle in which it is popped.
// - Selector (registers sel_q, sel_valid_q): job_valid_o = sel_valid_q and queue sel_q not
//   empty; job_bits_o is its head (zero-extended; zero while job_valid_o is low). A cycle in
//   which no job is offered registers a pick from the current fills: the fullest hash queue
//   (ties to the lowest index), else the fuller of caustic and IS/Ravg (ties to caustic).
//   The selected queue is drained until empty ("a single queue is drained until empty before
//   another queue is selected"); final gathers have priority when a queue is selected. One
//   bubble per selection; no path from job_ready_i to any output.
// - tile_end (valid/ready marker of the fg stream): accepted in the cycle it is offered; it
//   does nothing to the queues, so the next tile's requests enter at once (two tiles in
//   flight). See docs/gatherer.md, "Tile end".
//
// Parameters CisPreempt and TileFlush restore the policies this block had before issue 10, for
// comparison (pm_pg_queues_legacy sets both): CisPreempt = 1 re-selects after every pop of a
// caustic or IS/Ravg job while some hash queue holds a request; TileFlush = 1 makes a tile-end
// marker close the fg input (flush_o) until every hash queue is empty, then accepts it.
`include "pm_assert.svh"

module pm_pg_queues
  import pm_pkg::*;
#(
  parameter int unsigned NumFg      = FG_QUEUES,
  parameter int unsigned FgSlots    = QUEUE_SLOTS,
  parameter int unsigned CisSlots   = CIS_QUEUE_SLOTS,
  parameter bit          CisPreempt = 1'b0,
  parameter bit          TileFlush  = 1'b0,
  localparam int unsigned JobW      = (RC_FG_HIT_W > PG_REQ_W) ? RC_FG_HIT_W : PG_REQ_W,
  localparam int unsigned NumQ      = NumFg + 2,
  localparam int unsigned SelW      = $clog2(NumQ),
  localparam int unsigned CntW      = 8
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
  // IS/Ravg = NumFg + 1), the selection and the flush state (always 0 without TileFlush).
  output logic [NumQ*CntW-1:0]   counts_o,
  output logic                   sel_valid_o,
  output logic [SelW-1:0]        sel_o,
  output logic                   flush_o
);

  localparam int unsigned QC       = NumFg;      // caustic queue index
  localparam int unsigned QI       = NumFg + 1;  // IS/Ravg queue index
  localparam int unsigned CellW    = 16 - HASH_SHIFT;
  localparam int unsigned MaxSlots = (FgSlots > CisSlots) ? FgSlots : CisSlots;
  localparam int unsigned PtrW     = $clog2(MaxSlots);
  localparam int unsigned FgDepth  = NumFg * FgSlots;
  localparam int unsigned CisDepth = 2 * CisSlots;
  localparam int unsigned FgAW     = $clog2(FgDepth);
  localparam int unsigned CisAW    = $clog2(CisDepth);

  // Per-queue pointers and fills (the only per-queue state in flip-flops).
  logic [PtrW-1:0] rptr_q [NumQ];
  logic [PtrW-1:0] rptr_d [NumQ];
  logic [PtrW-1:0] wptr_q [NumQ];
  logic [PtrW-1:0] wptr_d [NumQ];
  logic [CntW-1:0] cnt_q  [NumQ];
  logic [CntW-1:0] cnt_d  [NumQ];

  logic [NumQ-1:0] q_push, q_pop, q_full, q_empty;
  logic [SelW-1:0] sel_q, sel_d, pick;
  logic            sel_valid_q, sel_valid_d, pick_valid;
  logic            flush_q;
  logic [SelW-1:0] fg_tgt, req_tgt;
  logic            req_is_ravg;
  logic            fg_push, req_push;
  logic            fg_any, job_hs, sel_is_cis;
  /* verilator lint_off UNUSEDSIGNAL */
  rc_fg_hit_t      fg_pkt;  // only y selects the queue
  /* verilator lint_on UNUSEDSIGNAL */

  function automatic int unsigned slots_of(input int unsigned q);
    return (q < NumFg) ? FgSlots : CisSlots;
  endfunction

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
  assign fg_tgt      = cfg_reorder_i ? fg_hash(fg_pkt.y) : '0;
  assign req_is_ravg = req_i[PG_REQ_TYPE_LSB];
  assign req_tgt     = req_is_ravg ? SelW'(QI) : SelW'(QC);

  // ---------------------------------------------------------------- fills and handshakes
  for (genvar i = 0; i < NumQ; i++) begin : g_state
    assign q_full[i]  = (cnt_q[i] == CntW'(slots_of(i)));
    assign q_empty[i] = (cnt_q[i] == '0);
  end

  assign fg_ready_o  = !flush_q && !q_full[fg_tgt];
  assign req_ready_o = !q_full[req_tgt];
  assign fg_push     = fg_valid_i && fg_ready_o;
  assign req_push    = req_valid_i && req_ready_o;

  always_comb begin
    q_push = '0;
    if (fg_push) begin
      q_push[fg_tgt] = 1'b1;
    end
    if (req_push) begin
      q_push[req_tgt] = 1'b1;
    end
  end

  assign job_valid_o = sel_valid_q && !q_empty[sel_q];
  assign job_hs      = job_valid_o && job_ready_i;
  assign sel_is_cis  = (sel_q == SelW'(QC)) || (sel_q == SelW'(QI));

  always_comb begin
    q_pop = '0;
    if (job_hs) begin
      q_pop[sel_q] = 1'b1;
    end
  end

  for (genvar i = 0; i < NumQ; i++) begin : g_next
    localparam logic [PtrW-1:0] Last = PtrW'(slots_of(i) - 1);
    assign wptr_d[i] = !q_push[i] ? wptr_q[i] : (wptr_q[i] == Last) ? '0 : wptr_q[i] + 1'b1;
    assign rptr_d[i] = !q_pop[i]  ? rptr_q[i] : (rptr_q[i] == Last) ? '0 : rptr_q[i] + 1'b1;
    always_comb begin
      case ({q_push[i], q_pop[i]})
        2'b10:   cnt_d[i] = cnt_q[i] + 1'b1;
        2'b01:   cnt_d[i] = cnt_q[i] - 1'b1;
        default: cnt_d[i] = cnt_q[i];
      endcase
    end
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
      if (cnt_q[i] > best) begin
        best       = cnt_q[i];
        pick       = SelW'(i);
        pick_valid = 1'b1;
      end
    end
    if (!pick_valid) begin
      if (!q_empty[QC] && cnt_q[QC] >= cnt_q[QI]) begin
        pick       = SelW'(QC);
        pick_valid = 1'b1;
      end else if (!q_empty[QI]) begin
        pick       = SelW'(QI);
        pick_valid = 1'b1;
      end
    end
  end

  assign fg_any = |(~q_empty[NumFg-1:0]);

  // Drain until empty: a new pick only in a cycle without an offered job (or, with
  // CisPreempt, right after a caustic or IS/Ravg handshake while a hash queue is non-empty).
  always_comb begin
    sel_d       = sel_q;
    sel_valid_d = sel_valid_q;
    if (!job_valid_o || (CisPreempt && job_hs && sel_is_cis && fg_any)) begin
      sel_d       = pick;
      sel_valid_d = pick_valid;
    end
  end

  // ---------------------------------------------------------------- storage
  logic                   fg_we, fg_re, cis_we, cis_re;
  logic [FgAW-1:0]        fg_waddr, fg_raddr;
  logic [CisAW-1:0]       cis_waddr, cis_raddr;
  logic [PtrW-1:0]        rd_ptr;
  logic                   rd_adv;
  logic [RC_FG_HIT_W-1:0] fg_rdata, fg_bdata_q, fg_head;
  logic [PG_REQ_W-1:0]    cis_rdata, cis_bdata_q, cis_head;
  logic                   fg_byp_d, fg_byp_q, cis_byp_d, cis_byp_q;

  // The next cycle's head: the next selection's read pointer after this cycle's pop (only the
  // selected queue is popped, and with CisPreempt a re-pick is a different queue).
  assign rd_adv = job_hs && (sel_d == sel_q);
  always_comb begin
    logic [PtrW-1:0] last;
    last   = (int'(sel_d) < NumFg) ? PtrW'(FgSlots - 1) : PtrW'(CisSlots - 1);
    rd_ptr = rptr_q[sel_d];
    if (rd_adv) begin
      rd_ptr = (rd_ptr == last) ? '0 : rd_ptr + 1'b1;
    end
  end

  assign fg_we     = fg_push;
  assign fg_waddr  = FgAW'(fg_tgt) * FgAW'(FgSlots) + FgAW'(wptr_q[fg_tgt]);
  assign fg_re     = sel_valid_d && (int'(sel_d) < NumFg);
  assign fg_raddr  = FgAW'(sel_d) * FgAW'(FgSlots) + FgAW'(rd_ptr);
  assign cis_we    = req_push;
  assign cis_waddr = (req_is_ravg ? CisAW'(CisSlots) : '0) + CisAW'(wptr_q[req_tgt]);
  assign cis_re    = sel_valid_d && (int'(sel_d) >= NumFg);
  assign cis_raddr = ((sel_d == SelW'(QI)) ? CisAW'(CisSlots) : '0) + CisAW'(rd_ptr);

  // A push into the slot being read: the read-first memory returns the old word, so the
  // pushed word is held for the cycle in which it is the head.
  assign fg_byp_d  = fg_we && fg_re && (fg_waddr == fg_raddr);
  assign cis_byp_d = cis_we && cis_re && (cis_waddr == cis_raddr);

  // Registered-read, read-first 1R1W arrays without reset (pm_sram_1r1w's contract).
  logic [RC_FG_HIT_W-1:0] fg_mem_q [FgDepth];
  logic [RC_FG_HIT_W-1:0] fg_rdata_q;
  always_ff @(posedge clk_i) begin
    if (fg_we) begin
      fg_mem_q[fg_waddr] <= fg_i;
    end
    if (fg_re) begin
      fg_rdata_q <= fg_mem_q[fg_raddr];
    end
  end
  assign fg_rdata = fg_rdata_q;

  logic [PG_REQ_W-1:0] cis_mem_q [CisDepth];
  logic [PG_REQ_W-1:0] cis_rdata_q;
  always_ff @(posedge clk_i) begin
    if (cis_we) begin
      cis_mem_q[cis_waddr] <= req_i;
    end
    if (cis_re) begin
      cis_rdata_q <= cis_mem_q[cis_raddr];
    end
  end
  assign cis_rdata = cis_rdata_q;

  // Bypass data: no reset, only read while its flag is set.
  always_ff @(posedge clk_i) begin
    if (fg_byp_d) begin
      fg_bdata_q <= fg_i;
    end
    if (cis_byp_d) begin
      cis_bdata_q <= req_i;
    end
  end

  assign fg_head  = fg_byp_q ? fg_bdata_q : fg_rdata;
  assign cis_head = cis_byp_q ? cis_bdata_q : cis_rdata;

  // ---------------------------------------------------------------- job port
  assign job_kind_o = !job_valid_o ? 2'd0 :
                      (sel_q == SelW'(QC)) ? 2'd1 :
                      (sel_q == SelW'(QI)) ? 2'd2 : 2'd0;
  assign job_bits_o = !job_valid_o ? '0 : sel_is_cis ? JobW'(cis_head) : JobW'(fg_head);

  // ---------------------------------------------------------------- tile end
  if (TileFlush) begin : g_flush
    logic flush_d;
    assign tile_end_ready_o = flush_q && !fg_any;
    always_comb begin
      flush_d = flush_q;
      if (!flush_q && tile_end_valid_i) begin
        flush_d = 1'b1;
      end else if (flush_q && tile_end_valid_i && !fg_any) begin
        flush_d = 1'b0;
      end
    end
    always_ff @(posedge clk_i or negedge rst_ni) begin
      if (!rst_ni) begin
        flush_q <= 1'b0;
      end else begin
        flush_q <= flush_d;
      end
    end
  end else begin : g_no_flush
    // The marker is taken at once and leaves the queues alone.
    assign tile_end_ready_o = 1'b1;
    assign flush_q          = 1'b0;
  end

  // ---------------------------------------------------------------- registers
  always_ff @(posedge clk_i or negedge rst_ni) begin
    if (!rst_ni) begin
      for (int unsigned i = 0; i < NumQ; i++) begin
        rptr_q[i] <= '0;
        wptr_q[i] <= '0;
        cnt_q[i]  <= '0;
      end
      sel_q       <= '0;
      sel_valid_q <= 1'b0;
      fg_byp_q    <= 1'b0;
      cis_byp_q   <= 1'b0;
    end else begin
      for (int unsigned i = 0; i < NumQ; i++) begin
        rptr_q[i] <= rptr_d[i];
        wptr_q[i] <= wptr_d[i];
        cnt_q[i]  <= cnt_d[i];
      end
      sel_q       <= sel_d;
      sel_valid_q <= sel_valid_d;
      fg_byp_q    <= fg_byp_d;
      cis_byp_q   <= cis_byp_d;
    end
  end

  for (genvar i = 0; i < NumQ; i++) begin : g_counts
    assign counts_o[i*CntW +: CntW] = cnt_q[i];
  end
  assign sel_valid_o = sel_valid_q;
  assign sel_o       = sel_q;
  assign flush_o     = flush_q;

  // Pushes only into queues with room, pops only from the selected non-empty queue.
  `ASSERT(a_fg_room, fg_push |-> !q_full[fg_tgt])
  `ASSERT(a_req_room, req_push |-> !q_full[req_tgt])
  `ASSERT(a_pop_nonempty, job_hs |-> !q_empty[sel_q])
  `ASSERT(a_one_pop, $onehot0(q_pop))
  `ASSERT(a_sel_range, sel_valid_q |-> (int'(sel_q) < NumQ))
  // Drain until empty: an offered queue stays selected (without CisPreempt).
  `ASSERT(a_drain_until_empty, (!CisPreempt && job_valid_o) |=> (sel_valid_q && $stable(sel_q)))
  // Final gathers first: a pick made while a hash queue holds a request is a hash queue.
  `ASSERT(a_fg_first, fg_any |-> (pick_valid && int'(pick) < NumFg))
  // Every read and write stays inside its array.
  `ASSERT(a_fg_addr,
          (!fg_we || int'(fg_waddr) < FgDepth) && (!fg_re || int'(fg_raddr) < FgDepth))
  `ASSERT(a_cis_addr,
          (!cis_we || int'(cis_waddr) < CisDepth) && (!cis_re || int'(cis_raddr) < CisDepth))
  // No final gather enters during a flush.
  `ASSERT(a_flush_closed, flush_q |-> !fg_ready_o)
  // Handshake stability: an offered job stays offered and unchanged until taken; the
  // producers hold their offers likewise.
  `ASSERT(a_job_stable, (job_valid_o && !job_ready_i) |=>
                        (job_valid_o && $stable(job_bits_o) && $stable(job_kind_o)))
  `ASSUME(a_fg_stable, (fg_valid_i && !fg_ready_o) |=> (fg_valid_i && $stable(fg_i)))
  `ASSUME(a_req_stable, (req_valid_i && !req_ready_o) |=> (req_valid_i && $stable(req_i)))
  `ASSUME(a_tile_end_stable, (tile_end_valid_i && !tile_end_ready_o) |=> tile_end_valid_i)
  // The marker closes the fg stream: no fg offered alongside it.
  `ASSUME(a_tile_end_alone, tile_end_valid_i |-> !fg_valid_i)
  `ASSERT_KNOWN(a_known_job_valid, job_valid_o)
  `ASSERT_KNOWN(a_known_ready, {fg_ready_o, req_ready_o, tile_end_ready_o})
  // Slots fit the 8-bit fills and give pointers of at least one bit.
  `ASSERT_INIT(a_slots, FgSlots >= 2 && FgSlots < 256 && CisSlots >= 2 && CisSlots < 256)

endmodule : pm_pg_queues
