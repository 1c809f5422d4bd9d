// Assertion macros in the manner of lowRISC's prim_assert.sv, so every module states its
// properties the same way (docs/architecture.md, "Adding a block"):
//   `ASSERT(name, prop)        a property of the module's own behaviour (outputs, registers);
//   `ASSUME(name, prop)        a property the module relies on from its inputs (a protocol rule
//                              its environment must keep: in simulation it is checked like an
//                              assertion, and a formal tool takes it as a constraint);
//   `ASSERT_INIT(name, prop)   an elaboration-time condition on parameters (widths, limits);
//   `ASSERT_KNOWN(name, sig)   an output is never X/Z after reset (meaningful in 4-state
//                              simulators; Verilator is 2-state).
// Clock and reset default to clk_i and rst_ni; properties are disabled while reset is active.
// Nothing is emitted for synthesis.
`ifndef PM_ASSERT_SVH
`define PM_ASSERT_SVH

`ifndef SYNTHESIS

`define ASSERT(__name, __prop, __clk = clk_i, __rst_n = rst_ni) \
  __name : assert property (@(posedge __clk) disable iff (!(__rst_n)) (__prop)) \
    else $error("[ASSERT FAILED] [%m] %s", `"__name`");

`define ASSUME(__name, __prop, __clk = clk_i, __rst_n = rst_ni) \
  __name : assume property (@(posedge __clk) disable iff (!(__rst_n)) (__prop)) \
    else $error("[ASSUME FAILED] [%m] %s", `"__name`");

`define ASSERT_INIT(__name, __prop) \
  initial begin : __name \
    if (!(__prop)) $fatal(1, "[ASSERT_INIT FAILED] [%m] %s", `"__name`"); \
  end

`define ASSERT_KNOWN(__name, __sig, __clk = clk_i, __rst_n = rst_ni) \
  `ASSERT(__name, !$isunknown(__sig), __clk, __rst_n)

`else

`define ASSERT(__name, __prop, __clk = clk_i, __rst_n = rst_ni)
`define ASSUME(__name, __prop, __clk = clk_i, __rst_n = rst_ni)
`define ASSERT_INIT(__name, __prop)
`define ASSERT_KNOWN(__name, __sig, __clk = clk_i, __rst_n = rst_ni)

`endif

`endif // PM_ASSERT_SVH
