//! The controller's internal storage (section 7.3.3.2): the chapter's formula
//! `2P(27 + S_B) + 9 P L_IC + 10 P R_FG N_FG + 2P` evaluated with the instantiated parameters
//! and measured `L_IC` and `R_FG`, beside what this model's controller actually holds (its
//! frame buffer is an exact fixed-point accumulator and its stored ray is smaller; see
//! docs/controller.md, "Storage").

use crate::params::S_B;
use serde::Serialize;

/// Bytes of one exact frame-buffer or irradiance accumulator: 3 channels x 64 bits.
pub const EXACT_ACC_BYTES: f64 = 24.0;
/// Bytes of one stored final-gather ray in this model: the direction (2 x 16 bits) and the
/// cell probability (16 bits).
pub const MODEL_RAY_BYTES: f64 = 6.0;

/// Storage figures of one configuration, bytes.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize)]
pub struct ControllerStorage {
    pub p: u32,
    pub s_b: u32,
    pub l_ic: f64,
    pub r_fg: f64,
    pub n_fg: u32,
    /// `2P(27 + S_B)`: two tiles' central tables with their fp16 frame buffers.
    pub central_tables: f64,
    /// `9 P L_IC`: the linked lists.
    pub links: f64,
    /// `10 P R_FG N_FG`: final-gather rays stored for reordering.
    pub fg_rays: f64,
    /// `2P`: the irradiance cache's R_avg per pixel.
    pub ravg: f64,
    /// The chapter's total.
    pub chapter_total: f64,
    /// This model's total: `2P(21 + S_B + 24) + 9 P L_IC + 6 P R_FG N_FG + 2P + 24 P R_FG`
    /// (exact accumulators for the frame buffer and for each record's irradiance).
    pub model_total: f64,
}

impl ControllerStorage {
    pub fn new(p: u32, l_ic: f64, r_fg: f64, n_fg: u32) -> ControllerStorage {
        let pf = f64::from(p);
        let sb = S_B as f64;
        let central_tables = 2.0 * pf * (27.0 + sb);
        let links = 9.0 * pf * l_ic;
        let fg_rays = 10.0 * pf * r_fg * f64::from(n_fg);
        let ravg = 2.0 * pf;
        let model_total = 2.0 * pf * (21.0 + sb + EXACT_ACC_BYTES)
            + links
            + MODEL_RAY_BYTES * pf * r_fg * f64::from(n_fg)
            + ravg
            + EXACT_ACC_BYTES * pf * r_fg;
        ControllerStorage {
            p,
            s_b: S_B as u32,
            l_ic,
            r_fg,
            n_fg,
            central_tables,
            links,
            fg_rays,
            ravg,
            chapter_total: central_tables + links + fg_rays + ravg,
            model_total,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The chapter's own figures: about 9 KB of links and 33 KB of rays at its parameters
    /// (P = 256, L_IC = 4, R_FG N_FG = 12.9 from "33 KB").
    #[test]
    fn chapter_figures() {
        let s = ControllerStorage::new(256, 4.0, 0.2, 64);
        assert_eq!(s.links, 9216.0);
        assert!((s.fg_rays - 32768.0).abs() < 1.0);
        assert_eq!(s.central_tables, 2.0 * 256.0 * 37.0);
        assert_eq!(
            s.chapter_total,
            s.central_tables + s.links + s.fg_rays + 512.0
        );
    }
}
