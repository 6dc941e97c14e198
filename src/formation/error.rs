//! Errors of the formation core: every one names the bot it concerns.

use thiserror::Error;

#[derive(Debug, Error, Clone, PartialEq)]
pub enum FormationError {
    #[error("pattern needs at least {min} bots, got {got}")]
    TooFewBots { min: usize, got: usize },
    #[error("pattern point {index} has a non-finite coordinate")]
    NonFinite { index: usize },
    #[error("pattern points {a} and {b} coincide")]
    Coincident { a: usize, b: usize },
    #[error("ring radius must be finite and > 0, got {radius}")]
    BadRadius { radius: f64 },
    #[error("bot {bot}: neighbourhood has {n} members, needs more than d = {d} for a non-affine mode")]
    TooFewNeighbours { bot: usize, n: usize, d: usize },
    #[error("bot {bot}: neighbourhood is degenerate (MᵀM singular: its reference points do not span {d} dimensions, e.g. collinear); smallest/largest eigenvalue = {ratio:e}")]
    Degenerate { bot: usize, d: usize, ratio: f64 },
    #[error("bot {bot}: neighbour {member} is not in the pattern (N = {n_bots}, ghosts = {n_ghosts})")]
    BadMember { bot: usize, member: String, n_bots: usize, n_ghosts: usize },
    #[error("bot {bot}: neighbourhood lists itself or a member twice")]
    RepeatedMember { bot: usize },
    #[error("bot {bot}: neighbourhood of {n} members exceeds the supported 64")]
    TooManyNeighbours { bot: usize, n: usize },
    #[error("neighbourhood count {hoods} does not match bot count {bots}")]
    HoodCount { hoods: usize, bots: usize },
    #[error("h_X must be finite, got {h_x}")]
    BadStrength { h_x: f64 },
    #[error("{what}: expected {expected} positions, got {got}")]
    Length { what: &'static str, expected: usize, got: usize },
    #[error("{what} must be {rule}, got {got}")]
    Parameter { what: &'static str, rule: &'static str, got: String },
}
