//! `pmsim enums`: the RTL's enum types (FSM states, job and packet kinds) with their literals
//! and the signals that hold them, and GTKWave translate filter files that show those signals'
//! values by name in the waveforms of both sides (docs/waves.md). Reads `rtl/` through
//! `pm_testbench::enums`; needs no Verilator.

use anyhow::Result;
use pm_testbench::enums::EnumType;
use pm_testbench::error::Error;
use pm_testbench::gtkw;
use std::path::{Path, PathBuf};
use std::process::ExitCode;

/// List the enum types of the RTL (FSM states and kinds: literals, values, the signals declared
/// with them); with `--filters DIR`, write one GTKWave *Translate Filter File* per type,
/// `DIR/<scope>.<type>.txt` (values in GTKWave's Hex format), so that a state register such as
/// `pm_controller.phase_q` reads `PhSend` instead of `6` in the RTL's and the model's waves.
#[derive(clap::Args)]
pub struct Args {
    /// The RTL folder to read (default: this checkout's `rtl/`).
    #[arg(long, value_name = "DIR")]
    pub rtl: Option<PathBuf>,
    /// Write the filter files into this folder (created if missing).
    #[arg(long, value_name = "DIR")]
    pub filters: Option<PathBuf>,
    /// With `--filters`: for each of these wave files (either side's VCD or FST of a
    /// `pmsim cosim ... --vcd/--fst` run), write a GTKWave save file beside it (`rtl.vcd` ->
    /// `rtl.gtkw`) that shows the ports and every state register, each through its filter;
    /// open it with `gtkwave -a rtl.gtkw`.
    #[arg(long, value_name = "WAVE", num_args = 1.., requires = "filters")]
    pub save_file: Vec<PathBuf>,
}

pub use pm_testbench::enums::default_rtl;

pub fn run(a: &Args) -> Result<ExitCode> {
    let dir = a.rtl.clone().unwrap_or_else(default_rtl);
    let sources = pm_testbench::enums::sources(&dir)?;
    let enums = pm_testbench::enums::read(&sources)?;
    match &a.filters {
        None => print!("{}", listing(&enums)),
        Some(out) => {
            for f in write_filters(&enums, out)? {
                println!("{}", f.display());
            }
            let inst = gtkw::instances(&sources);
            // The save file names the filters by absolute path: GTKWave resolves relative
            // ones against its own working directory.
            let abs = std::path::absolute(out).map_err(io("resolving", out))?;
            for wave in &a.save_file {
                let traces = gtkw::traces(wave, &enums, &inst, &abs)?;
                let path = wave.with_extension("gtkw");
                let wave_abs = std::path::absolute(wave).map_err(io("resolving", wave))?;
                std::fs::write(&path, gtkw::save_file(&wave_abs, &traces))
                    .map_err(io("writing", &path))?;
                let named = traces.iter().filter(|t| t.filter.is_some()).count();
                println!(
                    "{}: {} traces, {named} of them state registers by name",
                    path.display(),
                    traces.len()
                );
            }
        }
    }
    Ok(ExitCode::SUCCESS)
}

/// One block per type: `scope::type (W bits): A=0 B=1 ...` and the signals holding it.
fn listing(enums: &[EnumType]) -> String {
    let mut s = String::new();
    for e in enums {
        let lits: Vec<String> = e
            .literals
            .iter()
            .map(|l| format!("{}={}", l.name, l.value))
            .collect();
        let bits = if e.width == 1 { "bit" } else { "bits" };
        s += &format!(
            "{}::{} ({} {bits}): {}\n",
            e.scope,
            e.name,
            e.width,
            lits.join(" ")
        );
        if !e.signals.is_empty() {
            s += &format!("  signals: {}\n", e.signals.join(" "));
        }
    }
    s
}

/// An I/O error on `path` as the crate's error.
fn io(action: &'static str, path: &Path) -> impl FnOnce(std::io::Error) -> Error {
    let path = path.to_path_buf();
    move |source| Error::Path {
        action,
        path,
        source,
    }
}

/// The filter files of every type into `out`; returns their paths.
fn write_filters(enums: &[EnumType], out: &Path) -> Result<Vec<PathBuf>> {
    std::fs::create_dir_all(out).map_err(io("creating", out))?;
    let mut files = Vec::with_capacity(enums.len());
    for e in enums {
        let p = out.join(format!("{}.{}.txt", e.scope, e.name));
        std::fs::write(&p, e.gtkwave_filter()).map_err(io("writing", &p))?;
        files.push(p);
    }
    Ok(files)
}

#[cfg(test)]
mod tests {
    use super::*;
    use pm_model::hw::controller::Controller;
    use pm_model::hw::pg_processor::PgProcessor;
    use pm_model::params::Params;
    use pm_model::sim::{CycleModel, TraceSignal};
    use pm_testbench::enums::read_dir;

