// The photon gatherer's shared cache (seed section 7.3.4: the photon processors "with a shared
// cache"; geometry and policy are ours, docs/gatherer.md "Cache"): NumPorts tagged record-read
// ports (one 16-byte record per request, up to 2^IdW reads outstanding per port, answered in any
// order), Banks line-interleaved banks with a lookup every cycle each, Mshrs miss-status holding
// registers per bank (several line fetches outstanding, misses to the same line merged, hits
// under misses), a set-associative, tree-pseudo-LRU, allocate-on-miss policy, and a tagged
// line-fetch port to the photon-map memory (responses in any order, no ready). Tags and lines
// are in SRAM (pm_sram_1r1w: registered read, no reset of contents); valid and PLRU bits are
// flip-flops.
// Cycle model: pm_model::hw::pg_cache::PgCache (model/src/hw/pg_cache.rs); stimulus
// testbench/src/stim/pg_cache.rs; lockstep test testbench/tests/pg_cache.rs.
//
// Address of a record (byte address a, 16-aligned): rec = a[OffW-1:4], line = a[31:OffW],
// bank = line mod Banks, set within the bank = (line / Banks) mod (Sets / Banks), tag = the bits
// above the global set index (so the banks together are one cache of Sets = Bytes / (Line Ways)
// sets indexed by line mod Sets, as gatherer::cache::SetAssocCache).
//
// Pipeline of a bank (one operation per cycle):
//   S0  one operation is admitted, by priority: (1) a line arriving from memory for this bank
//       (mem_rsp_valid_i, its MSHR's bank), (2) a replay (below), (3) a port's request, round
//       robin over the ports that address this bank (req_ready_o). The set index goes to the
//       tag arrays this cycle ("presented a cycle early"). A lookup is admitted only while the
//       bank can take a miss: two free MSHRs, or one and no lookup in S1.
//   S1  tag compare against the arrays' registered output, corrected by the fill written in the
//       previous cycle (bypass). Hit: the line's array is read at {set, way}, the way touched.
//       Miss: merged into the bank's MSHR for the same line if there is one (a target waiting
//       on it), else a free MSHR is allocated (lowest index) and counted as a miss. A line that
//       arrives: the victim (lowest invalid way, else the PLRU victim) is written (tag, line,
//       valid) and touched.
//   S2  a hit answers on its port: rsp_valid_o, rsp_id_o, the record on rsp_data_o.
// So a hit answers 2 cycles after its request is taken; a miss about latency + 3.
//
// Targets: a table with one entry per (port, id) (the id is free until answered) holds every
// request waiting on an MSHR: WAIT (with the MSHR), REPLAY, or BUSY (a replay in the pipeline).
// When a line arrives (cycle t) the MSHR is freed; per port, the waiting entry with the lowest id
// is answered from the arriving line at t + 2 (the port's S0 admission is held at t so that no
// hit answers on it at t + 2); the port's other waiting entries become REPLAY and re-enter S0 as
// lookups (they hit the line just written). A lookup merging in S1 into the MSHR whose line
// arrives in that same cycle becomes REPLAY too. Replays take a bank's S0 before new requests;
// across banks, a port takes at most one operation per cycle (lowest bank first), so every port
// gets at most one answer per cycle. Each arriving line answers at least one request, so no
// request waits forever for lines that keep being evicted.
//
// Memory: MSHRs not yet sent are offered round robin (per bank, then across banks, with lock-in:
// an offer is held until mem_req_ready_i); mem_req_id_o = bank * Mshrs + index. A response may
// come in any cycle after its request was taken, in any order, one per cycle.
// Counters (32 bits, wrapping): lookups that hit (replays included), misses (line fetches),
// merges, bytes fetched (misses x Line); mshrs_o is the number of MSHRs in use.
`include "pm_assert.svh"

module pm_pg_cache
  import pm_pkg::*;
  import pm_pg_pkg::*;
#(
  parameter int unsigned NumPorts = PG_PROCESSORS,
  parameter int unsigned IdW      = PG_MEM_ID_W,
  parameter int unsigned Bytes    = CACHE_BYTES,
  parameter int unsigned Line     = CACHE_LINE_BYTES,
  parameter int unsigned Ways     = CACHE_WAYS,
  parameter int unsigned Banks    = CACHE_BANKS,
  parameter int unsigned Mshrs    = CACHE_MSHRS,
  localparam int unsigned Sets     = Bytes / (Line * Ways),
  localparam int unsigned SetsPB   = Sets / Banks,
  localparam int unsigned OffW     = $clog2(Line),
  localparam int unsigned BankBits = $clog2(Banks),
  localparam int unsigned BankW    = (Banks > 1) ? BankBits : 1,
  localparam int unsigned LSetBits = $clog2(SetsPB),
  localparam int unsigned LSetW    = (SetsPB > 1) ? LSetBits : 1,
  localparam int unsigned TagW     = 32 - OffW - $clog2(Sets),
  localparam int unsigned WayW     = (Ways > 1) ? $clog2(Ways) : 1,
  localparam int unsigned LineW    = Line * 8,
  localparam int unsigned LineAW   = 32 - OffW,
  localparam int unsigned RecPerLine = Line / 16,
  localparam int unsigned RecW     = (RecPerLine > 1) ? $clog2(RecPerLine) : 1,
  localparam int unsigned PortW    = (NumPorts > 1) ? $clog2(NumPorts) : 1,
  localparam int unsigned MshrBits = $clog2(Mshrs),
  localparam int unsigned MshrW    = (Mshrs > 1) ? MshrBits : 1,
  localparam int unsigned MemIdW   = (Banks * Mshrs > 1) ? $clog2(Banks * Mshrs) : 1,
  localparam int unsigned NumEnt   = NumPorts << IdW,
  localparam int unsigned EntW     = $clog2(NumEnt),
  localparam int unsigned CntW     = $clog2(Banks * Mshrs + 1),
  localparam int unsigned DAddrW   = $clog2(SetsPB * Ways) > 0 ? $clog2(SetsPB * Ways) : 1
) (
  input  logic                     clk_i,
  input  logic                     rst_ni,
  // Record reads from the processors (port k in bits k*32 +: 32, k*IdW +: IdW, k*128 +: 128).
  input  logic [NumPorts-1:0]      req_valid_i,
  output logic [NumPorts-1:0]      req_ready_o,
  input  logic [NumPorts*32-1:0]   req_addr_i,
  input  logic [NumPorts*IdW-1:0]  req_id_i,
  output logic [NumPorts-1:0]      rsp_valid_o,
  output logic [NumPorts*IdW-1:0]  rsp_id_o,
  output logic [NumPorts*128-1:0]  rsp_data_o,
  // Line fetches from the photon-map memory.
  output logic                     mem_req_valid_o,
  input  logic                     mem_req_ready_i,
  output logic [31:0]              mem_req_addr_o,
  output logic [MemIdW-1:0]        mem_req_id_o,
  input  logic                     mem_rsp_valid_i,
  input  logic [MemIdW-1:0]        mem_rsp_id_i,
  input  logic [LineW-1:0]         mem_rsp_data_i,
  // Counters (wrap at 2^32) and MSHRs in use.
  output logic [31:0]              hits_o,
  output logic [31:0]              misses_o,
  output logic [31:0]              merges_o,
  output logic [31:0]              bytes_o,
  output logic [CntW-1:0]          mshrs_o
);

  // Target-table entry states.
  typedef enum logic [1:0] {
    EFree   = 2'd0,
    EWait   = 2'd1,
    EReplay = 2'd2,
    EBusy   = 2'd3
  } ent_e;

  // ---------------------------------------------------------------------------------------------
  // Address fields (each function uses only its field of the address).
  /* verilator lint_off UNUSEDSIGNAL */
  function automatic logic [BankW-1:0] bank_of(input logic [31:0] a);
    return (Banks > 1) ? BankW'(a[OffW +: BankW]) : '0;
  endfunction
  function automatic logic [LSetW-1:0] lset_of(input logic [31:0] a);
    return (SetsPB > 1) ? LSetW'(a[OffW + BankBits +: LSetW]) : '0;
  endfunction
  function automatic logic [TagW-1:0] tag_of(input logic [31:0] a);
    return a[31 -: TagW];
  endfunction
  function automatic logic [RecW-1:0] rec_of(input logic [31:0] a);
    return (RecPerLine > 1) ? RecW'(a[4 +: RecW]) : '0;
  endfunction
  /* verilator lint_on UNUSEDSIGNAL */

  // The tree bits after touching way w: every node on the path points away from it.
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

  // The victim: the lowest invalid way, else the way the tree bits lead to from the root.
  function automatic logic [WayW-1:0] victim_of(input logic [Ways-1:0] valid,
                                                input logic [Ways-1:0] bits);
    logic found;
    logic [WayW-1:0] v;
    int unsigned node;
    found = 1'b0;
    v     = '0;
    node  = 1;
    for (int unsigned w = 0; w < Ways; w++) begin
      if (!found && !valid[w]) begin
        found = 1'b1;
        v     = WayW'(w);
      end
    end
    if (!found) begin
      for (int unsigned l = 0; l < WayW; l++) begin
        if (Ways > 1) begin
          node = 2 * node + int'(bits[node[WayW-1:0]]);
        end
      end
      v = WayW'(node - Ways);
    end
    return v;
  endfunction

  function automatic logic [31:0] ent_byte_addr(input logic [27:0] a);
    return {a, 4'd0};
  endfunction

  // ---------------------------------------------------------------------------------------------
  // State.
  ent_e            ent_state_q [NumEnt];
  logic [MemIdW-1:0] ent_mshr_q  [NumEnt];
  logic [27:0]     ent_addr_q  [NumEnt];  // a[31:4]

  logic [Mshrs-1:0]  m_valid_q [Banks];
  logic [Mshrs-1:0]  m_sent_q  [Banks];
  logic [LineAW-1:0] m_line_q  [Banks][Mshrs];

  logic [Ways-1:0]   valid_q [Banks][SetsPB];
  logic [Ways-1:0]   plru_q  [Banks][SetsPB];  // bit n = tree node n (bit 0 unused)

  // S1 and S2 of each bank.
  logic [Banks-1:0]  s1_valid_q;
  logic [PortW-1:0]  s1_port_q [Banks];
  logic [IdW-1:0]    s1_id_q   [Banks];
  logic [27:0]       s1_addr_q [Banks];
  logic [Banks-1:0]  s2_valid_q;
  logic [PortW-1:0]  s2_port_q [Banks];
  logic [IdW-1:0]    s2_id_q   [Banks];
  logic [RecW-1:0]   s2_rec_q  [Banks];

  // The arriving line: f1 (its S1: written into the arrays), f2 (answers drained targets; the
  // tag-compare bypass of the next lookups).
  logic              f1_valid_q, f2_valid_q;
  logic [BankW-1:0]  f1_bank_q, f2_bank_q;
  logic [LineAW-1:0] f1_line_q;
  logic [LineW-1:0]  f1_data_q, f2_data_q;
  logic [LSetW-1:0]  f2_lset_q;
  logic [WayW-1:0]   f2_way_q;
  logic [TagW-1:0]   f2_tag_q;

  // Drained targets per port: d1 at t + 1, d2 (answering) at t + 2.
  logic [NumPorts-1:0] d1_valid_q, d2_valid_q;
  logic [IdW-1:0]      d1_id_q  [NumPorts];
  logic [IdW-1:0]      d2_id_q  [NumPorts];
  logic [RecW-1:0]     d1_rec_q [NumPorts];
  logic [RecW-1:0]     d2_rec_q [NumPorts];

  logic [31:0] hits_q, misses_q, merges_q;

  // Array read outputs.
  logic [TagW-1:0]  tag_rd [Banks][Ways];
  logic [LineW-1:0] data_rd [Banks];

  // ---------------------------------------------------------------------------------------------
  // S0: arrival, drains, replays, admission.
  logic [BankW-1:0] arr_bank;
  logic [MshrW-1:0] arr_idx;
  assign arr_bank = (Banks > 1) ? BankW'(mem_rsp_id_i >> MshrBits) : '0;
  assign arr_idx  = (Mshrs > 1) ? MshrW'(mem_rsp_id_i) : '0;

  logic [Banks-1:0]    fill_s0;
  logic [NumEnt-1:0]   arr_match;     // entry waits on the arriving MSHR
  logic [NumPorts-1:0] drain;         // port answered from the arriving line at t + 2
  logic [IdW-1:0]      drain_id [NumPorts];

  // Only a cycle with an arriving line matches entries (the search is skipped otherwise, so the
  // simulation does not scan the table on the other cycles; the same values).
  always_comb begin
    fill_s0   = '0;
    arr_match = '0;
    for (int unsigned k = 0; k < NumPorts; k++) begin
      drain[k]    = 1'b0;
      drain_id[k] = '0;
    end
    if (mem_rsp_valid_i) begin
      fill_s0[arr_bank] = 1'b1;
      for (int unsigned e = 0; e < NumEnt; e++) begin
        arr_match[e] = ent_state_q[e] == EWait && ent_mshr_q[e] == mem_rsp_id_i;
      end
      for (int unsigned k = 0; k < NumPorts; k++) begin
        for (int unsigned i = 0; i < (1 << IdW); i++) begin
          if (!drain[k] && arr_match[k * (1 << IdW) + i]) begin
            drain[k]    = 1'b1;
            drain_id[k] = IdW'(i);
          end
        end
      end
    end
  end

  // Free MSHRs per bank and whether a bank can take a lookup.
  logic [Banks-1:0] mshr_ok;
  always_comb begin
    for (int unsigned b = 0; b < Banks; b++) begin
      int unsigned free;
      free = 0;
      for (int unsigned j = 0; j < Mshrs; j++) begin
        free += int'(!m_valid_q[b][j]);
      end
      mshr_ok[b] = (free >= 2) || (free == 1 && !s1_valid_q[b]);
    end
  end

  // Replays: per bank the lowest REPLAY entry of its lines whose port is not drained; a port
  // wanted by a lower bank's candidate is left to that bank. The entries are ordered by port,
  // then id, so the lowest entry is the lowest id of the lowest port that has one and is not
  // drained: per bank and port the lowest REPLAY id is found from the registers alone
  // (rp_any, rp_idx), and the search that depends on the arriving line (drain) is over the
  // ports only.
  logic [NumPorts-1:0] rp_any [Banks];
  logic [IdW-1:0]      rp_idx [Banks][NumPorts];
  always_comb begin
    for (int unsigned b = 0; b < Banks; b++) begin
      for (int unsigned k = 0; k < NumPorts; k++) begin
        rp_any[b][k] = 1'b0;
        rp_idx[b][k] = '0;
        for (int unsigned i = 0; i < (1 << IdW); i++) begin
          if (!rp_any[b][k] && ent_state_q[k * (1 << IdW) + i] == EReplay
              && bank_of(ent_byte_addr(ent_addr_q[k * (1 << IdW) + i])) == BankW'(b)) begin
            rp_any[b][k] = 1'b1;
            rp_idx[b][k] = IdW'(i);
          end
        end
      end
    end
  end

  logic [Banks-1:0] rp_cand, rp_go;
  logic [EntW-1:0]  rp_e [Banks];
  always_comb begin
    for (int unsigned b = 0; b < Banks; b++) begin
      rp_cand[b] = 1'b0;
      rp_e[b]    = '0;
      for (int unsigned k = 0; k < NumPorts; k++) begin
        if (!rp_cand[b] && rp_any[b][k] && !drain[k]) begin
          rp_cand[b] = 1'b1;
          rp_e[b]    = EntW'(int'(k) * (1 << IdW) + int'(rp_idx[b][k]));
        end
      end
      rp_cand[b] = rp_cand[b] && !fill_s0[b] && mshr_ok[b];
    end
    for (int unsigned b = 0; b < Banks; b++) begin
      rp_go[b] = rp_cand[b];
      for (int unsigned c = 0; c < b; c++) begin
        if (rp_cand[c] && (rp_e[c] >> IdW) == (rp_e[b] >> IdW)) begin
          rp_go[b] = 1'b0;
        end
      end
    end
  end

  // Ports that may not be admitted this cycle: drained, or replaying.
  logic [NumPorts-1:0] port_taken;
  always_comb begin
    port_taken = drain;
    for (int unsigned b = 0; b < Banks; b++) begin
      if (rp_go[b]) begin
        port_taken[PortW'(rp_e[b] >> IdW)] = 1'b1;
      end
    end
  end

  // New lookups: per bank a round-robin arbiter over the ports that address it.
  logic [NumPorts-1:0] lk_gnt [Banks];
  logic [Banks-1:0]    lk_valid;
  logic [PortW-1:0]    lk_port [Banks];
  for (genvar b = 0; b < Banks; b++) begin : g_arb
    logic [NumPorts-1:0] rq;
    logic                free;
    always_comb begin
      free = !fill_s0[b] && !rp_go[b] && mshr_ok[b];
      for (int unsigned k = 0; k < NumPorts; k++) begin
        rq[k] = free && req_valid_i[k] && !port_taken[k]
                && bank_of(req_addr_i[k*32 +: 32]) == BankW'(b);
      end
    end
    pm_rr_arbiter #(.N(NumPorts)) u_arb (
      .clk_i, .rst_ni,
      .req_i(rq),
      .ack_i(lk_valid[b]),
      .gnt_o(lk_gnt[b]),
      .valid_o(lk_valid[b]),
      .idx_o(lk_port[b])
    );
  end

  always_comb begin
    req_ready_o = '0;
    for (int unsigned b = 0; b < Banks; b++) begin
      req_ready_o |= lk_gnt[b];
    end
  end

  // The operation each bank admits.
  logic [Banks-1:0] op_valid;
  logic [27:0]      op_addr [Banks];
  logic [PortW-1:0] op_port [Banks];
  logic [IdW-1:0]   op_id   [Banks];
  always_comb begin
    for (int unsigned b = 0; b < Banks; b++) begin
      op_valid[b] = rp_go[b] || lk_valid[b];
      if (rp_go[b]) begin
        op_addr[b] = ent_addr_q[rp_e[b]];
        op_port[b] = PortW'(rp_e[b] >> IdW);
        op_id[b]   = IdW'(rp_e[b]);
      end else begin
        op_addr[b] = req_addr_i[lk_port[b]*32 + 4 +: 28];
        op_port[b] = lk_port[b];
        op_id[b]   = req_id_i[lk_port[b]*IdW +: IdW];
      end
    end
  end

  // ---------------------------------------------------------------------------------------------
  // S1: tag compare, merge, allocation.
  logic [Banks-1:0]  s1_hit, s1_merge, s1_alloc, s1_merge_arr;
  logic [WayW-1:0]   s1_way   [Banks];
  logic [MshrW-1:0]  s1_mshr  [Banks];  // the merged or allocated MSHR
  logic [LSetW-1:0]  s1_lset  [Banks];

  for (genvar b = 0; b < Banks; b++) begin : g_s1
    logic [31:0]     a;
    logic [TagW-1:0] t;
    assign a = ent_byte_addr(s1_addr_q[b]);
    assign t = tag_of(a);
    assign s1_lset[b] = lset_of(a);
    logic             free_found;
    logic [MshrW-1:0] free_idx;
    always_comb begin
      logic [TagW-1:0] tw;
      s1_hit[b] = 1'b0;
      s1_way[b] = '0;
      for (int unsigned w = 0; w < Ways; w++) begin
        tw = tag_rd[b][w];
        if (f2_valid_q && f2_bank_q == BankW'(b) && f2_lset_q == s1_lset[b]
            && f2_way_q == WayW'(w)) begin
          tw = f2_tag_q;
        end
        if (!s1_hit[b] && valid_q[b][s1_lset[b]][w] && tw == t) begin
          s1_hit[b] = 1'b1;
          s1_way[b] = WayW'(w);
        end
      end
      s1_hit[b] = s1_hit[b] && s1_valid_q[b];
      s1_merge[b] = 1'b0;
      s1_mshr[b]  = '0;
      for (int unsigned j = 0; j < Mshrs; j++) begin
        if (!s1_merge[b] && m_valid_q[b][j] && m_line_q[b][j] == a[31:OffW]) begin
          s1_merge[b] = 1'b1;
          s1_mshr[b]  = MshrW'(j);
        end
      end
      s1_merge[b] = s1_merge[b] && s1_valid_q[b] && !s1_hit[b];
      s1_alloc[b] = s1_valid_q[b] && !s1_hit[b] && !s1_merge[b];
      free_found = 1'b0;
      free_idx   = '0;
      for (int unsigned j = 0; j < Mshrs; j++) begin
        if (!free_found && !m_valid_q[b][j]) begin
          free_found = 1'b1;
          free_idx   = MshrW'(j);
        end
      end
      if (s1_alloc[b]) begin
        s1_mshr[b] = free_idx;
      end
    end
    // Apart from the process above, which reads registers only (a merge keeps s1_mshr): the
    // arriving line's part is evaluated with the inputs, the rest once per edge.
    assign s1_merge_arr[b] = s1_merge[b] && fill_s0[b] && arr_idx == s1_mshr[b];
  end

  // The arriving line's S1: victim of its set.
  logic [LSetW-1:0] f1_lset;
  logic [TagW-1:0]  f1_tag;
  logic [WayW-1:0]  f1_way;
  assign f1_lset = lset_of({f1_line_q, OffW'(0)});
  assign f1_tag  = tag_of({f1_line_q, OffW'(0)});
  assign f1_way  = victim_of(valid_q[f1_bank_q][f1_lset], plru_q[f1_bank_q][f1_lset]);

  // ---------------------------------------------------------------------------------------------
  // Arrays: per bank, one tag array per way (SetsPB x TagW) and one line array ({set, way} x
  // LineW), each a pm_sram_1r1w (registered read, read-first, no reset of contents).
  localparam int unsigned TAddrW = (SetsPB > 1) ? $clog2(SetsPB) : 1;
  for (genvar b = 0; b < Banks; b++) begin : g_mem
    logic              wr;
    logic [DAddrW-1:0] d_raddr, d_waddr;
    logic [TAddrW-1:0] t_raddr, t_waddr;
    assign wr      = f1_valid_q && f1_bank_q == BankW'(b);
    assign d_raddr = DAddrW'(int'(s1_lset[b]) * Ways + int'(s1_way[b]));
    assign d_waddr = DAddrW'(int'(f1_lset) * Ways + int'(f1_way));
    assign t_raddr = TAddrW'(lset_of(ent_byte_addr(op_addr[b])));
    assign t_waddr = TAddrW'(f1_lset);
    for (genvar w = 0; w < Ways; w++) begin : g_tag
      pm_sram_1r1w #(.Width(TagW), .Depth(SetsPB)) u_tag (
        .clk_i, .rst_ni,
        .we_i(wr && f1_way == WayW'(w)), .waddr_i(t_waddr), .wdata_i(f1_tag),
        .re_i(op_valid[b]), .raddr_i(t_raddr), .rdata_o(tag_rd[b][w])
      );
    end
    pm_sram_1r1w #(.Width(LineW), .Depth(SetsPB * Ways)) u_data (
      .clk_i, .rst_ni,
      .we_i(wr), .waddr_i(d_waddr), .wdata_i(f1_data_q),
      .re_i(s1_hit[b]), .raddr_i(d_raddr), .rdata_o(data_rd[b])
    );
  end

  // ---------------------------------------------------------------------------------------------
  // Memory requests: round robin over a bank's unsent MSHRs, then over the banks.
  logic [Banks-1:0] mq_valid, mb_gnt;
  logic [MshrW-1:0] mq_idx [Banks];
  logic             mb_valid;
  logic [BankW-1:0] mb_idx;
  for (genvar b = 0; b < Banks; b++) begin : g_marb
    /* verilator lint_off UNUSEDSIGNAL */
    logic [Mshrs-1:0] gnt;  // the index is used
    /* verilator lint_on UNUSEDSIGNAL */
    pm_rr_arbiter #(.N(Mshrs)) u_marb (
      .clk_i, .rst_ni,
      .req_i(m_valid_q[b] & ~m_sent_q[b]),
      .ack_i(mb_gnt[b] && mem_req_ready_i),
      .gnt_o(gnt),
      .valid_o(mq_valid[b]),
      .idx_o(mq_idx[b])
    );
  end
  pm_rr_arbiter #(.N(Banks)) u_mbarb (
    .clk_i, .rst_ni,
    .req_i(mq_valid),
    .ack_i(mb_valid && mem_req_ready_i),
    .gnt_o(mb_gnt),
    .valid_o(mb_valid),
    .idx_o(mb_idx)
  );
  assign mem_req_valid_o = mb_valid;
  assign mem_req_addr_o  = mb_valid ? {m_line_q[mb_idx][mq_idx[mb_idx]], OffW'(0)} : '0;
  assign mem_req_id_o    = mb_valid ? MemIdW'(int'(mb_idx) * Mshrs + int'(mq_idx[mb_idx])) : '0;

  // The target entry of each bank's S1 operation, and the counters' next values.
  logic [EntW-1:0] s1_e [Banks];
  logic [31:0]     hits_d, misses_d, merges_d;
  always_comb begin
    hits_d   = hits_q;
    misses_d = misses_q;
    merges_d = merges_q;
    for (int unsigned b = 0; b < Banks; b++) begin
      s1_e[b]  = EntW'(int'(s1_port_q[b]) * (1 << IdW) + int'(s1_id_q[b]));
      hits_d   += 32'(s1_hit[b]);
      misses_d += 32'(s1_alloc[b]);
      merges_d += 32'(s1_merge[b]);
    end
  end

  // Target entries: the arriving line's (answered or replayed), replays admitted, S1 results
  // (later writes win, as the updates are ordered). Next values computed here and registered
  // as whole arrays: Verilator 5.006 cannot make delayed assignments to an array element inside
  // a loop it does not unroll (NumEnt = ports x 2^IdW may exceed its unroll limit).
  ent_e              ent_state_d [NumEnt];
  logic [MemIdW-1:0] ent_mshr_d  [NumEnt];
  logic [27:0]       ent_addr_d  [NumEnt];
  // The states depend on the arriving line (evaluated with the inputs); the MSHRs and addresses
  // only on S1 (registers), so they are a process of their own.
  always_comb begin
    ent_state_d = ent_state_q;
    if (mem_rsp_valid_i) begin  // arr_match is all zero otherwise
      for (int unsigned e = 0; e < NumEnt; e++) begin
        if (arr_match[e]) begin
          ent_state_d[e] = (IdW'(e) == drain_id[e >> IdW]) ? EFree : EReplay;
        end
      end
    end
    for (int unsigned b = 0; b < Banks; b++) begin
      if (rp_go[b]) begin
        ent_state_d[rp_e[b]] = EBusy;
      end
    end
    for (int unsigned b = 0; b < Banks; b++) begin
      if (s1_valid_q[b]) begin
        if (s1_hit[b]) begin
          ent_state_d[s1_e[b]] = EFree;
        end else begin
          ent_state_d[s1_e[b]] = s1_merge_arr[b] ? EReplay : EWait;
        end
      end
    end
  end
  always_comb begin
    ent_mshr_d = ent_mshr_q;
    ent_addr_d = ent_addr_q;
    for (int unsigned b = 0; b < Banks; b++) begin
      if (s1_valid_q[b] && !s1_hit[b]) begin
        ent_mshr_d[s1_e[b]] = MemIdW'(b * Mshrs + int'(s1_mshr[b]));
        ent_addr_d[s1_e[b]] = s1_addr_q[b];
      end
    end
  end

  always_ff @(posedge clk_i or negedge rst_ni) begin
    if (!rst_ni) begin
      ent_state_q <= '{default: EFree};
      ent_mshr_q  <= '{default: '0};
      ent_addr_q  <= '{default: '0};
    end else begin
      ent_state_q <= ent_state_d;
      ent_mshr_q  <= ent_mshr_d;
      ent_addr_q  <= ent_addr_d;
    end
  end

  // ---------------------------------------------------------------------------------------------
  // Registers.
  always_ff @(posedge clk_i or negedge rst_ni) begin
    if (!rst_ni) begin
      for (int unsigned b = 0; b < Banks; b++) begin
        m_valid_q[b] <= '0;
        m_sent_q[b]  <= '0;
        for (int unsigned j = 0; j < Mshrs; j++) begin
          m_line_q[b][j] <= '0;
        end
        for (int unsigned s = 0; s < SetsPB; s++) begin
          valid_q[b][s] <= '0;
          plru_q[b][s]  <= '0;
        end
        s1_port_q[b] <= '0;
        s1_id_q[b]   <= '0;
        s1_addr_q[b] <= '0;
        s2_port_q[b] <= '0;
        s2_id_q[b]   <= '0;
        s2_rec_q[b]  <= '0;
      end
      s1_valid_q  <= '0;
      s2_valid_q  <= '0;
      f1_valid_q  <= 1'b0;
      f1_bank_q   <= '0;
      f1_line_q   <= '0;
      f1_data_q   <= '0;
      f2_valid_q  <= 1'b0;
      f2_bank_q   <= '0;
      f2_lset_q   <= '0;
      f2_way_q    <= '0;
      f2_tag_q    <= '0;
      f2_data_q   <= '0;
      for (int unsigned k = 0; k < NumPorts; k++) begin
        d1_id_q[k]  <= '0;
        d1_rec_q[k] <= '0;
        d2_id_q[k]  <= '0;
        d2_rec_q[k] <= '0;
      end
      d1_valid_q <= '0;
      d2_valid_q <= '0;
      hits_q     <= '0;
      misses_q   <= '0;
      merges_q   <= '0;
    end else begin
      // MSHRs: freed by their line's arrival, allocated by a miss, sent by the handshake.
      if (mem_rsp_valid_i) begin
        m_valid_q[arr_bank][arr_idx] <= 1'b0;
      end
      for (int unsigned b = 0; b < Banks; b++) begin
        if (s1_alloc[b]) begin
          m_valid_q[b][s1_mshr[b]] <= 1'b1;
          m_sent_q[b][s1_mshr[b]]  <= 1'b0;
          m_line_q[b][s1_mshr[b]]  <= s1_addr_q[b][27 -: LineAW];
        end
      end
      if (mb_valid && mem_req_ready_i) begin
        m_sent_q[mb_idx][mq_idx[mb_idx]] <= 1'b1;
      end
      // Valid and PLRU bits: hits and fills touch their way.
      for (int unsigned b = 0; b < Banks; b++) begin
        if (s1_hit[b]) begin
          plru_q[b][s1_lset[b]] <= touched(plru_q[b][s1_lset[b]], s1_way[b]);
        end
      end
      if (f1_valid_q) begin
        valid_q[f1_bank_q][f1_lset][f1_way] <= 1'b1;
        plru_q[f1_bank_q][f1_lset] <= touched(plru_q[f1_bank_q][f1_lset], f1_way);
      end
      // Pipeline.
      s1_valid_q  <= op_valid;
      s2_valid_q  <= s1_hit;
      for (int unsigned b = 0; b < Banks; b++) begin
        if (op_valid[b]) begin
          s1_port_q[b] <= op_port[b];
          s1_id_q[b]   <= op_id[b];
          s1_addr_q[b] <= op_addr[b];
        end
        if (s1_hit[b]) begin
          s2_port_q[b] <= s1_port_q[b];
          s2_id_q[b]   <= s1_id_q[b];
          s2_rec_q[b]  <= rec_of(ent_byte_addr(s1_addr_q[b]));
        end
      end
      f1_valid_q <= mem_rsp_valid_i;
      if (mem_rsp_valid_i) begin
        f1_bank_q <= arr_bank;
        f1_line_q <= m_line_q[arr_bank][arr_idx];
        f1_data_q <= mem_rsp_data_i;
      end
      f2_valid_q <= f1_valid_q;
      if (f1_valid_q) begin
        f2_bank_q <= f1_bank_q;
        f2_lset_q <= f1_lset;
        f2_way_q  <= f1_way;
        f2_tag_q  <= f1_tag;
        f2_data_q <= f1_data_q;
      end
      d1_valid_q <= drain;
      d2_valid_q <= d1_valid_q;
      for (int unsigned k = 0; k < NumPorts; k++) begin
        if (drain[k]) begin
          d1_id_q[k]  <= drain_id[k];
          d1_rec_q[k] <= rec_of(ent_byte_addr(ent_addr_q[k * (1 << IdW) + int'(drain_id[k])]));
        end
        if (d1_valid_q[k]) begin
          d2_id_q[k]  <= d1_id_q[k];
          d2_rec_q[k] <= d1_rec_q[k];
        end
      end
      hits_q   <= hits_d;
      misses_q <= misses_d;
      merges_q <= merges_d;
    end
  end

  // ---------------------------------------------------------------------------------------------
  // Answers: a bank's S2 hit or a drained target; at most one per port (S0 admission ensures it).
  always_comb begin
    rsp_valid_o = '0;
    rsp_id_o    = '0;
    rsp_data_o  = '0;
    for (int unsigned k = 0; k < NumPorts; k++) begin
      if (d2_valid_q[k]) begin
        rsp_valid_o[k]              = 1'b1;
        rsp_id_o[k*IdW +: IdW]      = d2_id_q[k];
        rsp_data_o[k*128 +: 128]    = f2_data_q[d2_rec_q[k]*128 +: 128];
      end
    end
    for (int unsigned b = 0; b < Banks; b++) begin
      if (s2_valid_q[b]) begin
        rsp_valid_o[s2_port_q[b]]           = 1'b1;
        rsp_id_o[s2_port_q[b]*IdW +: IdW]   = s2_id_q[b];
        rsp_data_o[s2_port_q[b]*128 +: 128] = data_rd[b][s2_rec_q[b]*128 +: 128];
      end
    end
  end

  assign hits_o   = hits_q;
  assign misses_o = misses_q;
  assign merges_o = merges_q;
  assign bytes_o  = misses_q << OffW;
  always_comb begin
    mshrs_o = '0;
    for (int unsigned b = 0; b < Banks; b++) begin
      for (int unsigned j = 0; j < Mshrs; j++) begin
        mshrs_o += CntW'(m_valid_q[b][j]);
      end
    end
  end

  // Assertions. The environment: records 16-byte aligned, a request (address, id) held until
  // taken, an id not reused while its read waits on a line, memory answers only to reads taken.
  `ASSERT_INIT(a_params, NumPorts >= 1 && NumPorts <= 16 && Ways <= 16 && Mshrs <= 32
      && SetsPB >= 1 && (Sets % Banks) == 0 && Line >= 16)
  logic sva_sent;
  assign sva_sent = m_valid_q[arr_bank][arr_idx] && m_sent_q[arr_bank][arr_idx];
  `ASSUME(a_rsp_expected, mem_rsp_valid_i |-> sva_sent)
  `ASSERT(a_mreq_stable, (mem_req_valid_o && !mem_req_ready_i) |=>
      (mem_req_valid_o && $stable(mem_req_addr_o) && $stable(mem_req_id_o)))
  for (genvar k = 0; k < NumPorts; k++) begin : g_sva
    logic [EntW-1:0] sva_e;
    logic            sva_free;
    assign sva_e    = EntW'(k * (1 << IdW)) + EntW'(req_id_i[k*IdW +: IdW]);
    assign sva_free = (ent_state_q[sva_e] == EFree);
    `ASSUME(a_aligned, req_valid_i[k] |-> (req_addr_i[k*32 +: 4] == 4'd0))
    `ASSUME(a_req_stable, (req_valid_i[k] && !req_ready_o[k]) |=>
        (req_valid_i[k] && $stable(req_addr_i[k*32 +: 32]) && $stable(req_id_i[k*IdW +: IdW])))
    `ASSUME(a_id_free, (req_valid_i[k] && req_ready_o[k]) |-> sva_free)
    // One answer per port: a drained target and a bank's hit never coincide, nor two hits.
    logic [Banks:0] sva_src;
    always_comb begin
      sva_src = {d2_valid_q[k], Banks'(0)};
      for (int unsigned b = 0; b < Banks; b++) begin
        sva_src[b] = s2_valid_q[b] && s2_port_q[b] == PortW'(k);
      end
    end
    `ASSERT(a_one_answer, $onehot0(sva_src))
  end
  // An S1 miss always finds a free MSHR (the admission rule).
  for (genvar b = 0; b < Banks; b++) begin : g_sva_b
    logic sva_taken;
    assign sva_taken = m_valid_q[b][s1_mshr[b]];
    `ASSERT(a_alloc_free, s1_alloc[b] |-> !sva_taken)
  end

endmodule : pm_pg_cache
