//! The link to the flight controller, as far as it is pure: which autopilot it is, how its
//! modes are encoded, when its position estimate is usable. The socket/serial shell comes with
//! the daemon.

pub mod flavour;
