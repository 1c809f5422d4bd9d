// Round-robin arbiter with lock-in, in the manner of PULP common_cells' rr_arb_tree (LockIn):
// grants the first requester at or after the priority pointer; once a grant has been given and
// not acknowledged it is held (while its request stays up), so a granted valid/ready transfer
// never changes under a stalled consumer. An acknowledged grant moves the pointer one past the
// winner. Used by the photon gatherer for the processors' cache ports and result outputs (seed
// section 7.3.4). Cycle model: pm_model::hw::rr_arbiter::RrArbiter.
`include "pm_assert.svh"

module pm_rr_arbiter #(
  parameter int unsigned N = 4,
  localparam int unsigned IdxW = (N > 1) ? $clog2(N) : 1
) (
  input  logic            clk_i,
  input  logic            rst_ni,
  input  logic [N-1:0]    req_i,
  // The granted requester's transfer completed this cycle.
  input  logic            ack_i,
  output logic [N-1:0]    gnt_o,
  output logic            valid_o,
  output logic [IdxW-1:0] idx_o
);

  logic [IdxW-1:0] ptr_q, ptr_d, lock_idx_q, lock_idx_d;
  logic            lock_q, lock_d;

  // (p + k) mod N as an index.
  function automatic logic [IdxW-1:0] rot(input logic [IdxW-1:0] p, input int unsigned k);
    return IdxW'((int'(p) + k) % N);
  endfunction

  always_comb begin
    valid_o = 1'b0;
    idx_o   = '0;
    if (lock_q && req_i[lock_idx_q]) begin
      valid_o = 1'b1;
      idx_o   = lock_idx_q;
    end else begin
      // Scan from the pointer, wrapping; the first hit wins.
      for (int unsigned k = 0; k < N; k++) begin
        if (!valid_o && req_i[rot(ptr_q, k)]) begin
          valid_o = 1'b1;
          idx_o   = rot(ptr_q, k);
        end
      end
    end
  end

  always_comb begin
    gnt_o = '0;
    if (valid_o) begin
      gnt_o[idx_o] = 1'b1;
    end
  end

  always_comb begin
    ptr_d      = ptr_q;
    lock_d     = 1'b0;
    lock_idx_d = lock_idx_q;
    if (valid_o && ack_i) begin
      ptr_d = (int'(idx_o) == N - 1) ? '0 : idx_o + 1'b1;
    end else if (valid_o) begin
      lock_d     = 1'b1;
      lock_idx_d = idx_o;
    end
  end

  always_ff @(posedge clk_i or negedge rst_ni) begin
    if (!rst_ni) begin
      ptr_q      <= '0;
      lock_q     <= 1'b0;
      lock_idx_q <= '0;
    end else begin
      ptr_q      <= ptr_d;
      lock_q     <= lock_d;
      lock_idx_q <= lock_idx_d;
    end
  end

  // The environment acknowledges only a granted transfer.
  `ASSUME(a_ack_granted, ack_i |-> valid_o)
  // The winner requested.
  `ASSERT(a_gnt_requested, valid_o |-> req_i[idx_o])
  // Lock-in: an unacknowledged grant whose request stays up is granted again.
  `ASSERT(a_lock, (valid_o && !ack_i) |=> (!req_i[lock_idx_q] || (idx_o == lock_idx_q)))
  `ASSERT_KNOWN(a_known_gnt, gnt_o)
  `ASSERT_INIT(a_n, N >= 1 && N <= 32)

endmodule : pm_rr_arbiter
