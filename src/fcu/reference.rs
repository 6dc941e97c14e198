//! The velocity an acceleration setpoint implies, for an autopilot that should close the
//! velocity loop itself. Pure: `now` (s) is passed in.
//!
//! Real PX4 flies an acceleration-only SET_POSITION_TARGET_LOCAL_NED open loop: no position or
//! velocity term, its velocity integrator held at zero, the acceleration mapped to a tilt
//! (`PositionControl::_accelerationControl`). Whatever the vehicle flies beyond the
//! acceleration asked — on PX4 SIH a tilt-estimate error of about 1.5° — is an uncommanded force
//! that the translation-free stencil cannot see (docs/deploy.md, "Real PX4"). Sent together with
//! the velocity the formation's acceleration implies for a vehicle of drag rate γ
//! (`v̇_model = a − γ v_model`), the same acceleration becomes PX4's feed-forward and its
//! velocity PI removes the difference: the vehicle flies the formation's own model.
//!
//! PX4 is shown the model's error only below [`CORNER`]: the velocity sent is the measured one
//! plus the low-passed `v_model − v`. With the full error its velocity P-term added gain at the
//! formation's fast modes, and on real PX4 SIH the floppy ring's velocity damping became a
//! 1.25 Hz limit cycle at the acceleration limit; a slow bias is removed all the same.

/// The model never leads the measured velocity by more than this, m s⁻¹: a vehicle that
/// cannot follow (saturated, a gust) is not pushed by a wound-up velocity error, and PX4's
/// correction stays within `MPC_XY_VEL_P_ACC` × this.
pub const MAX_LEAD: f64 = 2.0;
/// The corner of the low-pass on the model's velocity error that PX4 is shown, s⁻¹.
pub const CORNER: f64 = 1.0;
/// A gap between steps longer than this restarts the reference from the measured velocity, s.
pub const MAX_STEP: f64 = 0.25;

/// The horizontal velocity reference of one vehicle (NED, m s⁻¹).
#[derive(Clone, Debug, PartialEq)]
pub struct VelocityReference {
    /// Drag rate γ of the model flown, s⁻¹ (> 0: with no common force the common velocity decays).
    drag: f64,
    state: Option<State>,
}

#[derive(Clone, Copy, Debug, PartialEq)]
struct State {
    /// The model's velocity.
    model: [f64; 2],
    /// The low-passed `model − measured`.
    error: [f64; 2],
    at: f64,
}

impl VelocityReference {
    pub fn new(drag: f64) -> Self {
        Self { drag, state: None }
    }

    /// Forget the reference (the drone stopped flying acceleration setpoints).
    pub fn reset(&mut self) {
        self.state = None;
    }

    /// Steps to `now` under the acceleration `a` (held over the step) and returns the velocity
    /// to send: `measured` plus the low-passed model error. The model starts at the measured
    /// velocity after a reset or a gap and is kept within [`MAX_LEAD`] of it.
    pub fn step(&mut self, now: f64, a: [f64; 2], measured: [f64; 2]) -> [f64; 2] {
        let fresh = State { model: measured, error: [0.0; 2], at: now };
        let mut s = match self.state {
            Some(s) if (0.0..=MAX_STEP).contains(&(now - s.at)) => s,
            _ => fresh,
        };
        let dt = now - s.at;
        let decay = (-self.drag * dt).exp();
        // (1 − e^{−γdt})/γ, → dt as γ → 0.
        let gain = if self.drag * dt > 1e-9 { (1.0 - decay) / self.drag } else { dt };
        let mut lead = [0, 1].map(|i| s.model[i] * decay + a[i] * gain - measured[i]);
        let n = lead[0].hypot(lead[1]);
        if n > MAX_LEAD {
            lead = lead.map(|l| l * MAX_LEAD / n);
        }
        let blend = 1.0 - (-CORNER * dt).exp();
        let error = [0, 1].map(|i| s.error[i] + blend * (lead[i] - s.error[i]));
        s = State { model: [0, 1].map(|i| measured[i] + lead[i]), error, at: now };
        if !s.model.iter().chain(&s.error).all(|x| x.is_finite()) {
            s = fresh;
        }
        self.state = Some(s);
        [0, 1].map(|i| measured[i] + s.error[i])
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    /// Steps `r` every 20 ms for `secs` from `t0`; the measurement from the last output.
    fn follow(r: &mut VelocityReference, t0: f64, secs: f64, a: [f64; 2], mut v: [f64; 2]) -> [f64; 2] {
        for k in 1..=(secs / 0.02).round() as usize {
            v = r.step(t0 + k as f64 * 0.02, a, v);
        }
        v
    }

    #[test]
    fn a_vehicle_that_follows_reaches_the_models_drag_balance() {
        let mut r = VelocityReference::new(1.0);
        assert_eq!(r.step(0.0, [0.8, -0.4], [0.0, 0.0]), [0.0, 0.0], "starts at the measurement");
        let v = follow(&mut r, 0.0, 20.0, [0.8, -0.4], [0.0, 0.0]);
        assert!((v[0] - 0.8).abs() < 1e-2 && (v[1] + 0.4).abs() < 1e-2, "a/γ: {v:?}");
    }

    #[test]
    fn a_vehicle_drifting_under_no_force_is_asked_to_stop() {
        // A bias keeps it at 0.3 m/s whatever it is asked: the model decays, PX4 is shown −0.3.
        let mut r = VelocityReference::new(1.0);
        let mut v = [0.0; 2];
        for k in 0..=500 {
            v = r.step(k as f64 * 0.02, [0.0, 0.0], [0.3, 0.0]);
        }
        assert!(v[0].abs() < 1e-3 && v[1] == 0.0, "{v:?}");
    }

    #[test]
    fn fast_velocity_changes_are_not_fought() {
        // The vehicle oscillates at 8 rad/s under a zero-mean force; the error PX4 sees is
        // the low-passed one, about 1/8 of the swing (the full swing without the low-pass).
        let mut r = VelocityReference::new(1.0);
        let mut worst: f64 = 0.0;
        for k in 0..=1000 {
            let t = k as f64 * 0.005;
            let (vm, a) = (0.5 * (8.0 * t).sin(), 4.0 * (8.0 * t).cos());
            let v = r.step(t, [a, 0.0], [vm, 0.0]);
            if t > 3.0 {
                worst = worst.max((v[0] - vm).abs());
            }
        }
        assert!(worst < 0.1, "error shown {worst}");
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
        let mut v = [0.0; 2];
        for k in 0..=1000 {
            v = r.step(k as f64 * 0.02, [5.0, 0.0], [0.0, 0.0]);
        }
        assert!((v[0] - MAX_LEAD).abs() < 1e-6 && v[1] == 0.0, "{v:?}");
    }

    proptest! {
        /// Whatever comes in, the velocity sent is finite and within MAX_LEAD of the measurement.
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
