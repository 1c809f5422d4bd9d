// Two-port SRAM, one read port and one write port, in the manner of PULP's common_cells
// tc_sram and lowRISC's prim_ram_1r1w: a behavioural array that Verilator simulates and that
// synthesis infers as one memory ($mem_v2 in Yosys; docs/synthesis.md shows it), to be swapped
// for a technology macro of the same ports. The photon gatherer's queues and cache are meant to
// be built on it (issue 10). Cycle model: pm_model::hw::sram_1r1w (model/src/hw/sram_1r1w.rs);
// stimulus testbench/src/stim/sram_1r1w.rs; lockstep test testbench/tests/sram_1r1w.rs.
//
// Timing contract (one clock, both ports act on its rising edge):
// - Write: with we_i high, wdata_i is stored at waddr_i at the edge.
// - Read: with re_i high, the word at raddr_i is registered at the edge and appears on rdata_o
//   from the next cycle on (one cycle of read latency). rdata_o holds the last word read while
//   re_i is low.
// - Read during write to the same address in the same cycle: the read returns the OLD word
//   (read-first); the new word is readable from the following cycle's read on. Callers that
//   need the new word bypass it themselves.
// - No reset of the contents or of rdata_o: a word never written reads as whatever the array
//   holds (zero in this project's Verilator builds, --x-initial 0, and in the cycle model; no
//   caller may rely on it). rst_ni only qualifies the assertions.
// - Addresses must be below Depth whenever their enable is high (an ASSUME); out of range a
//   write is dropped and a read returns zero in simulation.
//
// The default parameters are those of the lockstep test: a depth that is not a power of two,
// so that the address-range assertion can fire, and 10 kbit of storage, above the 1 kbit
// limit that scripts/synth.sh --check enforces for arrays kept as memories.
`include "pm_assert.svh"

module pm_sram_1r1w #(
  parameter int unsigned Width = 32,
  parameter int unsigned Depth = 320,
  localparam int unsigned AddrW = (Depth > 1) ? $clog2(Depth) : 1
) (
  input  logic             clk_i,
  input  logic             rst_ni,
  // Write port.
  input  logic             we_i,
  input  logic [AddrW-1:0] waddr_i,
  input  logic [Width-1:0] wdata_i,
  // Read port.
  input  logic             re_i,
  input  logic [AddrW-1:0] raddr_i,
  output logic [Width-1:0] rdata_o
);

  logic [Width-1:0] mem_q [Depth];
  logic [Width-1:0] rdata_q;

  // One process for both ports: the read samples the array before this edge's write lands,
  // which is the read-first rule above.
  always_ff @(posedge clk_i) begin
    if (we_i) begin
      mem_q[waddr_i] <= wdata_i;
    end
    if (re_i) begin
      rdata_q <= mem_q[raddr_i];
    end
  end

  assign rdata_o = rdata_q;

  // Every access stays inside the array (a rule for the caller).
  `ASSUME(a_waddr_range, we_i |-> (32'(waddr_i) < Depth))
  `ASSUME(a_raddr_range, re_i |-> (32'(raddr_i) < Depth))

endmodule : pm_sram_1r1w
