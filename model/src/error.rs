//! The crate's one error type, [`Error`]: every module's detailed error is a variant, with a
//! `#[from]` conversion, so a caller (the `pmsim` CLI, a test, a study) can use `?` from any
//! of them into one type. Each variant is transparent: its message and its source chain are the
//! module error's own, so an error still names the file, line, key path or field it names in
//! its module. Not a seed concept; partners: every module with an error type (listed below).

use crate::bandwidth::BandwidthError;
use crate::catalog::CatalogError;
use crate::gatherer::cache::CacheError;
use crate::gatherer::config::ConfigError;
use crate::gatherer::datapath::DatapathError;
use crate::gatherer::memory::DramError;
use crate::hw::pg_queues::QueuesLayoutError;
use crate::image_io::ImageError;
use crate::num::FormatError;
use crate::packet::PacketError;
use crate::params::ParamsError;
use crate::photon_map::trace::TraceError;
use crate::photon_map::PhotonError;
use crate::render::driver::DriverError;
use crate::render::streams::StreamsError;
use crate::render::RenderError;
use crate::scene::{OverrideError, SceneError};
use crate::svgen::SvgenError;

/// Any error of `pm-model`.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// A value outside a packet number format (`num`).
    #[error(transparent)]
    Format(#[from] FormatError),
    /// A packet that does not encode or decode (`packet`).
    #[error(transparent)]
    Packet(#[from] PacketError),
    /// A word the packet catalogue refuses (`catalog`).
    #[error(transparent)]
    Catalog(#[from] CatalogError),
    /// Architecture parameters no layout can be built for (`params`).
    #[error(transparent)]
    Params(#[from] ParamsError),
    /// A scene file that does not load (`scene`).
    #[error(transparent)]
    Scene(#[from] SceneError),
    /// A `[run]` override that is not `KEY=VALUE` (`scene`).
    #[error(transparent)]
    Override(#[from] OverrideError),
    /// Image I/O and metrics (`image_io`).
    #[error(transparent)]
    Image(#[from] ImageError),
    /// A photon map or its memory image (`photon_map`).
    #[error(transparent)]
    Photon(#[from] PhotonError),
    /// Photon tracing (`photon_map::trace`).
    #[error(transparent)]
    Trace(#[from] TraceError),
    /// The gatherer's fixed-point datapath (`gatherer::datapath`).
    #[error(transparent)]
    Datapath(#[from] DatapathError),
    /// The functional cache model (`gatherer::cache`).
    #[error(transparent)]
    Cache(#[from] CacheError),
    /// A photon-map DRAM configuration (`gatherer::memory`).
    #[error(transparent)]
    Dram(#[from] DramError),
    /// A photon-processor configuration (`gatherer::config`).
    #[error(transparent)]
    Config(#[from] ConfigError),
    /// The bandwidth study (`bandwidth`).
    #[error(transparent)]
    Bandwidth(#[from] BandwidthError),
    /// The tile loop of a render (`render`).
    #[error(transparent)]
    Render(#[from] RenderError),
    /// A whole render (`render::driver`).
    #[error(transparent)]
    Driver(#[from] DriverError),
    /// A recording that does not load (`render::streams`).
    #[error(transparent)]
    Streams(#[from] StreamsError),
    /// Generating the SystemVerilog (`svgen`).
    #[error(transparent)]
    Svgen(#[from] SvgenError),
    /// The queues' cycle model's offsets against the catalogue (`hw::pg_queues`).
    #[error(transparent)]
    QueuesLayout(#[from] QueuesLayoutError),
}

/// `Result` with [`Error`] as the default error.
pub type Result<T, E = Error> = std::result::Result<T, E>;

#[cfg(test)]
mod tests {
    use super::*;
    use std::error::Error as _;

    fn load(text: &str) -> Result<crate::scene::Scene> {
        Ok(crate::scene::parse(text, "scenes/x.toml")?)
    }

    #[test]
    fn messages_are_the_module_errors() {
        // A scene error keeps its file, line and key path.
        let e = load("[camera]\nposition = [0, 0, 5]\nlook_at = [0, 0, 5]\n").unwrap_err();
        let Error::Scene(inner) = &e else {
            panic!("not a scene error: {e:?}")
        };
        assert_eq!(e.to_string(), inner.to_string());
        assert!(e.to_string().starts_with("scenes/x.toml:"), "{e}");

        let o = crate::scene::parse_override("k").unwrap_err();
        assert_eq!(Error::from(o.clone()).to_string(), o.to_string());
        assert_eq!(o.to_string(), "override \"k\": expected KEY=VALUE");
    }

    #[test]
    fn the_source_chain_is_kept() {
        let io = std::io::Error::new(std::io::ErrorKind::PermissionDenied, "denied");
        let e = Error::from(DriverError::Record {
            dir: "out/streams".into(),
            source: io,
        });
        // The message names the folder; the cause is the source, not repeated in the message
        // (the CLI prints the chain: `... in out/streams: denied`).
        assert_eq!(e.to_string(), "recording packet streams in out/streams");
        assert_eq!(e.source().map(|s| s.to_string()).as_deref(), Some("denied"));
    }
}
