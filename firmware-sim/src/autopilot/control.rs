//! The multicopter position/velocity cascade both autopilots run (PX4's `PositionControl`,
//! ArduPilot's `AC_PosControl` in their simplest form): per axis, a position setpoint gives a
//! velocity setpoint (P), a velocity setpoint gives an acceleration (PI), and a given acceleration
//! is feed-forward. Output: the commanded thrust acceleration beyond hover, NED. Pure.

use crate::vehicle::estimate::Estimate;
use nalgebra::{Vector2, Vector3};

/// Target on one axis; `None` = not controlled through that derivative.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Axis {
    pub pos: Option<f64>,
    pub vel: Option<f64>,
    pub acc: Option<f64>,
}

impl Axis {
    pub fn is_empty(&self) -> bool {
        self.pos.is_none() && self.vel.is_none() && self.acc.is_none()
    }
    pub fn hold(pos: f64) -> Self {
        Self { pos: Some(pos), vel: None, acc: None }
    }
}

/// A full target: north, east, down axes and heading.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Target {
    pub axes: [Axis; 3],
    /// Heading, rad.
    pub yaw: Option<f64>,
    /// Yaw rate, rad/s (used when `yaw` is None).
    pub yaw_rate: Option<f64>,
}

impl Target {
    /// Hold position `p` (NED).
    pub fn hold(p: Vector3<f64>) -> Self {
        Self { axes: [Axis::hold(p.x), Axis::hold(p.y), Axis::hold(p.z)], yaw: None, yaw_rate: None }
    }
}

/// Gains and limits, in SI units.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Gains {
    pub xy_p: f64,
    pub xy_vel_p: f64,
    pub xy_vel_i: f64,
    pub z_p: f64,
    pub z_vel_p: f64,
    pub z_vel_i: f64,
    pub vel_max_xy: f64,
    pub vel_max_up: f64,
    pub vel_max_down: f64,
    /// Largest horizontal acceleration the controller commands, m/s².
    pub acc_max_xy: f64,
    /// Largest vertical acceleration the controller commands, m/s².
    pub acc_max_z: f64,
}

/// Controller state (integrators).
#[derive(Clone, Debug, Default)]
pub struct Controller {
    integral: Vector3<f64>,
}

impl Controller {
    pub fn reset(&mut self) {
        self.integral = Vector3::zeros();
    }

    /// The acceleration command for `target` given the estimate, over a step of `dt`.
    pub fn update(&mut self, dt: f64, g: &Gains, est: &Estimate, target: &Target) -> Vector3<f64> {
        let mut vel_sp: [Option<f64>; 3] = [None; 3];
        for (i, ax) in target.axes.iter().enumerate() {
            let kp = if i < 2 { g.xy_p } else { g.z_p };
            vel_sp[i] = match (ax.pos, ax.vel) {
                (Some(p), v) => Some(kp * (p - est.pos[i]) + v.unwrap_or(0.0)),
                (None, Some(v)) => Some(v),
                (None, None) => None,
            };
        }
        // Horizontal speed limit on the components that are velocity-controlled.
        let h = Vector2::new(vel_sp[0].unwrap_or(0.0), vel_sp[1].unwrap_or(0.0));
        let n = h.norm();
        if n > g.vel_max_xy {
            for v in vel_sp.iter_mut().take(2).flatten() {
                *v *= g.vel_max_xy / n;
            }
        }
        if let Some(v) = vel_sp[2].as_mut() {
            *v = v.clamp(-g.vel_max_up, g.vel_max_down);
        }
        let mut acc = Vector3::zeros();
        for i in 0..3 {
            let (kv, ki, lim) =
                if i < 2 { (g.xy_vel_p, g.xy_vel_i, g.acc_max_xy) } else { (g.z_vel_p, g.z_vel_i, g.acc_max_z) };
            let ff = target.axes[i].acc.unwrap_or(0.0);
            acc[i] = match vel_sp[i] {
                Some(vs) => {
                    let e = vs - est.vel[i];
                    self.integral[i] = (self.integral[i] + ki * e * dt).clamp(-lim, lim);
                    kv * e + self.integral[i] + ff
                }
                None => {
                    self.integral[i] = 0.0;
                    ff
                }
            };
        }
        let h = Vector2::new(acc.x, acc.y);
        let n = h.norm();
        if n > g.acc_max_xy {
            acc.x *= g.acc_max_xy / n;
            acc.y *= g.acc_max_xy / n;
        }
        acc.z = acc.z.clamp(-g.acc_max_z, g.acc_max_z);
        acc
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::vehicle::estimate::{EstimateConfig, Estimator};
    use crate::vehicle::{Actuation, Plant, PlantConfig};

    pub(crate) fn gains() -> Gains {
        Gains {
            xy_p: 0.95,
            xy_vel_p: 1.8,
            xy_vel_i: 0.4,
            z_p: 1.0,
            z_vel_p: 4.0,
            z_vel_i: 2.0,
            vel_max_xy: 12.0,
            vel_max_up: 3.0,
            vel_max_down: 1.5,
            acc_max_xy: 5.0,
            acc_max_z: 4.0,
        }
    }

    #[test]
    fn holds_position_in_steady_wind_thanks_to_the_integrator() {
        let mut plant = Plant::new(PlantConfig::default(), Vector2::zeros());
        plant.state.landed = false;
        plant.state.pos.z = -5.0;
        let mut est =
            Estimator::new(EstimateConfig { latency: 0.0, sigma_pos: 0.0, sigma_vel: 0.0, pos_noise_tau: 0.0 }, 0);
        let mut ctl = Controller::default();
        let target = Target::hold(Vector3::new(0.0, 0.0, -5.0));
        let dt = 0.004;
        for k in 0..(120 * 250) {
            est.update(k as f64 * dt, &plant.state);
            let acc = ctl.update(dt, &gains(), est.estimate(), &target);
            let act = Actuation { motors_on: true, acc, yaw: Some(0.0), yaw_rate: 0.0 };
            plant.step(dt, Vector2::new(3.0, -1.0), &act);
        }
        assert!((plant.state.pos - Vector3::new(0.0, 0.0, -5.0)).norm() < 0.01, "{:?}", plant.state.pos);
        // Against the wind: a = γ(v − U) with v = 0.
        assert!((plant.state.acc.x + 0.5 * 3.0).abs() < 0.01, "{:?}", plant.state.acc);
    }

    #[test]
    fn pure_feed_forward_axis_passes_acceleration_through() {
        let mut ctl = Controller::default();
        let mut t = Target::hold(Vector3::zeros());
        t.axes[0] = Axis { pos: None, vel: None, acc: Some(1.5) };
        let acc = ctl.update(0.004, &gains(), &Estimate::default(), &t);
        assert_eq!(acc.x, 1.5);
        assert_eq!(acc.y, 0.0);
    }
}
