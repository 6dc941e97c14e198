//! The multicopter plant: the paper's equation of motion dv/dt = −γ(v − U(r, t)) + a (main text,
//! Stokes drag), in SI units in a local NED frame, plus what a real airframe adds: the delivered
//! thrust acceleration lags the commanded one (first order, τ), is limited, and the vehicle rests
//! on the ground until thrust exceeds its weight. Pure: no I/O, no clocks.

pub mod estimate;

use nalgebra::{Vector2, Vector3};
use serde::{Deserialize, Serialize};

/// Standard gravity, m/s².
pub const G: f64 = 9.80665;

/// Physical parameters of one airframe.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct PlantConfig {
    /// Linear (Stokes) drag rate γ, 1/s, acting on the airspeed v − U.
    pub gamma: f64,
    /// Drag rate on vertical speed, 1/s.
    pub gamma_vertical: f64,
    /// Time constant τ of the first-order lag from commanded to delivered acceleration, s.
    pub tau: f64,
    /// Largest horizontal thrust acceleration the airframe can deliver, m/s².
    pub acc_max_horizontal: f64,
    /// Largest upward / downward vertical thrust acceleration beyond hover, m/s².
    pub acc_max_up: f64,
    pub acc_max_down: f64,
    /// Largest yaw rate, rad/s.
    pub yaw_rate_max: f64,
}

impl Default for PlantConfig {
    fn default() -> Self {
        Self {
            gamma: 0.5,
            gamma_vertical: 0.5,
            tau: 0.15,
            acc_max_horizontal: 12.0,
            acc_max_up: 8.0,
            acc_max_down: G,
            yaw_rate_max: 3.0,
        }
    }
}

/// What the autopilot commands each physics tick.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Actuation {
    /// Motors spinning (armed). When false there is no thrust.
    pub motors_on: bool,
    /// Commanded thrust acceleration beyond hover, NED, m/s² (0 = hover).
    pub acc: Vector3<f64>,
    /// Commanded heading, rad (None: keep turning at `yaw_rate`).
    pub yaw: Option<f64>,
    /// Commanded yaw rate when `yaw` is None, rad/s.
    pub yaw_rate: f64,
}

impl Actuation {
    pub const OFF: Self = Self { motors_on: false, acc: Vector3::new(0.0, 0.0, 0.0), yaw: None, yaw_rate: 0.0 };
}

/// True state of one vehicle.
#[derive(Clone, Copy, Debug, PartialEq, Default, Serialize)]
pub struct PlantState {
    /// Position, NED from home, m.
    pub pos: Vector3<f64>,
    /// Ground velocity, NED, m/s.
    pub vel: Vector3<f64>,
    /// Delivered thrust acceleration beyond hover, NED, m/s².
    pub acc: Vector3<f64>,
    /// Heading, rad.
    pub yaw: f64,
    /// Resting on the ground.
    pub landed: bool,
}

/// One airframe.
#[derive(Clone, Debug)]
pub struct Plant {
    pub config: PlantConfig,
    pub state: PlantState,
}

impl Plant {
    /// A landed vehicle at `pos` (z = 0 is the ground).
    pub fn new(config: PlantConfig, pos: Vector2<f64>) -> Self {
        let state = PlantState {
            pos: Vector3::new(pos.x, pos.y, 0.0),
            vel: Vector3::zeros(),
            acc: Vector3::zeros(),
            yaw: 0.0,
            landed: true,
        };
        Self { config, state }
    }

    /// The commanded acceleration after the airframe's limits.
    pub fn limit(&self, acc: Vector3<f64>) -> Vector3<f64> {
        let c = &self.config;
        let mut h = Vector2::new(acc.x, acc.y);
        if !(h.x.is_finite() && h.y.is_finite()) {
            h = Vector2::zeros();
        }
        let n = h.norm();
        if n > c.acc_max_horizontal {
            h *= c.acc_max_horizontal / n;
        }
        let z = if acc.z.is_finite() { acc.z.clamp(-c.acc_max_up, c.acc_max_down) } else { 0.0 };
        Vector3::new(h.x, h.y, z)
    }

