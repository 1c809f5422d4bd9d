// Single-port SRAM, one read or one write per cycle, in the manner of PULP's common_cells
// tc_sram and lowRISC's prim_ram_1p: a behavioural array that Verilator simulates and that
// synthesis infers as one memory ($mem_v2 in Yosys; docs/synthesis.md shows it), to be swapped
// for a technology macro of the same ports. The photon gatherer's cache tags and data are meant
// to be built on it (issue 10). Cycle model: pm_model::hw::sram_1rw (model/src/hw/sram_1rw.rs);
// stimulus testbench/src/stim/sram_1rw.rs; lockstep test testbench/tests/sram_1rw.rs.
//
// Timing contract (one clock, the port acts on its rising edge):
// - req_i high with we_i high: wdata_i is stored at addr_i at the edge; rdata_o keeps its value.
// - req_i high with we_i low: the word at addr_i is registered at the edge and appears on
//   rdata_o from the next cycle on (one cycle of read latency).
// - req_i low: nothing happens; rdata_o holds the last word read.
// - No reset of the contents or of rdata_o: a word never written reads as whatever the array
//   holds (zero in this project's Verilator builds, --x-initial 0, and in the cycle model; no
//   caller may rely on it). rst_ni only qualifies the assertions.
// - addr_i must be below Depth whenever req_i is high (an ASSUME); out of range a write is
//   dropped and a read returns zero in simulation.
//
// The default parameters are those of the lockstep test: a depth that is not a power of two,
// so that the address-range assertion can fire, a word wider than 32 bits (two words on the
// harness's buses), and 12 kbit of storage, above the 1 kbit limit that scripts/synth.sh
// --check enforces for arrays kept as memories.
`include "pm_assert.svh"

module pm_sram_1rw #(
  parameter int unsigned Width = 48,
  parameter int unsigned Depth = 264,
  localparam int unsigned AddrW = (Depth > 1) ? $clog2(Depth) : 1
) (
  input  logic             clk_i,
  input  logic             rst_ni,
  input  logic             req_i,
  input  logic             we_i,
  input  logic [AddrW-1:0] addr_i,
  input  logic [Width-1:0] wdata_i,
  output logic [Width-1:0] rdata_o
);

  logic [Width-1:0] mem_q [Depth];
  logic [Width-1:0] rdata_q;

  always_ff @(posedge clk_i) begin
    if (req_i) begin
      if (we_i) begin
        mem_q[addr_i] <= wdata_i;
      end else begin
        rdata_q <= mem_q[addr_i];
      end
    end
  end

  assign rdata_o = rdata_q;

  // Every access stays inside the array (a rule for the caller).
  `ASSUME(a_addr_range, req_i |-> (32'(addr_i) < Depth))

endmodule : pm_sram_1rw
