// Photon processor of the photon gatherer (seed section 7.3.4, Figure 7.3; results of Table
// 7.6): takes one gather job (final-gather hit of Table 7.3, caustic or IS/Ravg request of
// Table 7.4), traverses the map's kd-tree heap over a memory port (one 16-byte record per
// read, at most one read outstanding), keeps the k nearest accepted photons in an
// insertion-sorted list, and finishes the result packet with the bit-exact datapath of
// docs/gatherer.md ("Datapath"). Micro-architecture in docs/gatherer.md ("Processor"); the
// cycle model pm_model::gatherer::processor mirrors it register for register.
//
// One FSM:
//   IDLE  job_ready_o; a job is latched                          -> START
//   START zero-answer jobs (hit = 0, empty map, k = 0)           -> LOOP, else node 1 -> REQ
//   REQ   mem_req_valid_o with the node's record address          -> WAIT on mem_req_ready_i
//   WAIT  the response is latched                                 -> EXAM
//   EXAM  distance/normal checks, list insertion, far child pushed
//                                                   -> REQ (near child) or POP
//   POP   stack empty -> LOOP; a popped subtree beyond the bound is culled (stay); else -> REQ
//   LOOP  one list entry per cycle: power sums, or energy-table cell_ix and Ravg
//                                                   -> FIN (final-gather, caustic) or RES
//   FIN   six steps of the radiance finish (three fp16 multipliers, three pow2 units) -> RES
//   RES   res_valid_o until res_ready_i                           -> IDLE
// Every output is a function of registers only (and of the static cfg_i: the map's base).
module pm_pg_processor
  import pm_pkg::*;
  import pm_pg_pkg::*;
