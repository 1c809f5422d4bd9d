//! Studies that need no RTL: image metrics ([`metrics`]), the charts' shared setup ([`chart`]), the error-against-cost sweep
//! ([`sweep`]), the photon-map bandwidth design space ([`bandwidth`]) and the kNN benchmark against kiddo ([`knn_bench`]).

pub mod bandwidth;
pub mod chart;
pub mod knn_bench;
pub mod metrics;
pub mod sweep;
