//! A 2-D direct numerical simulation of forced turbulence (Supplement §7, eq. S19) as a
//! [`WindField`](super::WindField).
//!
//! - [`params`]: the run's parameters (the seed's 512² run and rescaled presets).
//! - [`fft2`]: the parallel 2-D real FFT.
//! - [`vorticity`]: the IF-RK4 (or optional IF-RK3) pseudo-spectral solver of eq. S19.
//! - `ops`: the wavenumber tables and spectral derivatives the solver, forcing and
//!   interpolation share (so none of them imports another).
//! - [`forcing`]: its shell forcing f_Γ (literal S19 form and options).
//! - [`interp`]: velocity at off-grid points (spectrally refined grid + bicubic) and the exact
//!   spectral sum it is checked against.
//! - [`spectrum`]: the shell-averaged energy spectrum E(k) and its fitted slope.
//! - [`state_file`]: save/load of a spun-up state with a checked header.
//! - [`field`]: [`DnsWind`], the solver behind the `WindField` trait with SI scaling.

pub mod diagnostics;
pub mod fft2;
pub mod field;
pub mod forcing;
pub mod interp;
mod ops;
pub mod params;
pub mod spectrum;
pub mod state_file;
pub mod vorticity;

pub use field::{DnsWind, Evolution, SiScale};
pub use params::{DnsParams, ForcingNorm, ParamsError};
pub use vorticity::{Dns, TimeScheme};
