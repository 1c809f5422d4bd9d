// The controller's request issue (seed section 7.3.3, step 2 of docs/controller.md's tile
// flow): per pixel with a diffuse hit, the caustic request (Table 7.4 type 0) when the scene
// has a caustic map and then the importance-sampling/Ravg request (Table 7.4 type 1) when
// irradiance caching or importance sampling is on, onto the pg_req bus with valid/ready
// backpressure from the photon gatherer. Bit-exact to the golden tile loop's requests
// (model/src/render/link.rs, Link::caustic and Link::is_ravg, from the central table's
// Table 7.2 packet); cycle model model/src/hw/ctrl_req_issue.rs; stimulus
// testbench/src/stim/ctrl_req_issue.rs; test testbench/tests/ctrl_req_issue.rs.
//
// The requests copy the pixel's codes, with the two rules the golden model's decode/encode
// round trip implies: a w_acc channel of +inf goes out as 65504 (the saturating encoder), and
// an omega_o on the pole (theta code 0) goes out with phi 0 (the encoder's z-axis rule).
//
// Timing contract:
// - A pixel (px_valid_i && px_ready_o) is held in one register; its requests leave on
//   req_valid_o / req_o, caustic first, each held until req_ready_i. A pixel without a hit
//   (or with both requests switched off) is taken and gives nothing.
// - px_ready_o = idle, or the last pending request leaving this cycle (req_ready_i): one
//   request per cycle at full rate. px_ready_o depends combinationally on req_ready_i.
`include "pm_assert.svh"

module pm_ctrl_req_issue
  import pm_pkg::*;
(
  input  logic           clk_i,
  input  logic           rst_ni,
  input  logic           cfg_caustic_i,
  input  logic           cfg_is_i,
  input  logic           px_valid_i,
  output logic           px_ready_o,
  input  rc_eye_result_t px_i,
  output logic           req_valid_o,
  input  logic           req_ready_i,
  output pg_req_bus_t    req_o
);

  // What the requests need of the pixel.
  typedef struct packed {
    logic     tag;
    pix_ofs_t ofs;
    pos3_t    x;
    dir2_t    n;
    dir2_t    omega_o;
    rgb16_t   w_acc;
    brdf_t    f_p;
  } held_t;

  held_t held_q, held_d;
  logic  caus_q, caus_d, is_q, is_d;
  logic  busy, last, px_fire, req_fire;
  ctrl_pg_caustic_t caus_pkt;
  ctrl_pg_is_ravg_t is_pkt;

  // The saturating encoder's image of a non-negative binary16: +inf becomes 65504.
  function automatic fp16_t sat16(input fp16_t v);
    return (v == 16'h7c00) ? 16'h7bff : v;
  endfunction

  assign busy       = caus_q || is_q;
  assign last       = caus_q ^ is_q;
  assign req_fire   = req_valid_o && req_ready_i;
  assign px_ready_o = !busy || (req_ready_i && last);
  assign px_fire    = px_valid_i && px_ready_o;

  always_comb begin
    caus_pkt         = '0;
    caus_pkt.tag     = held_q.tag;
    caus_pkt.ptype   = PG_REQ_CAUSTIC;
    caus_pkt.xo_yo   = held_q.ofs;
    caus_pkt.x       = held_q.x;
    caus_pkt.omega_o = held_q.omega_o;
    if (held_q.omega_o.theta == '0) begin
      caus_pkt.omega_o.phi = '0;
    end
    caus_pkt.w_acc.r = sat16(held_q.w_acc.r);
    caus_pkt.w_acc.g = sat16(held_q.w_acc.g);
    caus_pkt.w_acc.b = sat16(held_q.w_acc.b);
    caus_pkt.f_p     = held_q.f_p;
    is_pkt           = '0;
    is_pkt.tag       = held_q.tag;
    is_pkt.ptype     = PG_REQ_IS_RAVG;
    is_pkt.xo_yo     = held_q.ofs;
    is_pkt.x         = held_q.x;
    is_pkt.n         = held_q.n;
  end

  assign req_valid_o = busy;
  assign req_o       = caus_q ? pg_req_bus_t'(caus_pkt) : pg_req_bus_t'(is_pkt);

  always_comb begin
    held_d = held_q;
    caus_d = caus_q;
    is_d   = is_q;
    if (req_fire) begin
      if (caus_q) begin
        caus_d = 1'b0;
      end else begin
        is_d = 1'b0;
      end
    end
    if (px_fire) begin
      held_d.tag     = px_i.tag;
      held_d.ofs     = px_i.xo_yo;
      held_d.x       = px_i.x;
      held_d.n       = px_i.n;
      held_d.omega_o = px_i.omega_o;
      held_d.w_acc   = px_i.w_acc;
      held_d.f_p     = px_i.f_p;
      caus_d         = cfg_caustic_i && px_i.flags.hit;
      is_d           = cfg_is_i && px_i.flags.hit;
    end
  end

  always_ff @(posedge clk_i or negedge rst_ni) begin
    if (!rst_ni) begin
      held_q <= '0;
      caus_q <= 1'b0;
      is_q   <= 1'b0;
    end else begin
      held_q <= held_d;
      caus_q <= caus_d;
      is_q   <= is_d;
    end
  end

  `ASSUME(m_px_stable, px_valid_i && !px_ready_o |=> px_valid_i && $stable(px_i))
  `ASSERT(a_req_stable, req_valid_o && !req_ready_i |=> req_valid_o && $stable(req_o))
  // A pixel is taken only when its predecessor's requests are out.
  `ASSERT(a_no_overwrite, px_fire |-> !busy || (req_fire && last))
  `ASSERT_KNOWN(a_known_req_valid, req_valid_o)

endmodule : pm_ctrl_req_issue
