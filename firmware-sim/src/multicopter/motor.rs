//! A motor and propeller as ArduPilot's SITL models them (`SIM_Motor.cpp`): PWM → command in
//! [0, 1] between the spin-min and spin-max PWM, thrust from the momentum-disc outflow velocity
//! with MOT_THST_EXPO curvature, and (ours) a first-order lag of the command.

/// The per-motor constants, derived once from the frame's reference values.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MotorModel {
    /// PWM at which thrust starts (MOT_SPIN_MIN) and saturates (MOT_SPIN_MAX), µs.
    pub pwm_thrust_min: f64,
    pub pwm_thrust_max: f64,
    /// MOT_THST_EXPO.
    pub expo: f64,
    /// Outflow velocity at full command, m/s.
    pub velocity_max: f64,
    /// Effective momentum-disc area of one propeller, m².
    pub effective_area: f64,
    /// Air density, kg/m³.
    pub air_density: f64,
    /// Command lag time constant, s.
    pub tau: f64,
}

impl MotorModel {
    /// Command in [0, 1] from a PWM pulse width (µs).
    pub fn command(&self, pwm: f64) -> f64 {
        ((pwm - self.pwm_thrust_min) / (self.pwm_thrust_max - self.pwm_thrust_min)).clamp(0.0, 1.0)
    }

    /// The lagged command after `dt` with `target` held: exact for a first-order lag.
    pub fn lag(&self, current: f64, target: f64, dt: f64) -> f64 {
        if self.tau <= 0.0 {
            return target;
        }
        target + (current - target) * (-dt / self.tau).exp()
    }

    /// Thrust (N, ≥ 0) at `command` with axial inflow `velocity_in` (m/s, ≥ 0 when climbing):
    /// T = ½ρA(v_out² − v_in²), v_out = v_max √((1−e)c + e c²).
    pub fn thrust(&self, command: f64, velocity_in: f64) -> f64 {
        let v_out_sq = self.velocity_max.powi(2) * ((1.0 - self.expo) * command + self.expo * command * command);
        let v_in = velocity_in.max(0.0);
        (0.5 * self.air_density * self.effective_area * (v_out_sq - v_in * v_in)).max(0.0)
    }

    /// The command whose static thrust is fraction `f` of full thrust (inverse of the expo curve).
    pub fn command_for_fraction(&self, f: f64) -> f64 {
        let e = self.expo;
        if e.abs() < 1e-12 {
            return f.clamp(0.0, 1.0);
        }
        (((1.0 - e).powi(2) + 4.0 * e * f).sqrt() - (1.0 - e)) / (2.0 * e)
    }

    /// The PWM that gives `command`.
    pub fn pwm_for_command(&self, command: f64) -> f64 {
        self.pwm_thrust_min + command * (self.pwm_thrust_max - self.pwm_thrust_min)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn model() -> MotorModel {
        MotorModel {
            pwm_thrust_min: 1150.0,
            pwm_thrust_max: 1950.0,
            expo: 0.65,
            velocity_max: 38.0,
            effective_area: 0.02,
            air_density: 1.2,
            tau: 0.02,
        }
    }

    #[test]
    fn command_is_zero_below_spin_min_and_one_above_spin_max() {
        let m = model();
        assert_eq!(m.command(1000.0), 0.0);
        assert_eq!(m.command(1150.0), 0.0);
        assert_eq!(m.command(1550.0), 0.5);
        assert_eq!(m.command(2000.0), 1.0);
        assert_eq!(m.thrust(0.0, 0.0), 0.0);
    }

    #[test]
    fn lag_reaches_63_percent_after_one_time_constant() {
        let m = model();
        let c = m.lag(0.0, 1.0, m.tau);
        assert!((c - (1.0 - (-1.0f64).exp())).abs() < 1e-12);
        // Two half steps are one full step.
        assert!((m.lag(m.lag(0.2, 0.9, 0.005), 0.9, 0.005) - m.lag(0.2, 0.9, 0.01)).abs() < 1e-12);
    }

    proptest! {
        #[test]
        fn the_expo_curve_inverts(f in 0.0f64..1.0) {
            let m = model();
            let c = m.command_for_fraction(f);
            let full = m.thrust(1.0, 0.0);
            prop_assert!((m.thrust(c, 0.0) / full - f).abs() < 1e-9);
            prop_assert!((m.command(m.pwm_for_command(c)) - c).abs() < 1e-12);
        }

        #[test]
        fn thrust_grows_with_command_and_falls_with_inflow(c in 0.0f64..1.0, dc in 0.0f64..0.5, v in 0.0f64..20.0) {
            let m = model();
            prop_assert!(m.thrust((c + dc).min(1.0), 0.0) >= m.thrust(c, 0.0));
            prop_assert!(m.thrust(c, v) <= m.thrust(c, 0.0));
            prop_assert!(m.thrust(c, v) >= 0.0);
        }
    }
}
