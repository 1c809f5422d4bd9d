//! Safe wrapper around the Verilated tops built by `build.rs` (see `csrc/shim.cpp`).

use pm_model::sim::{PortDir, PortMap};
use std::ffi::{c_char, c_int, c_void, CString};
use std::path::Path;

/// A port of a Verilated top, as its generated header declares it.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct RtlPort {
    pub name: &'static str,
    pub width: usize,
    pub input: bool,
}

/// Port tables generated from the Verilated headers (`SELFTEST_TOP`-style constants).
pub mod ports {
    use super::RtlPort;
    include!(concat!(env!("OUT_DIR"), "/rtl_ports.rs"));
}

/// The Verilator version the RTL was built with.
pub const VERILATOR_VERSION: &str = env!("PMSIM_VERILATOR_VERSION");

type NewFn = unsafe extern "C" fn(c_int) -> *mut c_void;
type FreeFn = unsafe extern "C" fn(*mut c_void);
type IoFn = unsafe extern "C" fn(*mut c_void, *const u32, *mut u32);
type OpenFn = unsafe extern "C" fn(*mut c_void, *const c_char) -> c_int;
type IntFn = unsafe extern "C" fn(*mut c_void) -> c_int;

/// The entry points of one Verilated top.
pub struct TopFns {
    pub name: &'static str,
    pub ports: &'static [RtlPort],
    new: NewFn,
    free: FreeFn,
    eval: IoFn,
    cycle: Option<IoFn>,
    vcd_open: OpenFn,
    vcd_close: FreeFn,
    got_error: IntFn,
}

macro_rules! top_fns {
    ($konst:ident, $name:literal, $ports:ident, $new:ident, $free:ident, $eval:ident,
     $cycle:expr, $open:ident, $close:ident, $err:ident) => {
        extern "C" {
            fn $new(traceable: c_int) -> *mut c_void;
            fn $free(p: *mut c_void);
            fn $eval(p: *mut c_void, inp: *const u32, out: *mut u32);
            fn $open(p: *mut c_void, path: *const c_char) -> c_int;
            fn $close(p: *mut c_void);
            fn $err(p: *mut c_void) -> c_int;
        }
        pub static $konst: TopFns = TopFns {
            name: $name,
            ports: ports::$ports,
            new: $new,
            free: $free,
            eval: $eval,
            cycle: $cycle,
            vcd_open: $open,
            vcd_close: $close,
            got_error: $err,
        };
    };
}

extern "C" {
    fn pm_selftest_top_cycle(p: *mut c_void, inp: *const u32, out: *mut u32);
}

top_fns!(
    SELFTEST_TOP,
    "pm_selftest_top",
    PM_SELFTEST_TOP,
    pm_selftest_top_new,
    pm_selftest_top_free,
    pm_selftest_top_eval,
    Some(pm_selftest_top_cycle),
    pm_selftest_top_vcd_open,
    pm_selftest_top_vcd_close,
    pm_selftest_top_got_error
);

top_fns!(
    FP16_LANES,
    "pm_fp16_lanes",
    PM_FP16_LANES,
    pm_fp16_lanes_new,
    pm_fp16_lanes_free,
    pm_fp16_lanes_eval,
    None,
    pm_fp16_lanes_vcd_open,
    pm_fp16_lanes_vcd_close,
    pm_fp16_lanes_got_error
);

extern "C" {
    fn pm_pg_queues_cycle(p: *mut c_void, inp: *const u32, out: *mut u32);
}

top_fns!(
    PG_QUEUES,
    "pm_pg_queues",
    PM_PG_QUEUES,
    pm_pg_queues_new,
    pm_pg_queues_free,
    pm_pg_queues_eval,
    Some(pm_pg_queues_cycle),
    pm_pg_queues_vcd_open,
    pm_pg_queues_vcd_close,
    pm_pg_queues_got_error
);

extern "C" {
    fn pm_pg_cache_cycle(p: *mut c_void, inp: *const u32, out: *mut u32);
}

top_fns!(
    PG_CACHE,
    "pm_pg_cache",
    PM_PG_CACHE,
    pm_pg_cache_new,
    pm_pg_cache_free,
    pm_pg_cache_eval,
    Some(pm_pg_cache_cycle),
    pm_pg_cache_vcd_open,
    pm_pg_cache_vcd_close,
    pm_pg_cache_got_error
);