(
  input  logic                clk_i,
  input  logic                rst_ni,
  input  pg_cfg_t             cfg_i,
  input  logic                job_valid_i,
  output logic                job_ready_o,
  input  logic [1:0]          job_kind_i,
  input  logic [JOB_W-1:0]    job_bits_i,
  output logic                mem_req_valid_o,
  input  logic                mem_req_ready_i,
  output logic [31:0]         mem_req_addr_o,
  input  logic                mem_rsp_valid_i,
  input  logic [127:0]        mem_rsp_data_i,
  output logic                res_valid_o,
  input  logic                res_ready_i,
  output logic [PG_RES_W-1:0] res_o,
  output logic                busy_o
);

  typedef enum logic [3:0] {
    StIdle  = 4'd0,
    StStart = 4'd1,
    StReq   = 4'd2,
    StWait  = 4'd3,
    StExam  = 4'd4,
    StPop   = 4'd5,
    StLoop  = 4'd6,
    StFin   = 4'd7,
    StRes   = 4'd8
  } state_e;

  localparam int unsigned SpW  = $clog2(STACK_DEPTH + 1);
  localparam int unsigned CntW = $clog2(K_MAX + 1);
  localparam int unsigned CellW = (PG_CJ > 1) ? $clog2(PG_CJ) : 1;

  // List entry payload: {phi7, theta7, ravg, power.b, power.g, power.r}.
  typedef struct packed {
    logic [6:0]  dphi;
    logic [6:0]  dtheta;
    logic [15:0] ravg;
    logic [15:0] pb;
    logic [15:0] pg;
    logic [15:0] pr;
  } pay_t;

  ///////////////
  // Registers //
  ///////////////
  state_e            state_q, state_d;
  logic [1:0]        kind_q, kind_d;
  logic [JOB_W-1:0]  job_q, job_d;
  logic [31:0]       node_q, node_d;
  logic [127:0]      rec_q, rec_d;
  logic [31:0]       stk_node_q [STACK_DEPTH];
  logic [31:0]       stk_b2_q [STACK_DEPTH];
  logic [SpW-1:0]    sp_q, sp_d;
  logic [33:0]       lst_d2_q [K_MAX];
  logic [31:0]       lst_node_q [K_MAX];
  pay_t              lst_pay_q [K_MAX];
  logic [CntW-1:0]   cnt_q, cnt_d;
  logic [CntW-1:0]   idx_q, idx_d;
  logic [15:0]       sum_q [3];
  logic [15:0]       sum_d [3];
  logic [15:0]       cell_q [PG_CJ];
  logic [15:0]       cell_d [PG_CJ];
  logic [15:0]       ravg_q, ravg_d;
  logic              found_q, found_d;
  logic [2:0]        fstep_q, fstep_d;
  logic [15:0]       p_q, p_d;
  logic signed [9:0] s_q, s_d;
  logic [15:0]       v_q [3];
  logic [15:0]       v_d [3];
  logic [15:0]       fp_q [3];
  logic [15:0]       fp_d [3];
  logic [15:0]       ep_q [3];
  logic [15:0]       ep_d [3];

  // Stack and list write controls (the arrays are written in always_ff).
  logic              push, insert;
  logic [31:0]       push_node, push_b2;
  logic [CntW-1:0]   ins_pos;

  ////////////////////////
  // The job's fields    //
  ////////////////////////
  rc_fg_hit_t        j_fg;
  /* verilator lint_off UNUSEDSIGNAL */
  ctrl_pg_caustic_t  j_ca;  // omega_o and the type bit are not needed
  ctrl_pg_is_ravg_t  j_is;
  /* verilator lint_on UNUSEDSIGNAL */
  pg_map_cfg_t       mc;
  logic [15:0]       qx [3];
  dir2_t             qdir;
  logic              j_tag;
  pix_ofs_t          j_ofs;
  logic [15:0]       w_acc [3];
  logic [15:0]       f_d [3];

  always_comb begin
    j_fg = rc_fg_hit_t'(job_q[RC_FG_HIT_W-1:0]);
    j_ca = ctrl_pg_caustic_t'(job_q[CTRL_PG_CAUSTIC_W-1:0]);
    j_is = ctrl_pg_is_ravg_t'(job_q[CTRL_PG_IS_RAVG_W-1:0]);
    mc   = (kind_q == PG_JOB_CAUSTIC) ? cfg_i.caustic : cfg_i.indirect;
    case (kind_q)
      PG_JOB_FG: begin
        qx    = '{j_fg.y.x, j_fg.y.y, j_fg.y.z};
        qdir  = j_fg.f_p.n;
        j_tag = j_fg.tag;
        j_ofs = j_fg.xo_yo;
        w_acc = '{j_fg.w_acc.r, j_fg.w_acc.g, j_fg.w_acc.b};
        f_d   = '{j_fg.f_p.f_d.r, j_fg.f_p.f_d.g, j_fg.f_p.f_d.b};
      end
      PG_JOB_CAUSTIC: begin
        qx    = '{j_ca.x.x, j_ca.x.y, j_ca.x.z};
        qdir  = j_ca.f_p.n;
        j_tag = j_ca.tag;
        j_ofs = j_ca.xo_yo;
        w_acc = '{j_ca.w_acc.r, j_ca.w_acc.g, j_ca.w_acc.b};
        f_d   = '{j_ca.f_p.f_d.r, j_ca.f_p.f_d.g, j_ca.f_p.f_d.b};
      end
      default: begin
        qx    = '{j_is.x.x, j_is.x.y, j_is.x.z};
        qdir  = j_is.n;
        j_tag = j_is.tag;
        j_ofs = j_is.xo_yo;
        w_acc = '{16'h0, 16'h0, 16'h0};
        f_d   = '{16'h0, 16'h0, 16'h0};
      end
    endcase
  end

  ////////////////////////////////////////////
  // Query normal and hemisphere frame (ROM) //
  ////////////////////////////////////////////
  logic signed [15:0] q_st, q_ct, q_sp, q_cp;
  logic signed [15:0] nrm [3];
  logic signed [15:0] ft [3];
  logic signed [15:0] fb [3];

  always_comb begin
    q_st   = sin_q14({1'b0, qdir.theta[15:4]});
    q_ct   = cos_q14({1'b0, qdir.theta[15:4]});
    q_sp   = sin_q14(qdir.phi[15:3]);
    q_cp   = cos_q14(qdir.phi[15:3]);
    nrm[0] = mul_q14(q_st, q_cp);
    nrm[1] = mul_q14(q_st, q_sp);
    nrm[2] = q_ct;
    ft[0]  = mul_q14(q_ct, q_cp);
    ft[1]  = mul_q14(q_ct, q_sp);
    ft[2]  = -q_st;
    fb[0]  = -q_sp;
    fb[1]  = q_cp;
    fb[2]  = 16'sd0;
  end

  // Index of the last list entry (cnt_q - 1; unused while the list is empty).
  logic [CntW-2:0] cnt_m1;
  assign cnt_m1 = cnt_q[CntW-2:0] - 1'b1;

  // Current bound: the k-th dist2 once k photons are held, max_radius^2 before.
  logic        full;
  logic [63:0] bound;
  logic [33:0] last_d2;

  always_comb begin
    full    = (cnt_q == CntW'(mc.k)) && (mc.k != 8'd0);
    last_d2 = (cnt_q == '0) ? '0 : lst_d2_q[cnt_m1];
    bound   = full ? {30'b0, last_d2} : mc.max_radius2;
  end

  ////////////////////////
  // Record examination //
  ////////////////////////
  logic [15:0]        rp [3];
  logic [15:0]        r_ravg;
  logic [1:0]         r_axis;
  logic [6:0]         r_theta, r_phi;
  logic signed [16:0] dd [3];
  logic signed [33:0] dd34;
  logic signed [33:0] delta34;
  logic [33:0]        d2;
  logic signed [15:0] w_st, w_ct, w_sp, w_cp;
  logic signed [15:0] wq [3];
  logic signed [35:0] ff_dot;
  logic signed [35:0] disc_dot;
  logic [35:0]        disc_abs;
  logic               acc_ok;
  logic               key_lt_last;
  logic [CntW-1:0]    pos_cnt;
  logic signed [16:0] delta;
  logic [32:0]        near_c, far_c;
  logic               has_kids;

  always_comb begin
    rp[0]   = rec_q[15:0];
    rp[1]   = rec_q[31:16];
    rp[2]   = rec_q[47:32];
    r_ravg  = rec_q[111:96];
    r_axis  = rec_q[113:112];
    r_theta = rec_q[120:114];
    r_phi   = rec_q[127:121];
    d2 = '0;
    for (int a = 0; a < 3; a++) begin
      dd[a]  = $signed({1'b0, rp[a]}) - $signed({1'b0, qx[a]});
      dd34   = 34'(dd[a]);
      d2     = d2 + 34'(dd34 * dd34);
    end
    // Photon direction from the same ROM: theta = 32 t, phi = 64 p (units pi / 4096).
    w_st  = sin_q14({1'b0, r_theta, 5'b0});
    w_ct  = cos_q14({1'b0, r_theta, 5'b0});
    w_sp  = sin_q14({r_phi, 6'b0});
    w_cp  = cos_q14({r_phi, 6'b0});
    wq[0] = mul_q14(w_st, w_cp);
    wq[1] = mul_q14(w_st, w_sp);
    wq[2] = w_ct;
    ff_dot = 36'(wq[0]) * 36'(nrm[0]) + 36'(wq[1]) * 36'(nrm[1]) + 36'(wq[2]) * 36'(nrm[2]);
    disc_dot = 36'(dd[0]) * 36'(nrm[0]) + 36'(dd[1]) * 36'(nrm[1])
             + 36'(dd[2]) * 36'(nrm[2]);
    disc_abs = disc_dot[35] ? 36'(-disc_dot) : 36'(disc_dot);
    acc_ok = ({30'b0, d2} <= mc.max_radius2)
          && (!mc.ff_en || ff_dot < 0)
          && ({20'b0, disc_abs, 8'b0} <= mc.disc_lim);
    // Insertion position: entries with (dist2, node) below the new key.
    pos_cnt = '0;
    for (int i = 0; i < K_MAX; i++) begin
      if (CntW'(i) < cnt_q && ((lst_d2_q[i] < d2)
          || (lst_d2_q[i] == d2 && lst_node_q[i] < node_q))) begin
        pos_cnt = pos_cnt + 1'b1;
      end
    end
    key_lt_last = (cnt_q != '0)
        && ((d2 < last_d2) || (d2 == last_d2 && node_q < lst_node_q[cnt_m1]));
    // Children.
    case (r_axis)
      2'd0:    delta = $signed({1'b0, qx[0]}) - $signed({1'b0, rp[0]});
      2'd1:    delta = $signed({1'b0, qx[1]}) - $signed({1'b0, rp[1]});
      default: delta = $signed({1'b0, qx[2]}) - $signed({1'b0, rp[2]});
    endcase
    has_kids = (r_axis != 2'd3) && ({node_q, 1'b0} <= {1'b0, mc.nodes});
    near_c   = (delta <= 0) ? {node_q, 1'b0} : {node_q, 1'b1};
    far_c    = (delta <= 0) ? {node_q, 1'b1} : {node_q, 1'b0};
  end

  ////////////////////////////////////////
  // List loop: sums, energy cells, Ravg //
  ////////////////////////////////////////
  pay_t               ent;
  logic signed [15:0] e_st, e_ct, e_sp, e_cp;
  logic signed [15:0] ew [3];
  logic signed [31:0] wz, wx, wy;
  logic [63:0]        z2;
  logic signed [63:0] wz64;
  logic [CellW-1:0]   row, col, cell_ix;
  logic               col_found;
  logic signed [47:0] cr0, cr1;
  logic               cell_ok;

  // Shared fp16 units.
  logic [15:0] add0_a, add0_b, add0_y, add1_a, add1_b, add1_y, add2_a, add2_b, add2_y;
  logic [15:0] add_y [3];
  logic [15:0] mul_a [3];
  logic [15:0] mul_b [3];
  logic [15:0] mul_y [3];
  logic [15:0] pw_y [3];

  always_comb begin
    ent  = lst_pay_q[idx_q[CntW-2:0]];
    e_st = sin_q14({1'b0, ent.dtheta, 5'b0});
    e_ct = cos_q14({1'b0, ent.dtheta, 5'b0});
    e_sp = sin_q14({ent.dphi, 6'b0});
    e_cp = cos_q14({ent.dphi, 6'b0});
    // Arrival direction w = -omega_in.
    ew[0] = -mul_q14(e_st, e_cp);
    ew[1] = -mul_q14(e_st, e_sp);
    ew[2] = -e_ct;
    wz = dot_q14(ew[0], ew[1], ew[2], nrm[0], nrm[1], nrm[2]);
    wx = dot_q14(ew[0], ew[1], ew[2], ft[0], ft[1], ft[2]);
    wy = dot_q14(ew[0], ew[1], ew[2], fb[0], fb[1], fb[2]);
    wz64 = 64'(wz);
    z2 = 64'(wz64 * wz64) * 64'(PG_CJ_THETA);
    row = '0;
    for (int r = 1; r < PG_CJ_THETA; r++) begin
      if (z2 <= ((64'(PG_CJ_THETA) - 64'(r)) << 28)) begin
        row = row + 1'b1;
      end
    end
    col       = '0;
    col_found = 1'b0;
    cr0       = '0;
    cr1       = '0;
    for (int c = 0; c < PG_CJ_PHI; c++) begin
      cr0 = 48'(PHI_BX[c]) * 48'(wy) - 48'(PHI_BY[c]) * 48'(wx);
      cr1 = 48'(PHI_BX[(c + 1) % PG_CJ_PHI]) * 48'(wy)
          - 48'(PHI_BY[(c + 1) % PG_CJ_PHI]) * 48'(wx);
      if (!col_found && cr0 >= 0 && cr1 < 0) begin
        col       = CellW'(c);
        col_found = 1'b1;
      end
    end
    cell_ix    = CellW'(row * CellW'(PG_CJ_PHI) + col);
    cell_ok = (wz > 0);
  end

  // Radiance finish operands.
  logic [5:0]  r2_e;
  logic [9:0]  r2_idx;
  logic [63:0] r2;
  /* verilator lint_off UNUSEDSIGNAL */
  logic [63:0] r2_norm;  // only the 10 bits below the leading one
  /* verilator lint_on UNUSEDSIGNAL */

  always_comb begin
    r2   = (bound == '0) ? 64'd1 : bound;
    r2_e = '0;
    for (int b = 0; b < 64; b++) begin
      if (r2[b]) begin
        r2_e = 6'(b);
      end
    end
    r2_norm = r2 << (6'd63 - r2_e);
    r2_idx  = r2_norm[62:53];
  end

  // Multiplier operands.
  always_comb begin
    for (int c = 0; c < 3; c++) begin
      mul_a[c] = v_q[c];
      mul_b[c] = '0;
    end
    if (state_q == StLoop) begin
      mul_a[0] = ent.pr;
      mul_b[0] = LUMA_R;
      mul_a[1] = ent.pg;
      mul_b[1] = LUMA_G;
      mul_a[2] = ent.pb;
      mul_b[2] = LUMA_B;
    end else begin
      for (int c = 0; c < 3; c++) begin
        case (fstep_q)
          3'd0: begin
            mul_a[c] = mc.scale_mant;
            mul_b[c] = RECIP_LUT[r2_idx];
          end
          3'd1: begin
            mul_a[c] = sum_q[c];
            mul_b[c] = p_q;
          end
          3'd3: begin
            mul_a[c] = v_q[c];
            mul_b[c] = f_d[c];
          end
          3'd4: begin
            mul_a[c] = w_acc[c];
            mul_b[c] = v_q[c];
          end
          default: begin
            mul_a[c] = j_fg.w_ic;
            mul_b[c] = v_q[c];
          end
        endcase
      end
    end
  end

  // Adder operands: power sums, or (IS/Ravg) the luminance chain into the entry's cell.
  logic is_loop;
  assign is_loop = (state_q == StLoop) && (kind_q == PG_JOB_IS_RAVG);
  assign add0_a  = is_loop ? mul_y[0] : sum_q[0];
  assign add0_b  = is_loop ? mul_y[1] : ent.pr;
  assign add1_a  = is_loop ? add0_y : sum_q[1];
  assign add1_b  = is_loop ? mul_y[2] : ent.pg;
  assign add2_a  = is_loop ? cell_q[cell_ix] : sum_q[2];
  assign add2_b  = is_loop ? add1_y : ent.pb;
  assign add_y   = '{add0_y, add1_y, add2_y};

  logic [15:0] add0_raw, add1_raw, add2_raw;
  pm_fp16_add u_add0 (
    .a_i   (add0_a),
    .b_i   (add0_b),
    .sum_o (add0_raw)
  );
  pm_fp16_add u_add1 (
    .a_i   (add1_a),
    .b_i   (add1_b),
    .sum_o (add1_raw)
  );
  pm_fp16_add u_add2 (
    .a_i   (add2_a),
    .b_i   (add2_b),
    .sum_o (add2_raw)
  );
  assign add0_y = clamp_nonneg(add0_raw);
  assign add1_y = clamp_nonneg(add1_raw);
  assign add2_y = clamp_nonneg(add2_raw);

  for (genvar c = 0; c < 3; c++) begin : g_units
    logic [15:0] mul_raw;
    pm_fp16_mul u_mul (
      .a_i    (mul_a[c]),
      .b_i    (mul_b[c]),
      .prod_o (mul_raw)
    );
    pm_fp16_pow2 u_pow2 (
      .x_i (v_q[c]),
      .s_i (s_q),
      .y_o (pw_y[c])
    );
    assign mul_y[c] = clamp_nonneg(mul_raw);
  end

  /////////
  // FSM //
  /////////
  logic zero_job;
  logic [SpW-2:0] sp_top;

  assign sp_top = sp_q[SpW-2:0] - 1'b1;

  always_comb begin
    state_d   = state_q;
    kind_d    = kind_q;
    job_d     = job_q;
    node_d    = node_q;
    rec_d     = rec_q;
    sp_d      = sp_q;
    cnt_d     = cnt_q;
    idx_d     = idx_q;
    sum_d     = sum_q;
    cell_d    = cell_q;
    ravg_d    = ravg_q;
    found_d   = found_q;
    fstep_d   = fstep_q;
    p_d       = p_q;
    s_d       = s_q;
    v_d       = v_q;
    fp_d      = fp_q;
    ep_d      = ep_q;
    push      = 1'b0;
    push_node = far_c[31:0];
    delta34   = 34'(delta);
    push_b2   = 32'(delta34 * delta34);
    insert    = 1'b0;
    ins_pos   = pos_cnt;
    zero_job  = (kind_q == PG_JOB_FG && !j_fg.hit) || mc.nodes == '0 || mc.k == '0;

    unique case (state_q)
      StIdle: begin
        if (job_valid_i) begin
          kind_d  = job_kind_i;
          job_d   = job_bits_i;
          sp_d    = '0;
          cnt_d   = '0;
          idx_d   = '0;
          sum_d   = '{16'h0, 16'h0, 16'h0};
          for (int i = 0; i < PG_CJ; i++) begin
            cell_d[i] = 16'h0;
          end
          ravg_d  = 16'h7c00;
          found_d = 1'b0;
          fstep_d = '0;
          state_d = StStart;
        end
      end
      StStart: begin
        node_d  = 32'd1;
        state_d = zero_job ? StLoop : StReq;
      end
      StReq: begin
        if (mem_req_ready_i) begin
          state_d = StWait;
        end
      end
      StWait: begin
        if (mem_rsp_valid_i) begin
          rec_d   = mem_rsp_data_i;
          state_d = StExam;
        end
      end
      StExam: begin
        if (acc_ok && (!full || key_lt_last)) begin
          insert = 1'b1;
          if (!full) begin
            cnt_d = cnt_q + 1'b1;
          end
        end
        if (has_kids && far_c <= {1'b0, mc.nodes}) begin
          push = 1'b1;
          sp_d = sp_q + 1'b1;
        end
        if (has_kids && near_c <= {1'b0, mc.nodes}) begin
          node_d  = near_c[31:0];
          state_d = StReq;
        end else begin
          state_d = StPop;
        end
      end
      StPop: begin
        if (sp_q == '0) begin
          idx_d   = '0;
          state_d = StLoop;
        end else begin
          sp_d    = sp_q - 1'b1;
          if ({32'b0, stk_b2_q[sp_top]} <= bound) begin
            node_d  = stk_node_q[sp_top];
            state_d = StReq;
          end
        end
      end
      StLoop: begin
        if (idx_q == cnt_q) begin
          state_d = (kind_q == PG_JOB_IS_RAVG) ? StRes : StFin;
          fstep_d = '0;
        end else begin
          idx_d = idx_q + 1'b1;
          if (kind_q == PG_JOB_IS_RAVG) begin
            if (cell_ok) begin
              cell_d[cell_ix] = add_y[2];
            end
            if (!found_q && ent.ravg != 16'h7c00) begin
              ravg_d  = ent.ravg;
              found_d = 1'b1;
            end
          end else begin
            sum_d = add_y;
          end
        end
      end
      StFin: begin
        fstep_d = fstep_q + 1'b1;
        case (fstep_q)
          3'd0: begin
            p_d = mul_y[0];
            s_d = 10'($signed({mc.scale_exp[7], mc.scale_exp}) - $signed({3'b0, r2_e}));
          end
          3'd1: v_d = mul_y;
          3'd2: v_d = pw_y;
          3'd3: v_d = mul_y;
          3'd4: begin
            fp_d = mul_y;
            if (kind_q != PG_JOB_FG) begin
              state_d = StRes;
            end
          end
          default: begin
            ep_d    = mul_y;
            state_d = StRes;
          end
        endcase
      end
      StRes: begin
        if (res_ready_i) begin
          state_d = StIdle;
        end
      end
      default: state_d = StIdle;
    endcase
  end

  always_ff @(posedge clk_i or negedge rst_ni) begin
    if (!rst_ni) begin
      state_q <= StIdle;
      kind_q  <= '0;
      job_q   <= '0;
      node_q  <= '0;
      rec_q   <= '0;
      sp_q    <= '0;
      cnt_q   <= '0;
      idx_q   <= '0;
      sum_q   <= '{16'h0, 16'h0, 16'h0};
      for (int i = 0; i < PG_CJ; i++) begin
        cell_q[i] <= 16'h0;
      end
      ravg_q  <= 16'h7c00;
      found_q <= 1'b0;
      fstep_q <= '0;
      p_q     <= '0;
      s_q     <= '0;
      v_q     <= '{16'h0, 16'h0, 16'h0};
      fp_q    <= '{16'h0, 16'h0, 16'h0};
      ep_q    <= '{16'h0, 16'h0, 16'h0};
    end else begin
      state_q <= state_d;
      kind_q  <= kind_d;
      job_q   <= job_d;
      node_q  <= node_d;
      rec_q   <= rec_d;
      sp_q    <= sp_d;
      cnt_q   <= cnt_d;
      idx_q   <= idx_d;
      sum_q   <= sum_d;
      cell_q  <= cell_d;
      ravg_q  <= ravg_d;
      found_q <= found_d;
      fstep_q <= fstep_d;
      p_q     <= p_d;
      s_q     <= s_d;
      v_q     <= v_d;
      fp_q    <= fp_d;
      ep_q    <= ep_d;
    end
  end

  // Stack and list storage: no reset (read only below sp_q / cnt_q).
  always_ff @(posedge clk_i) begin
    if (push) begin
      stk_node_q[sp_q[SpW-2:0]] <= push_node;
      stk_b2_q[sp_q[SpW-2:0]]   <= push_b2;
    end
    if (insert) begin
      for (int i = K_MAX - 1; i > 0; i--) begin
        if (CntW'(i) > ins_pos) begin
          lst_d2_q[i]   <= lst_d2_q[i-1];
          lst_node_q[i] <= lst_node_q[i-1];
          lst_pay_q[i]  <= lst_pay_q[i-1];
        end
      end
      lst_d2_q[ins_pos[CntW-2:0]]   <= d2;
      lst_node_q[ins_pos[CntW-2:0]] <= node_q;
      lst_pay_q[ins_pos[CntW-2:0]]  <= '{dphi: r_phi, dtheta: r_theta, ravg: r_ravg,
                                         pb: rec_q[95:80], pg: rec_q[79:64], pr: rec_q[63:48]};
    end
  end

  /////////////
  // Outputs //
  /////////////
  pg_res_fg_t      o_fg;
  pg_res_caustic_t o_ca;
  pg_res_is_ravg_t o_is;

  always_comb begin
    o_fg         = '0;
    o_fg.tag     = j_tag;
    o_fg.ptype   = 2'd0;
    o_fg.xo_yo   = j_ofs;
    o_fg.fp_part = '{b: fp_q[2], g: fp_q[1], r: fp_q[0]};
    o_fg.e_part  = '{b: ep_q[2], g: ep_q[1], r: ep_q[0]};
    o_ca         = '0;
    o_ca.tag     = j_tag;
    o_ca.ptype   = 2'd1;
    o_ca.xo_yo   = j_ofs;
    o_ca.fp_part = '{b: fp_q[2], g: fp_q[1], r: fp_q[0]};
    o_is         = '0;
    o_is.tag     = j_tag;
    o_is.ptype   = 2'd2;
    o_is.xo_yo   = j_ofs;
    o_is.r_avg   = ravg_q;
    for (int i = 0; i < PG_CJ; i++) begin
      o_is.p_li[i] = cell_q[i];
    end
    res_o = '0;
    if (state_q == StRes) begin
      case (kind_q)
        PG_JOB_FG:      res_o = PG_RES_W'(o_fg);
        PG_JOB_CAUSTIC: res_o = PG_RES_W'(o_ca);
        default:        res_o = PG_RES_W'(o_is);
      endcase
    end
  end

  assign job_ready_o     = (state_q == StIdle);
  assign mem_req_valid_o = (state_q == StReq);
  assign mem_req_addr_o  = (state_q == StReq) ? (mc.base + 32'd64 + ((node_q - 32'd1) << 4)) : '0;
  assign res_valid_o     = (state_q == StRes);
  assign busy_o          = (state_q != StIdle);

`ifndef SYNTHESIS
  // Handshakes: an offered request or result stays offered and unchanged until taken.
  a_req_stable : assert property (@(posedge clk_i) disable iff (!rst_ni)
      (mem_req_valid_o && !mem_req_ready_i) |=> (mem_req_valid_o && $stable(mem_req_addr_o)));
  a_res_stable : assert property (@(posedge clk_i) disable iff (!rst_ni)
      (res_valid_o && !res_ready_i) |=> (res_valid_o && $stable(res_o)));
  // The job side obeys the same rule (a protocol check on the queue selector).
  a_job_stable : assert property (@(posedge clk_i) disable iff (!rst_ni)
      (job_valid_i && !job_ready_o) |=>
        (job_valid_i && $stable(job_bits_i) && $stable(job_kind_i)));
  // One outstanding read: a response comes only while one is awaited, and no new request is
  // offered before it.
  a_rsp_expected : assert property (@(posedge clk_i) disable iff (!rst_ni)
      mem_rsp_valid_i |-> (state_q == StWait));
  a_one_outstanding : assert property (@(posedge clk_i) disable iff (!rst_ni)
      (state_q == StWait) |-> !mem_req_valid_o);
  // Records are 16-byte aligned.
  a_req_aligned : assert property (@(posedge clk_i) disable iff (!rst_ni)
      mem_req_valid_o |-> (mem_req_addr_o[3:0] == 4'd0));
  // The job's kind is one of the three and agrees with a Table 7.4 word's type bit.
  a_job_kind : assert property (@(posedge clk_i) disable iff (!rst_ni)
      (job_valid_i && job_ready_o) |->
        (job_kind_i != 2'd3
         && (job_kind_i == PG_JOB_FG || job_bits_i[1] == (job_kind_i == PG_JOB_IS_RAVG))));
  // Configuration limits; the stack never overflows.
  a_cfg_k : assert property (@(posedge clk_i) disable iff (!rst_ni)
      busy_o |-> (cfg_i.indirect.k <= 8'(K_MAX) && cfg_i.caustic.k <= 8'(K_MAX)));
  a_stack : assert property (@(posedge clk_i) disable iff (!rst_ni)
      push |-> (32'(sp_q) < STACK_DEPTH));
`endif

endmodule : pm_pg_processor
