// extern "C" shim around one Verilated top, compiled once per top by build.rs with
// PMSIM_TOP (class), PMSIM_HEADER, PMSIM_PREFIX (symbol prefix) and PMSIM_HAS_CLK defined.
// Ports travel as flat u32 word buffers laid out by the generated pmsim_ports.h, so one FFI
// call moves a whole cycle.
#include <cstdint>
#include <memory>
#include <verilated.h>
#include <verilated_vcd_c.h>
#include PMSIM_HEADER

#define PMSIM_CAT2(a, b) a##_##b
#define PMSIM_CAT(a, b) PMSIM_CAT2(a, b)
#define PMSIM_FN(name) PMSIM_CAT(PMSIM_PREFIX, name)

#include "pmsim_ports.h"

#if PMSIM_HAS_CLK
// Set around the evaluation of a clock edge: the input combinational region, which only the
// inputs trigger and which the evaluation with the clock low has just run on the same inputs,
// is skipped there. build.rs (skip_edge_ico) patches the generated trigger to read it where this
// is exact; elsewhere it is read by nothing.
thread_local bool PMSIM_CAT(pmsim_skip_ico, PMSIM_PREFIX) = false;
#endif

namespace {
struct Sim {
  std::unique_ptr<VerilatedContext> ctx;
  std::unique_ptr<PMSIM_TOP> top;
  std::unique_ptr<VerilatedVcdC> vcd;
  bool traceable = false;
  uint64_t cycle = 0;
  // The waveform's clock period in its time unit (1 ps, Verilator's default timescale).
  uint64_t period = 10;
};

// Verilator 5.006 reports assertion failures to, and erases scopes from, the calling thread's
// current context, not the model's own: with several models in a process the wrong context
// would see an SVA failure, and freeing a model after a younger context died hangs on a freed
// mutex. Every entry point therefore makes its model's context current first.
inline Sim* enter(void* p) {
  auto* s = static_cast<Sim*>(p);
  Verilated::threadContextp(s->ctx.get());
  return s;
}
}  // namespace

extern "C" {

// A new model. Tracing must be enabled before construction, so a model that may write a VCD
// is created with traceable != 0 (it costs a little speed even while no file is open).
void* PMSIM_FN(new)(int traceable) {
  auto* s = new Sim();
  s->ctx = std::make_unique<VerilatedContext>();
  s->ctx->fatalOnError(false);  // an SVA failure is reported by the harness, not abort()
  s->ctx->randReset(0);
  if (traceable) s->ctx->traceEverOn(true);
  s->traceable = traceable != 0;
  s->top = std::make_unique<PMSIM_TOP>(s->ctx.get(), "TOP");
  return s;
}

void PMSIM_FN(free)(void* p) {
  auto* s = enter(p);
  if (s->vcd) s->vcd->close();
  s->top->final();
  delete s;
}

int PMSIM_FN(in_words)(void) { return PMSIM_IN_WORDS; }
int PMSIM_FN(out_words)(void) { return PMSIM_OUT_WORDS; }

// Open a VCD; dumping starts with the next cycle (all values are written at its first dump).
// period_ps: the clock period the waveform's times follow (even, >= 2; timescale 1 ps).
int PMSIM_FN(vcd_open)(void* p, const char* path, uint64_t period_ps) {
  auto* s = enter(p);
  if (!s->traceable) return -1;
  if (period_ps < 2 || period_ps % 2 != 0) return -3;
  s->period = period_ps;
  if (s->vcd) s->vcd->close();
  s->vcd = std::make_unique<VerilatedVcdC>();
  s->top->trace(s->vcd.get(), 99);
  s->vcd->open(path);
  return s->vcd->isOpen() ? 0 : -2;
}

void PMSIM_FN(vcd_close)(void* p) {
  auto* s = enter(p);
  if (s->vcd) {
    s->vcd->close();
    s->vcd.reset();
  }
}

// Combinational evaluation without a clock edge.
void PMSIM_FN(eval)(void* p, const uint32_t* in, uint32_t* out) {
  auto* s = enter(p);
  pmsim_set_inputs(s->top.get(), in);
  s->top->eval();
  pmsim_get_outputs(s->top.get(), out);
}

#if PMSIM_HAS_CLK
// One cycle: inputs with the clock low, outputs sampled, then the rising edge. VCD times are
// one clock period per cycle (vcd_open's period_ps), the edge at half a period.
void PMSIM_FN(cycle)(void* p, const uint32_t* in, uint32_t* out) {
  auto* s = enter(p);
  auto* m = s->top.get();
  m->clk_i = 0;
  pmsim_set_inputs(m, in);
  m->eval();
  pmsim_get_outputs(m, out);
  if (s->vcd) s->vcd->dump(s->cycle * s->period);
  m->clk_i = 1;
  // Not while tracing: the waveform's change detection is left exactly as Verilator made it.
  PMSIM_CAT(pmsim_skip_ico, PMSIM_PREFIX) = !s->vcd;
  m->eval();
  PMSIM_CAT(pmsim_skip_ico, PMSIM_PREFIX) = false;
  if (s->vcd) s->vcd->dump(s->cycle * s->period + s->period / 2);
  s->cycle++;
}
#endif

// Non-zero once an assertion (SVA) or $error has fired.
int PMSIM_FN(got_error)(void* p) {
  return static_cast<Sim*>(p)->ctx->gotError() ? 1 : 0;
}

}  // extern "C"
