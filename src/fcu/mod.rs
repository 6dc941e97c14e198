//! The link to the flight controller: which autopilot it is, how its modes are encoded, when
//! its position estimate is usable ([`flavour`], pure), what it says of its battery ([`battery`],
//! pure), the commands it is sent ([`command`], pure), the velocity an acceleration setpoint implies ([`reference`], pure), and the async link
//! itself ([`link`]).

pub mod battery;
pub mod command;
pub mod endpoint;
pub mod flavour;
pub mod link;
pub mod reference;
