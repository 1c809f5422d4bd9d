// The controller's combined importance-sampling table (seed section 7.3.3: "the energy table
// is prepared into a combined p.d.f. table suitable for generating final gather ray
// directions"; the combination p = (N_B/N) p_B + (N_P/N) p_P of chapter 6). Bit-exact to
// pm_model::controller::datapath::{HwTable, w_ic} (docs/controller.md, "Hardware datapath");
// cycle model model/src/hw/ctrl_is_table.rs; stimulus testbench/src/stim/ctrl_is_table.rs; test
// testbench/tests/ctrl_is_table.rs.
//
// - Load (load_valid_i && load_ready_o): the C_J binary16 cells of one IS/Ravg answer
//   (Table 7.6 pLi). Three passes of C_J cycles, one cell per cycle: StMax (exact cell units and
//   their maximum), StSum (the block shift to CELL_BITS bits, the sum S), StWeights
//   (q_c = (256 + 2F) S + 256 C_J e_c, or 1 when S = 0, and their total T).
// - Sample (smp_valid_i && smp_ready_o, in StReady): StPick walks the cells, one per cycle, to
//   the first c with u T < 2^24 sum_{k<=c} q_k; StDiv divides T 2^16 by q_c, one quotient bit per
//   cycle (26 bits); then res_valid_o with cell_o and w_ic_o = fix_to_fp16(ratio kw, 48) until
//   res_ready_i.
// Timing: load_ready_o in StEmpty and StReady (a load replaces the table); smp_ready_o in
// StReady while no load is offered (a load has priority over a sample in the same cycle); a load takes 3 C_J cycles; a sample accepted in cycle s
// gives res_valid_o in cycle s + 1 + (c + 1) + 26 for picked cell c.
`include "pm_assert.svh"

module pm_ctrl_is_table
  import pm_pg_pkg::*;
  import pm_ctrl_pkg::*;
#(
  parameter int unsigned Cells = PG_CJ
) (
  input  logic                  clk_i,
  input  logic                  rst_ni,
  input  logic [11:0]           cfg_floor_i,
  input  logic                  load_valid_i,
  output logic                  load_ready_o,
  input  logic [16*Cells-1:0]   cells_i,
  // After cells_i: Verilator 5.006 lists this wide port before a 64-bit one declared earlier.
  input  logic [33:0]           cfg_kw_i,
  input  logic                  smp_valid_i,
  output logic                  smp_ready_o,
  input  logic [23:0]           u_i,
  output logic                  res_valid_o,
  input  logic                  res_ready_i,
  output logic [7:0]            cell_o,
  output logic [15:0]           w_ic_o
);

  typedef enum logic [2:0] {
    StEmpty,
    StMax,
    StSum,
    StWeights,
    StReady,
    StPick,
    StDiv,
    StOut
  } state_e;

  localparam int unsigned CntW = (Cells > 1) ? $clog2(Cells) : 1;
  localparam logic [CntW-1:0] Last = CntW'(Cells - 1);
  localparam int unsigned DivBits = 26;

  state_e state_q, state_d;
  logic [CntW-1:0] cnt_q, cnt_d, pick_q, pick_d;
  logic [15:0] cells_q [Cells];
  logic [40:0] e_q [Cells];
  logic [47:0] q_q [Cells];
  logic [40:0] max_q, max_d;
  logic [5:0]  shift_q, shift_d;
  logic [47:0] sum_q, sum_d, total_q, total_d;
  logic [71:0] ut_q, ut_d, cum_q, cum_d;
  logic [63:0] rem_q, rem_d, quo_q, quo_d;
  logic [4:0]  dbit_q, dbit_d;
  logic [7:0]  cell_q, cell_d;
  logic [15:0] w_ic_q, w_ic_d;
  // Per-cycle writes of the cell arrays.
  logic        e_we, q_we;
  logic [40:0] e_wd;
  logic [47:0] q_wd;

  assign load_ready_o = (state_q == StEmpty) || (state_q == StReady);
  assign smp_ready_o  = (state_q == StReady) && !load_valid_i;
  assign res_valid_o  = (state_q == StOut);
  assign cell_o       = cell_q;
  assign w_ic_o       = w_ic_q;

  // Bits of a value (0 for 0).
  function automatic logic [5:0] bitlen41(input logic [40:0] v);
    logic [5:0] n;
    n = '0;
    for (int i = 0; i < 41; i++) begin
      if (v[i]) begin
        n = 6'(i + 1);
      end
    end
    return n;
  endfunction

  always_comb begin
    logic [40:0] e;
    logic [5:0]  bl;
    logic [71:0] cum;
    logic [71:0] d;
    logic [4:0]  b;
    /* verilator lint_off UNUSEDSIGNAL */
    logic [63:0] prod;
    /* verilator lint_on UNUSEDSIGNAL */
    state_d = state_q;
    cnt_d   = cnt_q;
    pick_d  = pick_q;
    max_d   = max_q;
    shift_d = shift_q;
    sum_d   = sum_q;
    total_d = total_q;
    ut_d    = ut_q;
    cum_d   = cum_q;
    rem_d   = rem_q;
    quo_d   = quo_q;
    dbit_d  = dbit_q;
    cell_d  = cell_q;
    w_ic_d  = w_ic_q;
    e_we    = 1'b0;
    q_we    = 1'b0;
    e_wd    = '0;
    q_wd    = '0;
    e = '0; bl = '0; cum = '0; d = '0; b = '0; prod = '0;
    unique case (state_q)
      StEmpty, StReady: begin
        if (load_valid_i) begin
          cnt_d   = '0;
          max_d   = '0;
          state_d = StMax;
        end else if (state_q == StReady && smp_valid_i) begin
          ut_d    = 72'(u_i) * 72'(total_q);
          cum_d   = '0;
          cnt_d   = '0;
          state_d = StPick;
        end
      end
      StMax: begin
        e     = cell_units(cells_q[cnt_q]);
        e_we  = 1'b1;
        e_wd  = e;
        max_d = (e > max_q) ? e : max_q;
        cnt_d = cnt_q + 1'b1;
        if (cnt_q == Last) begin
          bl      = bitlen41(max_d);
          shift_d = (bl > 6'(CELL_BITS)) ? bl - 6'(CELL_BITS) : '0;
          sum_d   = '0;
          cnt_d   = '0;
          state_d = StSum;
        end
      end
      StSum: begin
        e     = e_q[cnt_q] >> shift_q;
        e_we  = 1'b1;
        e_wd  = e;
        sum_d = sum_q + 48'(e);
        cnt_d = cnt_q + 1'b1;
        if (cnt_q == Last) begin
          total_d = '0;
          cnt_d   = '0;
          state_d = StWeights;
        end
      end
      StWeights: begin
        q_we = 1'b1;
        if (sum_q == '0) begin
          q_wd = 48'd1;
        end else begin
          q_wd = (48'd256 + {35'b0, cfg_floor_i, 1'b0}) * sum_q
               + 48'(256 * Cells) * 48'(e_q[cnt_q]);
        end
        total_d = total_q + q_wd;
        cnt_d   = cnt_q + 1'b1;
        if (cnt_q == Last) begin
          cnt_d   = '0;
          state_d = StReady;
        end
      end
      StPick: begin
        cum   = cum_q + 72'(q_q[cnt_q]);
        cum_d = cum;
        cnt_d = cnt_q + 1'b1;
        if (ut_q < (cum << 24) || cnt_q == Last) begin
          pick_d  = cnt_q;
          rem_d   = {total_q, 16'b0};
          quo_d   = '0;
          dbit_d  = 5'(DivBits);
          state_d = StDiv;
        end
      end
      StDiv: begin
        b = dbit_q - 5'd1;
        d = 72'(q_q[pick_q]) << b;
        if (72'(rem_q) >= d) begin
          rem_d = rem_q - d[63:0];
          quo_d = quo_q | (64'd1 << b);
        end
        dbit_d = b;
        if (b == '0) begin
          cell_d  = 8'(pick_q);
          prod    = quo_d * {30'b0, cfg_kw_i};
          w_ic_d  = fix_to_fp16(prod, 16 + KW_FRAC);
          state_d = StOut;
        end
      end
      StOut: begin
        if (res_ready_i) begin
          state_d = StReady;
        end
      end
      default: state_d = StEmpty;
    endcase
  end

  // The cell arrays: written one entry per cycle, no reset of their contents.
  always_ff @(posedge clk_i) begin
    if (load_ready_o && load_valid_i) begin
      for (int k = 0; k < Cells; k++) begin
        cells_q[k] <= cells_i[16*k +: 16];
      end
    end
    if (e_we) begin
      e_q[cnt_q] <= e_wd;
    end
    if (q_we) begin
      q_q[cnt_q] <= q_wd;
    end
  end

  always_ff @(posedge clk_i or negedge rst_ni) begin
    if (!rst_ni) begin
      state_q <= StEmpty;
      cnt_q   <= '0;
      pick_q  <= '0;
      max_q   <= '0;
      shift_q <= '0;
      sum_q   <= '0;
      total_q <= '0;
      ut_q    <= '0;
      cum_q   <= '0;
      rem_q   <= '0;
      quo_q   <= '0;
      dbit_q  <= '0;
      cell_q  <= '0;
      w_ic_q  <= '0;
    end else begin
      state_q <= state_d;
      cnt_q   <= cnt_d;
      pick_q  <= pick_d;
      max_q   <= max_d;
      shift_q <= shift_d;
      sum_q   <= sum_d;
      total_q <= total_d;
      ut_q    <= ut_d;
      cum_q   <= cum_d;
      rem_q   <= rem_d;
      quo_q   <= quo_d;
      dbit_q  <= dbit_d;
      cell_q  <= cell_d;
      w_ic_q  <= w_ic_d;
    end
  end

`ifndef SYNTHESIS
  logic [71:0] div_limit;  // the divider's invariant: the remainder stays below q_c 2^bit
  assign div_limit = {24'b0, q_q[pick_q]} << dbit_q;
`endif
  `ASSERT_INIT(a_cells_fit, Cells >= 1 && Cells <= 256)
  `ASSUME(m_load_stable, load_valid_i && !load_ready_o |=> load_valid_i && $stable(cells_i))
  `ASSUME(m_smp_stable, smp_valid_i && !smp_ready_o && !load_valid_i |=> smp_valid_i
    && $stable(u_i))
  `ASSERT(a_res_stable, res_valid_o && !res_ready_i |=> res_valid_o && $stable(cell_o)
    && $stable(w_ic_o))
  `ASSERT(a_quotient_fits, state_q == StDiv |-> {8'b0, rem_q} < div_limit)
  `ASSERT_KNOWN(a_known_res_valid, res_valid_o)

endmodule : pm_ctrl_is_table
