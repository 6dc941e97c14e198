//! Force → acceleration setpoint, within the vehicle's limits. Pure: the daemon calls it each
//! control tick with what it knows; whatever comes in, what goes out is finite and bounded.

use serde::{Deserialize, Serialize};
use thiserror::Error;

/// What a drone may be asked to do (SI, local NED frame of the swarm origin).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Limits {
    /// Largest horizontal acceleration sent, m s⁻² (PX4 MPC_ACC_HOR_MAX, ArduPilot ~PSC_ACC_XY/100).
    pub max_horizontal_accel: f64,
    /// Largest vertical acceleration sent, m s⁻².
    #[serde(default = "default_vertical")]
    pub max_vertical_accel: f64,
    /// Formation altitude above the swarm origin, m (positive up).
    pub altitude: f64,
    /// Horizontal distance from the swarm origin beyond which the drone is pushed back, m.
    pub geofence_radius: f64,
    /// Altitude-hold gains: a_up = kp (h* − h) − kd v_up.
    #[serde(default = "default_kp")]
    pub altitude_kp: f64,
    #[serde(default = "default_kd")]
    pub altitude_kd: f64,
    /// Gain of the geofence's restoring acceleration per metre outside, s⁻².
    #[serde(default = "default_fence_gain")]
    pub geofence_gain: f64,
    /// The fastest a drone can fly, m s⁻¹: an own position or a neighbour's report that moved
    /// faster than this (plus `jump_tolerance`) is a fault, not a measurement.
    #[serde(default = "default_max_speed")]
    pub max_speed: f64,
    /// Position noise allowed on top of the distance flown at `max_speed`, m.
    #[serde(default = "default_jump_tolerance")]
    pub jump_tolerance: f64,
    /// Closest a drone may come to another vehicle (flying member, or a dead drone's last
    /// position), m; 0 turns the separation filter off ([`crate::separation`]).
    #[serde(default = "default_min_separation")]
    pub min_separation: f64,
}

fn default_vertical() -> f64 {
    2.0
}
fn default_kp() -> f64 {
    1.0
}
fn default_kd() -> f64 {
    1.5
}
fn default_fence_gain() -> f64 {
    1.0
}
fn default_max_speed() -> f64 {
    20.0
}
fn default_jump_tolerance() -> f64 {
    1.0
}
fn default_min_separation() -> f64 {
    2.0
}

#[derive(Debug, Error, PartialEq)]
pub enum LimitsError {
    #[error("limits.{field} must be {rule}, got {got}")]
    Field { field: &'static str, rule: &'static str, got: f64 },
}

impl Limits {
    /// The given bounds, every other field at its documented default.
    pub fn new(max_horizontal_accel: f64, altitude: f64, geofence_radius: f64) -> Self {
        Self {
            max_horizontal_accel,
            max_vertical_accel: default_vertical(),
            altitude,
            geofence_radius,
            altitude_kp: default_kp(),
            altitude_kd: default_kd(),
            geofence_gain: default_fence_gain(),
            max_speed: default_max_speed(),
            jump_tolerance: default_jump_tolerance(),
            min_separation: default_min_separation(),
        }
    }

    /// Validates every field once, at start-up: each positive and below what any multicopter
    /// could use (so no value becomes an f32 infinity in a setpoint).
    pub fn validate(&self) -> Result<(), LimitsError> {
        let bounded = [
            ("max_horizontal_accel", self.max_horizontal_accel, 50.0, "> 0 and ≤ 50 m s⁻²"),
            ("max_vertical_accel", self.max_vertical_accel, 50.0, "> 0 and ≤ 50 m s⁻²"),
            ("altitude", self.altitude, 10_000.0, "> 0 and ≤ 10 000 m"),
            ("geofence_radius", self.geofence_radius, 100_000.0, "> 0 and ≤ 100 km"),
            ("altitude_kp", self.altitude_kp, 100.0, "> 0 and ≤ 100 s⁻²"),
            ("altitude_kd", self.altitude_kd, 100.0, "> 0 and ≤ 100 s⁻¹"),
            ("geofence_gain", self.geofence_gain, 100.0, "> 0 and ≤ 100 s⁻²"),
            ("max_speed", self.max_speed, 300.0, "> 0 and ≤ 300 m s⁻¹"),
            ("jump_tolerance", self.jump_tolerance, 1_000.0, "> 0 and ≤ 1000 m"),
        ];
        for (field, v, max, rule) in bounded {
            if !(v.is_finite() && v > 0.0 && v <= max) {
                return Err(LimitsError::Field { field, rule, got: v });
            }
        }
        if !(0.0..=100.0).contains(&self.min_separation) {
            return Err(LimitsError::Field {
                field: "min_separation",
                rule: "0 (off) … 100 m",
                got: self.min_separation,
            });
        }
        Ok(())
    }
}

/// The vehicle's own state in the swarm's local NED frame (m, m s⁻¹).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct OwnState {
    pub position_ned: [f64; 3],
    pub velocity_ned: [f64; 3],
}

