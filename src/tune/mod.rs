//! `stencil tune`: a linear model of the closed loop under the stencil ([`model`], on the
//! stencil's normal modes [`modes`] and the wind's covariance at the slots [`wind`]), the gains
//! it proposes ([`propose`]), and the identification of an autopilot's acceleration lag and
//! position noise from a flight log ([`identify`]). Pure: the command's shell is in main.rs.

pub mod identify;
pub mod model;
pub mod modes;
pub mod predict;
pub mod propose;
pub mod report;
pub mod wind;
