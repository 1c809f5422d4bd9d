//! The crate's one error type, [`Error`]: what the testbench itself refuses (a path it cannot
//! use, a flag that would do no work, a recording whose results the functional gatherer does
//! not reproduce), plus the model's errors, transparent. Every message names the path, flag or
//! file and line; the cause (an I/O error) stays in the source chain, which the CLI prints
//! (`pmsim: error: {:#}`). Not a seed concept; partners: `cosim/`, `harness/`, `src/cli/`.

use std::path::PathBuf;

/// Any error of `pm-testbench`.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// A file or folder that cannot be created, written or read.
    #[error("{action} {}", path.display())]
    Path {
        /// What was being done: "creating", "writing", "reading".
        action: &'static str,
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    /// A command-line flag refused: it would do no work, is ignored, or is out of range.
    #[error("{flag}: {msg}")]
    Flag { flag: &'static str, msg: String },
    /// A recording whose contents the co-simulation's oracle does not reproduce.
    #[error("{}: {msg}", path.display())]
    Recording { path: PathBuf, msg: String },
    /// A run whose outputs its untimed reference model does not accept.
    #[error("cycle {cycle}: {msg}")]
    Reference { cycle: u64, msg: String },
    /// A stimulus whose work did not get through in the cycles it was given.
    #[error("{what} did not get through in {cycles} cycles")]
    Stuck { what: &'static str, cycles: u64 },
    /// A waveform file that cannot be read or rewritten (`--fst`).
    #[error("{}: {msg}", path.display())]
    Wave { path: PathBuf, msg: String },
    /// An RTL source whose declarations the testbench reads and cannot (`pmsim enums`).
    #[error("{}: {msg}", path.display())]
    Rtl { path: PathBuf, msg: String },
    /// A model error (a recording, scene, image, packet ...), with its own message.
    #[error(transparent)]
    Model(#[from] pm_model::Error),
}

impl Error {
    /// The [`Error::Path`] of an I/O error on `path`.
    pub fn path(
        action: &'static str,
        path: impl Into<PathBuf>,
    ) -> impl FnOnce(std::io::Error) -> Error {
        let path = path.into();
        move |source| Error::Path {
            action,
            path,
            source,
        }
    }

    /// A refused flag.
    pub fn flag(flag: &'static str, msg: impl Into<String>) -> Error {
        Error::Flag {
            flag,
            msg: msg.into(),
        }
    }
}

impl From<pm_model::render::streams::StreamsError> for Error {
    fn from(e: pm_model::render::streams::StreamsError) -> Self {
        Error::Model(e.into())
    }
}

/// Check at the start of a run that files can be written into `dir` (the `what` folder, for
/// the message): create it and a probe file in it, so that a failure to write is found before
/// the work rather than after it.
pub fn writable_dir(dir: &std::path::Path, what: &'static str) -> Result<()> {
    std::fs::create_dir_all(dir).map_err(Error::path(what, dir))?;
    let probe = dir.join(format!(".pmsim-probe-{}", std::process::id()));
    std::fs::File::create(&probe).map_err(Error::path(what, dir))?;
    std::fs::remove_file(&probe).map_err(Error::path("removing", &probe))?;
    Ok(())
}

/// `Result` with [`Error`] as the default error.
pub type Result<T, E = Error> = std::result::Result<T, E>;

#[cfg(test)]
mod tests {
    use super::*;
    use std::error::Error as _;

    #[test]
    fn a_path_error_names_the_path_and_keeps_the_cause() {
        let io = std::io::Error::new(std::io::ErrorKind::NotFound, "gone");
        let e = Error::path("creating", "out/vcd/rtl.vcd")(io);
        assert_eq!(e.to_string(), "creating out/vcd/rtl.vcd");
        assert_eq!(e.source().map(|s| s.to_string()).as_deref(), Some("gone"));
        assert_eq!(
            format!("{:#}", anyhow::Error::from(e)),
            "creating out/vcd/rtl.vcd: gone"
        );
    }
}
