//! Studies that need no RTL: image metrics ([`metrics`]), the error-against-cost sweep
//! ([`sweep`]) and the kNN benchmark against kiddo ([`knn_bench`]).

pub mod knn_bench;
pub mod metrics;
pub mod sweep;
