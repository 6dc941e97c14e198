//! Pure formation math of the seed paper (Popli, Perlekar, Sengupta), Supplement section 2.
//!
//! No I/O, no clocks, no async: positions in, forces out. Data flows one way:
//! [`pattern`] (reference) → [`neighbourhood`] (Ω(i)) → [`projection`] (P, eq. S10) →
//! [`force`] (χ, X, F; eqs. S9, S11), with [`ghosts`] supplying Model B's virtual stencil,
//! [`reduced`] handling neighbours that are missing, [`swarm`] switching floppy ↔ rigid, and
//! [`harmonic`] the spring controller of eq. S15 that the paper shows failing, and [`damping`]
//! the daemon's optional non-affine velocity damping.

pub mod affine;
pub mod damping;
pub mod error;
pub mod force;
pub mod ghosts;
pub mod harmonic;
pub mod neighbourhood;
pub mod outliers;
pub mod pattern;
pub mod projection;
#[cfg(test)]
mod proptests;
pub mod reduced;
pub mod reslot;
pub mod swarm;

pub use error::FormationError;
pub use force::{Evaluation, Formation};
pub use ghosts::{GhostUpdate, Ghosts, RigidMotion, SpinEstimate};
pub use harmonic::Harmonic;
pub use neighbourhood::{Member, Neighbourhood};
pub use pattern::Pattern;
pub use projection::Projection;
pub use reduced::{CannotCompute, ReducedCache};
pub use swarm::{Model, Swarm};

/// A position (or displacement, velocity, force) in `D` dimensions.
pub type Point<const D: usize> = nalgebra::SVector<f64, D>;
