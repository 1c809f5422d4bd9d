// The photon gatherer's shared cache (seed section 7.3.4: the photon processors "with a shared
// cache"; geometry and policy are ours, docs/gatherer.md "Cache"): NumPorts record-read ports
// (the processors' memory side: one 16-byte record per request, one outstanding request per
// port), a round-robin arbiter (pm_rr_arbiter), a set-associative, tree-pseudo-LRU,
// allocate-on-miss cache, and a line-fill port to the photon-map memory. Cycle model:
// pm_model::gatherer::pg_cache::PgCache, which makes every tag and replacement decision through
// pm_model::gatherer::cache::SetAssocCache.
//
// One request at a time (blocking):
//   S_IDLE  the arbiter's winner is accepted (req_ready_o) and latched;
//   S_LOOK  tag compare; a hit answers in this cycle (rsp_valid_o of that port, the record on
//           rsp_data_o) and touches the way; a miss counts and goes to S_MREQ;
//   S_MREQ  mem_req_valid_o with the line's byte address until mem_req_ready_i;
//   S_MWAIT waits for mem_rsp_valid_i, writes the line into the victim way (lowest invalid way,
//           else the PLRU victim) and touches it;
//   S_RESP  answers from the filled line.
// A hit takes 2 cycles from acceptance to answer; a miss 4 plus the memory's latency.
// rsp_data_o and mem_req_addr_o are zero while not valid.
module pm_pg_cache
  import pm_pkg::*;