    /// Advances by `dt` in horizontal wind `wind` (north, east) under `act`.
    pub fn step(&mut self, dt: f64, wind: Vector2<f64>, act: &Actuation) {
        // Thrust: lagged toward the (limited) command; without motors, free fall.
        let target = if act.motors_on { self.limit(act.acc) } else { Vector3::new(0.0, 0.0, G) };
        let c = &self.config;
        let s = &mut self.state;
        let k = if act.motors_on { 1.0 - (-dt / c.tau).exp() } else { 1.0 };
        s.acc += (target - s.acc) * k;

        // Heading.
        let rate = match act.yaw {
            Some(y) => (wrap_pi(y - s.yaw) / dt).clamp(-c.yaw_rate_max, c.yaw_rate_max),
            None => act.yaw_rate.clamp(-c.yaw_rate_max, c.yaw_rate_max),
        };
        s.yaw = wrap_pi(s.yaw + rate * dt);

        if s.landed {
            // On the ground until net thrust lifts the vehicle.
            if act.motors_on && s.acc.z < -1e-3 {
                s.landed = false;
            } else {
                s.vel = Vector3::zeros();
                s.pos.z = 0.0;
                return;
            }
        }
        // Exact solution of dv/dt = −γ(v − U) + a over dt with U, a held constant.
        let uh = Vector3::new(wind.x, wind.y, 0.0);
        let g = Vector3::new(c.gamma, c.gamma, c.gamma_vertical);
        let v0 = s.vel;
        for i in 0..3 {
            let vinf = if g[i] > 0.0 { uh[i] + s.acc[i] / g[i] } else { f64::NAN };
            if g[i] > 0.0 {
                let e = (-g[i] * dt).exp();
                s.vel[i] = vinf + (v0[i] - vinf) * e;
                // ∫ v dt over the step.
                s.pos[i] += vinf * dt + (v0[i] - vinf) * (1.0 - e) / g[i];
            } else {
                s.vel[i] = v0[i] + s.acc[i] * dt;
                s.pos[i] += v0[i] * dt + 0.5 * s.acc[i] * dt * dt;
            }
        }
        if s.pos.z >= 0.0 && s.vel.z >= 0.0 {
            s.pos.z = 0.0;
            s.vel = Vector3::zeros();
            s.landed = true;
        }
    }
}

/// Wraps an angle to (−π, π].
pub fn wrap_pi(a: f64) -> f64 {
    let t = std::f64::consts::TAU;
    let mut x = a % t;
    if x > std::f64::consts::PI {
        x -= t;
    } else if x <= -std::f64::consts::PI {
        x += t;
    }
    x
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn airborne(cfg: PlantConfig) -> Plant {
        let mut p = Plant::new(cfg, Vector2::zeros());
        p.state.landed = false;
        p.state.pos.z = -10.0;
        p
    }

    #[test]
    fn constant_thrust_reaches_terminal_airspeed_a_over_gamma_plus_wind() {
        let cfg = PlantConfig { gamma: 0.5, ..Default::default() };
        let mut p = airborne(cfg);
        let act = Actuation { motors_on: true, acc: Vector3::new(1.0, 0.0, 0.0), yaw: Some(0.0), yaw_rate: 0.0 };
        let wind = Vector2::new(0.0, 2.0);
        for _ in 0..(60 * 250) {
            p.step(1.0 / 250.0, wind, &act);
        }
        assert!((p.state.vel.x - 2.0).abs() < 1e-6, "{}", p.state.vel.x);
        assert!((p.state.vel.y - 2.0).abs() < 1e-6, "{}", p.state.vel.y);
        assert!(p.state.vel.z.abs() < 1e-9);
    }

    #[test]
    fn delivered_acceleration_lags_with_tau() {
        let mut p = airborne(PlantConfig { tau: 0.15, ..Default::default() });
        let act = Actuation { motors_on: true, acc: Vector3::new(2.0, 0.0, 0.0), yaw: Some(0.0), yaw_rate: 0.0 };
        let dt = 1e-3;
        for _ in 0..150 {
            p.step(dt, Vector2::zeros(), &act);
        }
        // After one τ: 1 − 1/e of the step.
        assert!((p.state.acc.x - 2.0 * (1.0 - (-1.0f64).exp())).abs() < 1e-3, "{}", p.state.acc.x);
    }

    #[test]
    fn stays_landed_without_upward_thrust_and_disarmed_vehicle_falls() {
        let mut p = Plant::new(PlantConfig::default(), Vector2::new(3.0, 4.0));
        let act = Actuation { motors_on: true, acc: Vector3::new(5.0, 0.0, 1.0), yaw: None, yaw_rate: 0.0 };
        for _ in 0..250 {
            p.step(0.004, Vector2::new(5.0, 0.0), &act);
        }
        assert!(p.state.landed);
        assert_eq!(p.state.pos, Vector3::new(3.0, 4.0, 0.0));
        let mut q = airborne(PlantConfig::default());
        for _ in 0..2000 {
            q.step(0.004, Vector2::zeros(), &Actuation::OFF);
        }
        assert!(q.state.landed);
    }

    proptest! {
        #[test]
        fn limits_hold_for_any_command(ax in -1e6f64..1e6, ay in -1e6f64..1e6, az in -1e6f64..1e6, nan in 0usize..4) {
            let p = Plant::new(PlantConfig::default(), Vector2::zeros());
            let mut a = Vector3::new(ax, ay, az);
            if nan < 3 { a[nan] = f64::NAN; }
            let l = p.limit(a);
            prop_assert!(l.iter().all(|v| v.is_finite()));
            prop_assert!(Vector2::new(l.x, l.y).norm() <= p.config.acc_max_horizontal + 1e-9);
            prop_assert!(l.z >= -p.config.acc_max_up && l.z <= p.config.acc_max_down);
        }

        #[test]
        fn wrap_pi_is_in_range(a in -100.0f64..100.0) {
            let w = wrap_pi(a);
            prop_assert!(w > -std::f64::consts::PI - 1e-12 && w <= std::f64::consts::PI + 1e-12);
            prop_assert!(((a - w) / std::f64::consts::TAU - ((a - w) / std::f64::consts::TAU).round()).abs() < 1e-9);
        }
    }
}
