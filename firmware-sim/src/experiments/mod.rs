//! The paper's batch experiments (one module each).

pub mod dns_spectrum;