#(
  parameter int unsigned NumPorts = PG_PROCESSORS,
  parameter int unsigned Bytes    = CACHE_BYTES,
  parameter int unsigned Line     = CACHE_LINE_BYTES,
  parameter int unsigned Ways     = CACHE_WAYS,
  localparam int unsigned Sets    = Bytes / (Line * Ways),
  localparam int unsigned OffW    = $clog2(Line),
  localparam int unsigned SetW    = (Sets > 1) ? $clog2(Sets) : 1,
  localparam int unsigned TagW    = 32 - OffW - $clog2(Sets),
  localparam int unsigned WayW    = (Ways > 1) ? $clog2(Ways) : 1,
  localparam int unsigned LineW   = Line * 8,
  localparam int unsigned RecPerLine = Line / 16,
  localparam int unsigned RecW    = (RecPerLine > 1) ? $clog2(RecPerLine) : 1,
  localparam int unsigned IdxW    = (NumPorts > 1) ? $clog2(NumPorts) : 1
) (
  input  logic                     clk_i,
  input  logic                     rst_ni,
  // Record reads from the processors.
  input  logic [NumPorts-1:0]      req_valid_i,
  output logic [NumPorts-1:0]      req_ready_o,
  input  logic [NumPorts*32-1:0]   req_addr_i,
  output logic [NumPorts-1:0]      rsp_valid_o,
  output logic [127:0]             rsp_data_o,
  // Line fills from memory.
  output logic                     mem_req_valid_o,
  input  logic                     mem_req_ready_i,
  output logic [31:0]              mem_req_addr_o,
  input  logic                     mem_rsp_valid_i,
  input  logic [LineW-1:0]         mem_rsp_data_i,
  // Counters (wrap at 2^32).
  output logic [31:0]              hits_o,
  output logic [31:0]              misses_o,
  output logic [31:0]              bytes_o,
  output logic [2:0]               state_o
);

  typedef enum logic [2:0] {
    S_IDLE  = 3'd0,
    S_LOOK  = 3'd1,
    S_MREQ  = 3'd2,
    S_MWAIT = 3'd3,
    S_RESP  = 3'd4
  } state_e;

  state_e          state_q, state_d;
  logic [31:0]     addr_q, addr_d;
  logic [IdxW-1:0] who_q, who_d;
  logic [WayW-1:0] way_q, way_d;
  logic [31:0]     hits_q, hits_d, misses_q, misses_d;

  logic [TagW-1:0]  tag_q   [Sets][Ways];
  logic [Ways-1:0]  valid_q [Sets];
  logic [Ways-1:0]  plru_q  [Sets];  // bit n = tree node n (bit 0 unused)
  logic [LineW-1:0] data_q  [Sets][Ways];

  // Arbiter over the ports, acknowledged when the winner is accepted.
  logic [NumPorts-1:0] gnt;
  logic                arb_valid, arb_ack;
  logic [IdxW-1:0]     arb_idx;
  pm_rr_arbiter #(.N(NumPorts)) u_arb (
    .clk_i, .rst_ni,
    .req_i(state_q == S_IDLE ? req_valid_i : '0),
    .ack_i(arb_ack),
    .gnt_o(gnt),
    .valid_o(arb_valid),
    .idx_o(arb_idx)
  );
  assign arb_ack     = arb_valid;  // S_IDLE always takes the winner
  assign req_ready_o = gnt;

  // Address fields of the latched request.
  logic [SetW-1:0] set;
  logic [TagW-1:0] tag;
  logic [RecW-1:0] rec;
  if (Sets > 1) begin : g_set
    assign set = addr_q[OffW +: SetW];
  end else begin : g_noset
    assign set = '0;
  end
  assign tag = addr_q[31 -: TagW];
  if (RecPerLine > 1) begin : g_rec
    assign rec = addr_q[4 +: RecW];
  end else begin : g_norec
    assign rec = '0;
  end

  // Tag compare.
  logic            hit;
  logic [WayW-1:0] hit_way;
  always_comb begin
    hit     = 1'b0;
    hit_way = '0;
    for (int unsigned w = 0; w < Ways; w++) begin
      if (!hit && valid_q[set][w] && tag_q[set][w] == tag) begin
        hit     = 1'b1;
        hit_way = WayW'(w);
      end
    end
  end

  // Victim: lowest invalid way, else follow the tree bits from the root.
  logic [WayW-1:0] victim;
  always_comb begin
    logic found;
    int unsigned node;
    found  = 1'b0;
    victim = '0;
    node   = 1;
    for (int unsigned w = 0; w < Ways; w++) begin
      if (!found && !valid_q[set][w]) begin
        found  = 1'b1;
        victim = WayW'(w);
      end
    end
    if (!found) begin
      for (int unsigned l = 0; l < WayW; l++) begin
        if (Ways > 1) begin
          node = 2 * node + int'(plru_q[set][node[WayW-1:0]]);
        end
      end
      victim = WayW'(node - Ways);
    end
  end

  // The tree bits of `set` after touching way `w`: every node on the path points away from it.
  function automatic logic [Ways-1:0] touched(input logic [Ways-1:0] bits,
                                              input logic [WayW-1:0] w);
    logic [Ways-1:0] b;
    int unsigned node;
    b    = bits;
    node = int'(w) + Ways;
    for (int unsigned l = 0; l < WayW; l++) begin
      if (Ways > 1) begin
        b[node[WayW:1]] = !node[0];
        node = node / 2;
      end
    end
    return b;
  endfunction

  logic [LineW-1:0] line_out;
  assign line_out = data_q[set][state_q == S_LOOK ? hit_way : way_q];

  always_comb begin
    state_d  = state_q;
    addr_d   = addr_q;
    who_d    = who_q;
    way_d    = way_q;
    hits_d   = hits_q;
    misses_d = misses_q;
    unique case (state_q)
      S_IDLE: begin
        if (arb_valid) begin
          addr_d  = req_addr_i[arb_idx*32 +: 32];
          who_d   = arb_idx;
          state_d = S_LOOK;
        end
      end
      S_LOOK: begin
        if (hit) begin
          hits_d  = hits_q + 1;
          state_d = S_IDLE;
        end else begin
          misses_d = misses_q + 1;
          way_d    = victim;
          state_d  = S_MREQ;
        end
      end
      S_MREQ: begin
        if (mem_req_ready_i) begin
          state_d = S_MWAIT;
        end
      end
      S_MWAIT: begin
        if (mem_rsp_valid_i) begin
          state_d = S_RESP;
        end
      end
      S_RESP: begin
        state_d = S_IDLE;
      end
      default: state_d = S_IDLE;
    endcase
  end

  always_ff @(posedge clk_i or negedge rst_ni) begin
    if (!rst_ni) begin
      state_q  <= S_IDLE;
      addr_q   <= '0;
      who_q    <= '0;
      way_q    <= '0;
      hits_q   <= '0;
      misses_q <= '0;
      for (int unsigned s = 0; s < Sets; s++) begin
        valid_q[s] <= '0;
        plru_q[s]  <= '0;
      end
    end else begin
      state_q  <= state_d;
      addr_q   <= addr_d;
      who_q    <= who_d;
      way_q    <= way_d;
      hits_q   <= hits_d;
      misses_q <= misses_d;
      if (state_q == S_LOOK && hit) begin
        plru_q[set] <= touched(plru_q[set], hit_way);
      end
      if (state_q == S_MWAIT && mem_rsp_valid_i) begin
        valid_q[set][way_q] <= 1'b1;
        plru_q[set]         <= touched(plru_q[set], way_q);
      end
    end
  end

  // Tags and lines have no reset: read only where valid_q says so.
  always_ff @(posedge clk_i) begin
    if (state_q == S_MWAIT && mem_rsp_valid_i) begin
      tag_q[set][way_q]  <= tag;
      data_q[set][way_q] <= mem_rsp_data_i;
    end
  end

  logic respond;
  assign respond = (state_q == S_LOOK && hit) || state_q == S_RESP;
  always_comb begin
    rsp_valid_o = '0;
    if (respond) begin
      rsp_valid_o[who_q] = 1'b1;
    end
  end
  assign rsp_data_o      = respond ? line_out[rec*128 +: 128] : '0;
  assign mem_req_valid_o = (state_q == S_MREQ);
  assign mem_req_addr_o  = (state_q == S_MREQ) ? {addr_q[31:OffW], OffW'(0)} : '0;
  assign hits_o          = hits_q;
  assign misses_o        = misses_q;
  assign bytes_o         = misses_q << OffW;
  assign state_o         = state_q;

`ifndef SYNTHESIS
  // Records are 16-byte aligned.
  a_aligned : assert property (@(posedge clk_i) disable iff (!rst_ni)
      (state_q == S_LOOK) |-> (addr_q[3:0] == 4'd0));
  // Memory answers only a request in flight.
  a_rsp_expected : assert property (@(posedge clk_i) disable iff (!rst_ni)
      mem_rsp_valid_i |-> (state_q == S_MWAIT));
  // The fill request is held until taken.
  a_mreq_stable : assert property (@(posedge clk_i) disable iff (!rst_ni)
      (mem_req_valid_o && !mem_req_ready_i) |=> (mem_req_valid_o && $stable(mem_req_addr_o)));
  // A port keeps its request (and address) up until accepted.
  for (genvar p = 0; p < NumPorts; p++) begin : g_sva
    a_req_stable : assert property (@(posedge clk_i) disable iff (!rst_ni)
        (req_valid_i[p] && !req_ready_o[p]) |=>
        (req_valid_i[p] && $stable(req_addr_i[p*32 +: 32])));
  end
  a_one_rsp : assert property (@(posedge clk_i) disable iff (!rst_ni) $onehot0(rsp_valid_o));
`endif

endmodule : pm_pg_cache