    /// The enum-typed signals of `module` that its model traces under the same name: each
    /// must have the type's width, so that the filter fits both sides' waves.
    fn traced_enums(enums: &[EnumType], module: &str, traced: &[TraceSignal]) -> Vec<String> {
        let mut hits = Vec::new();
        for t in traced {
            for e in enums {
                if e.signals.contains(&format!("{module}.{}", t.path)) {
                    assert_eq!(
                        t.width, e.width as usize,
                        "{module}.{} is traced {} bits wide, its type {} is {}",
                        t.path, t.width, e.name, e.width
                    );
                    hits.push(format!("{}:{}", t.path, e.name));
                }
            }
        }
        hits
    }

    #[test]
    fn the_rtl_s_state_types_match_the_models_waves() {
        let enums = read_dir(&default_rtl()).unwrap();
        let phase = enums
            .iter()
            .find(|e| e.scope == "pm_controller" && e.name == "phase_e")
            .expect("pm_controller's phase_e");
        assert_eq!(phase.width, 4);
        assert_eq!(
            (phase.literals[0].name.as_str(), phase.literals[0].value),
            ("PhWait", 0)
        );
        assert!(phase.literals.iter().any(|l| l.name == "PhSend"));
        assert!(phase.signals.contains(&"pm_controller.phase_q".to_string()));
        let c = Controller::new().trace_signals();
        assert_eq!(
            traced_enums(&enums, "pm_controller", &c),
            ["phase_q:phase_e"]
        );
        let p = PgProcessor::new(&Params::HARDWARE).trace_signals();
        assert!(!traced_enums(&enums, "pm_pg_processor", &p).is_empty());
    }

    /// The RTL literal `St<Name>` at value `v` for each model state (`Name`, `v`), and as many.
    fn same_states(enums: &[EnumType], scope: &str, model: &[(String, u64)]) {
        let e = enums
            .iter()
            .find(|e| e.scope == scope && e.name == "state_e")
            .unwrap_or_else(|| panic!("{scope}::state_e"));
        let rtl: Vec<(String, u64)> = e
            .literals
            .iter()
            .map(|l| (l.name.clone(), l.value))
            .collect();
        let model: Vec<(String, u64)> = model.iter().map(|(n, v)| (format!("St{n}"), *v)).collect();
        assert_eq!(rtl, model, "{scope}");
    }

    /// The controller's model traces its sub-blocks' states under the RTL's instance names
    /// (`u_fg_dir.state_q`, ...), so the RTL's filters must read the model's values: each
    /// model `State` is its RTL literal, in the same encoding.
    #[test]
    fn the_controller_s_sub_block_states_encode_as_the_rtl_s() {
        use pm_model::hw::{ctrl_fg_dir as f, ctrl_irr_cache as i, ctrl_is_table as t};
        let enums = read_dir(&default_rtl()).unwrap();
        let d = |v: &dyn std::fmt::Debug, n: u64| (format!("{v:?}"), n);
        use f::State as F;
        let fg = [
            F::Idle,
            F::Sqrt,
            F::Frame,
            F::Phi,
            F::Mag,
            F::Theta,
            F::Done,
        ];
        same_states(&enums, "pm_ctrl_fg_dir", &fg.map(|s| d(&s, s as u64)));
        use i::State as I;
        let ic = [
            I::Idle,
            I::Sum,
            I::Drain,
            I::Div,
            I::LinkEv,
            I::Link,
            I::End,
        ];
        same_states(&enums, "pm_ctrl_irr_cache", &ic.map(|s| d(&s, s as u64)));
        use t::State as T;
        let is = [
            T::Empty,
            T::Max,
            T::Sum,
            T::Weights,
            T::Ready,
            T::Pick,
            T::Div,
            T::Out,
        ];
        same_states(&enums, "pm_ctrl_is_table", &is.map(|s| d(&s, s as u64)));
        let c = Controller::new().trace_signals();
        for sub in ["u_fg_dir", "u_is_table", "u_irr_cache"] {
            let path = format!("{sub}.state_q");
            let t = c.iter().find(|t| t.path == path).expect(&path);
            assert_eq!(t.width, 3, "{path}");
        }
    }

    #[test]
    fn filters_are_written_one_per_type() {
        let enums = read_dir(&default_rtl()).unwrap();
        let dir = std::env::temp_dir().join(format!("pm-enums-{}", std::process::id()));
        let files = write_filters(&enums, &dir).unwrap();
        assert_eq!(files.len(), enums.len());
        let f = std::fs::read_to_string(dir.join("pm_controller.phase_e.txt")).unwrap();
        assert!(f.lines().any(|l| l == "0 PhWait"), "{f}");
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn a_folder_without_rtl_is_named() {
        let e = read_dir(Path::new(env!("CARGO_MANIFEST_DIR")).join("src").as_path())
            .unwrap_err()
            .to_string();
        assert!(e.contains("no .sv file here"), "{e}");
    }
}