/// What the daemon sends this tick.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Setpoint {
    /// Acceleration (NED, m s⁻²) in all three axes: x/y from the formation, z from the daemon's
    /// altitude hold (ArduPilot needs all three; PX4 treats them as feed-forward).
    Accel([f64; 3]),
    /// Hold position (the formation force could not be computed, or the state is unusable).
    Hold,
}

/// The setpoint and what was done to make it safe.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Decision {
    pub setpoint: Setpoint,
    /// The horizontal request exceeded the limit and was scaled down.
    pub clamped: bool,
    /// The geofence added a restoring acceleration.
    pub fenced: bool,
}

/// Builds the setpoint from the formation's force per unit mass (`None`: cannot compute).
pub fn decide(accel_xy: Option<[f64; 2]>, own: &OwnState, limits: &Limits) -> Decision {
    let finite = |v: &[f64]| v.iter().all(|x| x.is_finite());
    let hold = Decision { setpoint: Setpoint::Hold, clamped: false, fenced: false };
    let Some(mut a) = accel_xy.filter(|a| finite(a)) else { return hold };
    if !finite(&own.position_ned) || !finite(&own.velocity_ned) {
        return hold;
    }
    let [x, y, z] = own.position_ned;
    let r = x.hypot(y);
    let fenced = r > limits.geofence_radius;
    if fenced {
        let push = limits.geofence_gain * (r - limits.geofence_radius) / r;
        a[0] -= push * x;
        a[1] -= push * y;
    }
    let norm = a[0].hypot(a[1]);
    let clamped = norm > limits.max_horizontal_accel;
    if clamped {
        let s = limits.max_horizontal_accel / norm;
        a = [a[0] * s, a[1] * s];
    }
    // Altitude hold in NED: height h = −z, climb rate = −v_z; a_down = −a_up.
    let a_up = limits.altitude_kp * (limits.altitude + z) + limits.altitude_kd * own.velocity_ned[2];
    let az = (-a_up).clamp(-limits.max_vertical_accel, limits.max_vertical_accel);
    Decision { setpoint: Setpoint::Accel([a[0], a[1], az]), clamped, fenced }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn limits() -> Limits {
        Limits {
            max_horizontal_accel: 3.0,
            max_vertical_accel: 2.0,
            altitude: 10.0,
            geofence_radius: 50.0,
            altitude_kp: 1.0,
            altitude_kd: 1.5,
            geofence_gain: 1.0,
            max_speed: 20.0,
            jump_tolerance: 1.0,
            min_separation: 2.0,
        }
    }

    fn at(x: f64, y: f64, z: f64) -> OwnState {
        OwnState { position_ned: [x, y, z], velocity_ned: [0.0; 3] }
    }

    #[test]
    fn nan_or_missing_force_holds_position() {
        let l = limits();
        assert_eq!(decide(None, &at(0.0, 0.0, -10.0), &l).setpoint, Setpoint::Hold);
        assert_eq!(decide(Some([f64::NAN, 0.0]), &at(0.0, 0.0, -10.0), &l).setpoint, Setpoint::Hold);
        assert_eq!(decide(Some([0.1, 0.0]), &at(f64::INFINITY, 0.0, -10.0), &l).setpoint, Setpoint::Hold);
    }

    #[test]
    fn at_altitude_with_small_force_passes_it_through() {
        let d = decide(Some([0.5, -0.25]), &at(1.0, 2.0, -10.0), &limits());
        assert_eq!(d.setpoint, Setpoint::Accel([0.5, -0.25, 0.0]));
        assert!(!d.clamped && !d.fenced);
    }

    #[test]
    fn outside_the_fence_is_pushed_back_toward_the_origin() {
        let d = decide(Some([0.0, 0.0]), &at(60.0, 0.0, -10.0), &limits());
        let Setpoint::Accel(a) = d.setpoint else { panic!() };
        assert!(d.fenced && a[0] < 0.0 && a[1].abs() < 1e-12);
    }

    proptest! {
        #[test]
        fn no_setpoint_ever_exceeds_the_limits(
            ax in proptest::num::f64::ANY, ay in proptest::num::f64::ANY,
            x in -1e6f64..1e6, y in -1e6f64..1e6, z in -1e4f64..1e4, vz in -1e3f64..1e3,
        ) {
            let l = limits();
            let own = OwnState { position_ned: [x, y, z], velocity_ned: [0.0, 0.0, vz] };
            match decide(Some([ax, ay]), &own, &l).setpoint {
                Setpoint::Hold => prop_assert!(!(ax.is_finite() && ay.is_finite())),
                Setpoint::Accel(a) => {
                    prop_assert!(a.iter().all(|c| c.is_finite()));
                    prop_assert!(a[0].hypot(a[1]) <= l.max_horizontal_accel * (1.0 + 1e-12));
                    prop_assert!(a[2].abs() <= l.max_vertical_accel);
                }
            }
        }
    }

    #[test]
    fn validation_names_the_field() {
        let mut l = limits();
        l.geofence_radius = f64::NAN;
        assert!(matches!(l.validate(), Err(LimitsError::Field { field: "geofence_radius", .. })));
    }
}