extern "C" {
    fn pm_photon_gatherer_cycle(p: *mut c_void, inp: *const u32, out: *mut u32);
}

top_fns!(
    PHOTON_GATHERER,
    "pm_photon_gatherer",
    PM_PHOTON_GATHERER,
    pm_photon_gatherer_new,
    pm_photon_gatherer_free,
    pm_photon_gatherer_eval,
    Some(pm_photon_gatherer_cycle),
    pm_photon_gatherer_vcd_open,
    pm_photon_gatherer_vcd_close,
    pm_photon_gatherer_got_error
);

extern "C" {
    fn pm_pg_processor_cycle(p: *mut c_void, inp: *const u32, out: *mut u32);
}

top_fns!(
    PG_PROCESSOR,
    "pm_pg_processor",
    PM_PG_PROCESSOR,
    pm_pg_processor_new,
    pm_pg_processor_free,
    pm_pg_processor_eval,
    Some(pm_pg_processor_cycle),
    pm_pg_processor_vcd_open,
    pm_pg_processor_vcd_close,
    pm_pg_processor_got_error
);

top_fns!(
    FP16_POW2,
    "pm_fp16_pow2",
    PM_FP16_POW2,
    pm_fp16_pow2_new,
    pm_fp16_pow2_free,
    pm_fp16_pow2_eval,
    None,
    pm_fp16_pow2_vcd_open,
    pm_fp16_pow2_vcd_close,
    pm_fp16_pow2_got_error
);

extern "C" {
    fn pm_ctrl_fg_dir_cycle(p: *mut c_void, inp: *const u32, out: *mut u32);
}

top_fns!(
    CTRL_FG_DIR,
    "pm_ctrl_fg_dir",
    PM_CTRL_FG_DIR,
    pm_ctrl_fg_dir_new,
    pm_ctrl_fg_dir_free,
    pm_ctrl_fg_dir_eval,
    Some(pm_ctrl_fg_dir_cycle),
    pm_ctrl_fg_dir_vcd_open,
    pm_ctrl_fg_dir_vcd_close,
    pm_ctrl_fg_dir_got_error
);

extern "C" {
    fn pm_ctrl_is_table_cycle(p: *mut c_void, inp: *const u32, out: *mut u32);
}

top_fns!(
    CTRL_IS_TABLE,
    "pm_ctrl_is_table",
    PM_CTRL_IS_TABLE,
    pm_ctrl_is_table_new,
    pm_ctrl_is_table_free,
    pm_ctrl_is_table_eval,
    Some(pm_ctrl_is_table_cycle),
    pm_ctrl_is_table_vcd_open,
    pm_ctrl_is_table_vcd_close,
    pm_ctrl_is_table_got_error
);

extern "C" {
    fn pm_ctrl_irr_cache_cycle(p: *mut c_void, inp: *const u32, out: *mut u32);
}

top_fns!(
    CTRL_IRR_CACHE,
    "pm_ctrl_irr_cache",
    PM_CTRL_IRR_CACHE,
    pm_ctrl_irr_cache_new,
    pm_ctrl_irr_cache_free,
    pm_ctrl_irr_cache_eval,
    Some(pm_ctrl_irr_cache_cycle),
    pm_ctrl_irr_cache_vcd_open,
    pm_ctrl_irr_cache_vcd_close,
    pm_ctrl_irr_cache_got_error
);

extern "C" {
    fn pm_photon_gatherer_double_cycle(p: *mut c_void, inp: *const u32, out: *mut u32);
}

top_fns!(
    PHOTON_GATHERER_DOUBLE,
    "pm_photon_gatherer_double",
    PM_PHOTON_GATHERER_DOUBLE,
    pm_photon_gatherer_double_new,
    pm_photon_gatherer_double_free,
    pm_photon_gatherer_double_eval,
    Some(pm_photon_gatherer_double_cycle),
    pm_photon_gatherer_double_vcd_open,
    pm_photon_gatherer_double_vcd_close,
    pm_photon_gatherer_double_got_error
);

extern "C" {
    fn pm_fifo_cycle(p: *mut c_void, inp: *const u32, out: *mut u32);
}

