//! Studies that need no RTL: the accuracy chart of issue 14 ([`accuracy`]), image metrics ([`metrics`]), the charts' shared setup ([`chart`]), the error-against-cost sweep
//! ([`sweep`]), the photon-map bandwidth design space ([`bandwidth`]) and the kNN benchmark against kiddo ([`knn_bench`]).

pub mod accuracy;
pub mod bandwidth;
pub mod chart;
pub mod knn_bench;
pub mod metrics;
pub mod sweep;
