// Parameterised FIFO with valid/ready on both sides, in the manner of PULP's common_cells
// fifo_v3 but with handshakes. The photon gatherer's 17 x 128 hashed queues and its caustic
// and importance-sampling queues (seed section 7.3.4) are instances of it.
//
// Timing (the Rust cycle model pm_model::hw::fifo::Fifo follows it exactly):
// - ready_o = not full, valid_o = not empty; both depend on state only (no fall-through), so
//   a word pushed into an empty FIFO appears on data_o in the next cycle.
// - a push and a pop in the same cycle are both accepted; a full FIFO takes no push even when
//   it is being popped (keeps ready_o free of combinational paths from ready_i).
// - data_o is the head slot's contents even while valid_o is low.
`include "pm_assert.svh"

module pm_fifo #(
  parameter int unsigned Width = 32,
  parameter int unsigned Depth = 128,
  localparam int unsigned PtrW = (Depth > 1) ? $clog2(Depth) : 1,
  localparam int unsigned CntW = $clog2(Depth + 1)
) (
  input  logic             clk_i,
  input  logic             rst_ni,
  // Write side.
  input  logic             valid_i,
  output logic             ready_o,
  input  logic [Width-1:0] data_i,
  // Read side.
  output logic             valid_o,
  input  logic             ready_i,
  output logic [Width-1:0] data_o,
  // Fill level, for the queue selector.
  output logic [CntW-1:0]  count_o
);

  localparam logic [PtrW-1:0] LastPtr = PtrW'(Depth - 1);
  localparam logic [CntW-1:0] Full = CntW'(Depth);

  logic [Width-1:0] mem_q [Depth];
  logic [PtrW-1:0]  wptr_q, wptr_d, rptr_q, rptr_d;
  logic [CntW-1:0]  count_q, count_d;
  logic             push, pop;

  assign ready_o = (count_q != Full);
  assign valid_o = (count_q != '0);
  assign data_o  = mem_q[rptr_q];
  assign count_o = count_q;
  assign push    = valid_i & ready_o;
  assign pop     = valid_o & ready_i;

  always_comb begin
    wptr_d  = wptr_q;
    rptr_d  = rptr_q;
    count_d = count_q;
    if (push) begin
      wptr_d = (wptr_q == LastPtr) ? '0 : wptr_q + 1'b1;
    end
    if (pop) begin
      rptr_d = (rptr_q == LastPtr) ? '0 : rptr_q + 1'b1;
    end
    case ({push, pop})
      2'b10:   count_d = count_q + 1'b1;
      2'b01:   count_d = count_q - 1'b1;
      default: count_d = count_q;
    endcase
  end

  always_ff @(posedge clk_i or negedge rst_ni) begin
    if (!rst_ni) begin
      wptr_q  <= '0;
      rptr_q  <= '0;
      count_q <= '0;
    end else begin
      wptr_q  <= wptr_d;
      rptr_q  <= rptr_d;
      count_q <= count_d;
    end
  end

  // Storage has no reset: it is only read where valid_o says so.
  always_ff @(posedge clk_i) begin
    if (push) begin
      mem_q[wptr_q] <= data_i;
    end
  end

  // The fill level stays in range.
  `ASSERT(a_count_range, count_q <= Full)
  // Handshake stability: the producer holds an offered word until it is taken; the FIFO holds
  // its head until it is taken.
  `ASSUME(a_in_stable, (valid_i && !ready_o) |=> (valid_i && $stable(data_i)))
  `ASSERT(a_out_stable, (valid_o && !ready_i) |=> (valid_o && $stable(data_o)))
  `ASSERT_KNOWN(a_known_valid, valid_o)
  `ASSERT_KNOWN(a_known_ready, ready_o)
  `ASSERT_INIT(a_depth, Depth >= 1)

endmodule : pm_fifo