top_fns!(
    PM_FIFO,
    "pm_fifo",
    PM_FIFO,
    pm_fifo_new,
    pm_fifo_free,
    pm_fifo_eval,
    Some(pm_fifo_cycle),
    pm_fifo_vcd_open,
    pm_fifo_vcd_close,
    pm_fifo_got_error
);

extern "C" {
    fn pm_rr_arbiter_cycle(p: *mut c_void, inp: *const u32, out: *mut u32);
}

top_fns!(
    PM_RR_ARBITER,
    "pm_rr_arbiter",
    PM_RR_ARBITER,
    pm_rr_arbiter_new,
    pm_rr_arbiter_free,
    pm_rr_arbiter_eval,
    Some(pm_rr_arbiter_cycle),
    pm_rr_arbiter_vcd_open,
    pm_rr_arbiter_vcd_close,
    pm_rr_arbiter_got_error
);

top_fns!(
    PM_FP16_ADD,
    "pm_fp16_add",
    PM_FP16_ADD,
    pm_fp16_add_new,
    pm_fp16_add_free,
    pm_fp16_add_eval,
    None,
    pm_fp16_add_vcd_open,
    pm_fp16_add_vcd_close,
    pm_fp16_add_got_error
);

top_fns!(
    PM_FP16_MUL,
    "pm_fp16_mul",
    PM_FP16_MUL,
    pm_fp16_mul_new,
    pm_fp16_mul_free,
    pm_fp16_mul_eval,
    None,
    pm_fp16_mul_vcd_open,
    pm_fp16_mul_vcd_close,
    pm_fp16_mul_got_error
);

extern "C" {
    fn pm_packet_loopback_cycle(p: *mut c_void, inp: *const u32, out: *mut u32);
}

top_fns!(
    PM_PACKET_LOOPBACK,
    "pm_packet_loopback",
    PM_PACKET_LOOPBACK,
    pm_packet_loopback_new,
    pm_packet_loopback_free,
    pm_packet_loopback_eval,
    Some(pm_packet_loopback_cycle),
    pm_packet_loopback_vcd_open,
    pm_packet_loopback_vcd_close,
    pm_packet_loopback_got_error
);

extern "C" {
    fn pm_sram_1r1w_cycle(p: *mut c_void, inp: *const u32, out: *mut u32);
}

top_fns!(
    PM_SRAM_1R1W,
    "pm_sram_1r1w",
    PM_SRAM_1R1W,
    pm_sram_1r1w_new,
    pm_sram_1r1w_free,
    pm_sram_1r1w_eval,
    Some(pm_sram_1r1w_cycle),
    pm_sram_1r1w_vcd_open,
    pm_sram_1r1w_vcd_close,
    pm_sram_1r1w_got_error
);

extern "C" {
    fn pm_sram_1rw_cycle(p: *mut c_void, inp: *const u32, out: *mut u32);
}

top_fns!(
    PM_SRAM_1RW,
    "pm_sram_1rw",
    PM_SRAM_1RW,
    pm_sram_1rw_new,
    pm_sram_1rw_free,
    pm_sram_1rw_eval,
    Some(pm_sram_1rw_cycle),
    pm_sram_1rw_vcd_open,
    pm_sram_1rw_vcd_close,
    pm_sram_1rw_got_error
);

/// Errors from driving the RTL.
#[derive(Debug, thiserror::Error)]
pub enum RtlError {
    #[error("the port lists of the model and the RTL `{top}` differ: {detail}")]
    Ports { top: &'static str, detail: String },
    #[error("cannot open VCD file {path}: {reason}")]
    Vcd { path: String, reason: String },
}

/// One instance of a Verilated top. Not `Send`: a Verilated model stays on its thread.
pub struct Rtl {
    fns: &'static TopFns,
    h: *mut c_void,
    in_words: usize,
    out_words: usize,
}

impl Rtl {
    /// A new instance; `traceable` must be set for [`Rtl::vcd_open`] to work.
    pub fn new(fns: &'static TopFns, traceable: bool) -> Self {
        // SAFETY: the shim allocates and owns the model; the handle lives until Drop.
        let h = unsafe { (fns.new)(traceable as c_int) };
        let words = |input: bool| {
            fns.ports
                .iter()
                .filter(|p| p.input == input && p.name != "clk_i")
                .map(|p| p.width.div_ceil(32))
                .sum()
        };
        Rtl {
            fns,
            h,
            in_words: words(true),
            out_words: words(false),
        }
    }

