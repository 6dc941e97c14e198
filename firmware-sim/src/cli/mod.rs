//! Command-line shells of `stencil-sim`: one module per subcommand.

pub mod demo;
pub mod dns;
pub mod experiment;
pub mod json_physics;
pub mod merge;
pub mod procstat;
pub mod regime;
pub mod run;
