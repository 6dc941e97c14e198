//! `stencil-sim px4-hil`: real PX4 (airframe 10016 `none_iris`) on our 6-DoF multicopters in the
//! shared wind, through PX4's `simulator_mavlink` interface (PX4 connects as a TCP client to
//! 4560 + instance; HIL_SENSOR / HIL_GPS / HIL_STATE_QUATERNION out, HIL_ACTUATOR_CONTROLS in,
//! lock-stepped). Pure core — `protocol` (the messages), `noise` (the sensors' noise, which PX4
//! needs: it drops a sensor whose value repeats), `lockstep` (when the world may step),
//! `sim` (world + lock-step + truth, shared with `json_physics`) — and the socket shell `server`.

pub mod lockstep;
pub mod noise;
pub mod protocol;
pub mod server;
pub mod sim;