    pub fn name(&self) -> &'static str {
        self.fns.name
    }

    /// Check that `model` declares the same ports as the RTL (names, widths, directions, the
    /// clock excepted) and lays them out at the same buffer offsets as the shim (header order).
    pub fn check_ports(fns: &'static TopFns, model: &PortMap) -> Result<(), RtlError> {
        let mut diffs = Vec::new();
        let (mut wi, mut wo) = (0usize, 0usize);
        for r in fns.ports.iter().filter(|p| p.name != "clk_i") {
            let cur = if r.input { &mut wi } else { &mut wo };
            let off = *cur;
            *cur += r.width.div_ceil(32);
            let dir = if r.input { "input" } else { "output" };
            match model.index(r.name) {
                None => diffs.push(format!(
                    "RTL {dir} {} [{}] is not in the model",
                    r.name, r.width
                )),
                Some(i) => {
                    let p = &model.ports()[i];
                    if p.width != r.width || (p.dir == PortDir::In) != r.input {
                        diffs.push(format!(
                            "{}: RTL {dir} [{}], model {:?} [{}]",
                            r.name, r.width, p.dir, p.width
                        ));
                    } else if model.range(i).start != off {
                        diffs.push(format!(
                            "{}: RTL buffer offset {off}, model {}",
                            r.name,
                            model.range(i).start
                        ));
                    }
                }
            }
        }
        for p in model.ports() {
            if !fns.ports.iter().any(|r| r.name == p.name) {
                diffs.push(format!(
                    "model port {} [{}] is not in the RTL",
                    p.name, p.width
                ));
            }
        }
        if diffs.is_empty() {
            Ok(())
        } else {
            Err(RtlError::Ports {
                top: fns.name,
                detail: diffs.join("; "),
            })
        }
    }

    pub fn in_words(&self) -> usize {
        self.in_words
    }
    pub fn out_words(&self) -> usize {
        self.out_words
    }

    /// Evaluate combinationally (no clock edge).
    #[inline]
    pub fn eval(&mut self, inp: &[u32], out: &mut [u32]) {
        assert!(inp.len() >= self.in_words && out.len() >= self.out_words);
        // SAFETY: the buffers hold at least the words the generated copy code touches.
        unsafe { (self.fns.eval)(self.h, inp.as_ptr(), out.as_mut_ptr()) }
    }

    /// One clock cycle: inputs with the clock low, outputs sampled, then the rising edge (an
    /// evaluation for a top without a clock).
    #[inline]
    pub fn cycle(&mut self, inp: &[u32], out: &mut [u32]) {
        assert!(inp.len() >= self.in_words && out.len() >= self.out_words);
        // A combinational top (no clock): one cycle is one evaluation.
        let f = self.fns.cycle.unwrap_or(self.fns.eval);
        // SAFETY: as in `eval`.
        unsafe { f(self.h, inp.as_ptr(), out.as_mut_ptr()) }
    }

    /// Start writing a VCD of every following cycle.
    pub fn vcd_open(&mut self, path: &Path) -> Result<(), RtlError> {
        let err = |reason: &str| RtlError::Vcd {
            path: path.display().to_string(),
            reason: reason.to_string(),
        };
        let c = CString::new(path.to_string_lossy().as_bytes()).map_err(|_| err("NUL in path"))?;
        // SAFETY: `c` outlives the call; the shim copies the name.
        match unsafe { (self.fns.vcd_open)(self.h, c.as_ptr()) } {
            0 => Ok(()),
            -1 => Err(err("the model was not created traceable")),
            _ => Err(err("Verilator could not open the file")),
        }
    }

    /// Close the VCD, if one is open.
    pub fn vcd_close(&mut self) {
        // SAFETY: valid handle.
        unsafe { (self.fns.vcd_close)(self.h) }
    }

    /// An SVA assertion or `$error` has fired.
    pub fn got_error(&self) -> bool {
        // SAFETY: valid handle.
        unsafe { (self.fns.got_error)(self.h) != 0 }
    }
}

impl Drop for Rtl {
    fn drop(&mut self) {
        // SAFETY: the handle came from `new` and is freed once.
        unsafe { (self.fns.free)(self.h) }
    }
}
