//! The velocity an acceleration setpoint implies, for an autopilot that should close the
//! velocity loop itself. Pure: `now` (s) is passed in.
//!
//! Real PX4 flies an acceleration-only SET_POSITION_TARGET_LOCAL_NED open loop: no position or
//! velocity term, its velocity integrator held at zero, the acceleration mapped to a tilt
//! (`PositionControl::_accelerationControl`). Whatever the vehicle flies beyond the
//! acceleration asked — a tilt-estimate error, attitude-loop lag — is an uncommanded force that
//! the translation-free stencil cannot see (docs/deploy.md, "Real PX4"). Sent together with the
//! velocity the formation's acceleration implies for a vehicle of drag rate γ,
//! `v̇_ref = a − γ v_ref`, the same acceleration becomes PX4's feed-forward and its velocity PI
//! removes the difference: the vehicle flies the formation's own model (`m v̇ = F − γ m v`).

/// The reference never leads the measured velocity by more than this, m s⁻¹: a vehicle that
/// cannot follow (saturated, a gust) is not pushed by a wound-up velocity error, and PX4's
/// correction stays within `MPC_XY_VEL_P_ACC` × this.
pub const MAX_LEAD: f64 = 2.0;
/// A gap between steps longer than this restarts the reference from the measured velocity, s.
pub const MAX_STEP: f64 = 0.25;

/// The horizontal velocity reference of one vehicle (NED, m s⁻¹).
#[derive(Clone, Debug, PartialEq)]
pub struct VelocityReference {
    /// Drag rate γ of the model flown, s⁻¹ (> 0: with no common force the common velocity decays).
    drag: f64,
    /// The reference and when it was last stepped.
    state: Option<([f64; 2], f64)>,
}

impl VelocityReference {
    pub fn new(drag: f64) -> Self {
        Self { drag, state: None }
    }

    /// Forget the reference (the drone stopped flying acceleration setpoints).
    pub fn reset(&mut self) {
        self.state = None;
    }

    /// Steps the reference to `now` under the acceleration `a` and returns it: the exact
    /// solution of `v̇ = a − γ v` over the step (a held constant), started at the `measured`
    /// velocity after a reset or a gap, and kept within [`MAX_LEAD`] of it.
    pub fn step(&mut self, now: f64, a: [f64; 2], measured: [f64; 2]) -> [f64; 2] {
        let v = match self.state {
            Some((v, at)) if (0.0..=MAX_STEP).contains(&(now - at)) => {
                let dt = now - at;
                let decay = (-self.drag * dt).exp();
                // (1 − e^{−γdt})/γ, → dt as γ → 0.
                let gain = if self.drag * dt > 1e-9 { (1.0 - decay) / self.drag } else { dt };
                [v[0] * decay + a[0] * gain, v[1] * decay + a[1] * gain]
            }
            _ => measured,
        };
        let lead = [v[0] - measured[0], v[1] - measured[1]];
        let n = lead[0].hypot(lead[1]);
        let v = if n > MAX_LEAD {
            let k = MAX_LEAD / n;
            [measured[0] + lead[0] * k, measured[1] + lead[1] * k]
        } else {
            v
        };
        let v = if v.iter().all(|x| x.is_finite()) { v } else { measured };
        self.state = Some((v, now));
        v
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    #[test]
    fn starts_at_the_measured_velocity_and_relaxes_under_drag() {
        let mut r = VelocityReference::new(1.0);
        assert_eq!(r.step(0.0, [0.0, 0.0], [0.5, -0.2]), [0.5, -0.2]);
        let mut v = [0.0; 2];
        for k in 1..=100 {
            v = r.step(k as f64 * 0.02, [0.0, 0.0], [0.5, -0.2]);
        }
        // 2 s at γ = 1: e^{−2} of the start.
        assert!((v[0] - 0.5 * (-2.0f64).exp()).abs() < 1e-12, "{v:?}");
        assert!((v[1] + 0.2 * (-2.0f64).exp()).abs() < 1e-12, "{v:?}");
    }

    #[test]
    fn a_constant_acceleration_reaches_its_drag_balance() {
        let mut r = VelocityReference::new(1.0);
        r.step(0.0, [0.0, 0.0], [0.0, 0.0]);
        let mut v = [0.0; 2];
        for k in 1..=500 {
            let t = k as f64 * 0.02;
            // The vehicle follows the reference exactly (measured = last reference).
            v = r.step(t, [0.8, -0.4], v);
        }
        assert!((v[0] - 0.8).abs() < 1e-3 && (v[1] + 0.4).abs() < 1e-3, "a/γ: {v:?}");
    }

    #[test]
    fn a_gap_or_a_reset_restarts_from_the_measurement() {
        let mut r = VelocityReference::new(1.0);
        r.step(0.0, [1.0, 0.0], [0.0, 0.0]);
        assert_eq!(r.step(1.0, [1.0, 0.0], [0.3, 0.3]), [0.3, 0.3], "1 s gap");
        r.reset();
        assert_eq!(r.step(1.02, [1.0, 0.0], [-0.1, 0.0]), [-0.1, 0.0]);
        assert_eq!(r.step(0.5, [1.0, 0.0], [0.2, 0.0]), [0.2, 0.0], "time ran backwards");
    }

    #[test]
    fn the_lead_over_a_vehicle_that_cannot_follow_is_bounded() {
        let mut r = VelocityReference::new(0.1);
        r.step(0.0, [0.0, 0.0], [0.0, 0.0]);
        let mut v = [0.0; 2];
        for k in 1..=1000 {
            v = r.step(k as f64 * 0.02, [5.0, 0.0], [0.0, 0.0]);
        }
        assert!((v[0] - MAX_LEAD).abs() < 1e-12 && v[1] == 0.0, "{v:?}");
    }

    proptest! {
        /// Whatever comes in, the reference is finite and within MAX_LEAD of the measurement.
        #[test]
        fn finite_and_within_the_lead(
            steps in prop::collection::vec(
                (0.0f64..0.4, -1e6f64..1e6, -1e6f64..1e6, -50.0f64..50.0, -50.0f64..50.0), 1..60),
            drag in 0.0f64..10.0,
        ) {
            let mut r = VelocityReference::new(drag);
            let mut now = 0.0;
            for (dt, ax, ay, vx, vy) in steps {
                now += dt;
                let v = r.step(now, [ax, ay], [vx, vy]);
                prop_assert!(v.iter().all(|x| x.is_finite()));
                prop_assert!((v[0] - vx).hypot(v[1] - vy) <= MAX_LEAD + 1e-9);
            }
        }
    }
}
