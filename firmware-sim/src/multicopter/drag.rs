//! Body drag relative to the local air, as ArduPilot's SITL models it (`SIM_Frame.cpp`,
//! `SIM_Motor.cpp`): a quadratic term ½ρ·(A·C_d)·v|v| per body axis plus rotor momentum drag
//! k·√(ρ A_prop)·√Tᵢ·v per motor, both in the air-relative velocity v = R⁻¹(v_ground − U_wind).

use nalgebra::Vector3;

/// The drag constants of one airframe.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct DragModel {
    /// Exposed area times drag coefficient, m².
    pub area_cd: f64,
    /// Momentum-drag coefficient (ArduPilot `mdrag_coef`).
    pub momentum_coef: f64,
    /// True disc area of one propeller, m².
    pub prop_area: f64,
    /// Air density, kg/m³.
    pub air_density: f64,
}

/// Reference test of a frame: in steady level flight at `speed` m/s the vehicle leans `angle`.
#[derive(Clone, Copy, Debug)]
pub struct DragReference {
    pub mass: f64,
    pub gravity: f64,
    pub speed: f64,
    pub angle_rad: f64,
    pub air_density: f64,
    pub disc_area: f64,
    pub momentum_coef: f64,
    pub motors: usize,
}

impl DragModel {
    /// The split of the reference test's drag between momentum and quadratic drag, as
    /// ArduPilot's `Frame::init` does it (m g tan θ = momentum drag + ½ρ A C_d V²).
    pub fn from_reference(r: &DragReference) -> Self {
        let drag_force = r.mass * r.gravity * r.angle_rad.tan();
        let cos_tilt = r.angle_rad.cos();
        let airspeed_bf = r.speed * cos_tilt;
        let ref_thrust = r.mass * r.gravity / cos_tilt;
        let momentum_drag =
            cos_tilt * r.momentum_coef * airspeed_bf * (ref_thrust * r.air_density * r.disc_area).sqrt();
        let (momentum_coef, area_cd) = if momentum_drag > drag_force {
            (r.momentum_coef * drag_force / momentum_drag, 0.0)
        } else {
            (r.momentum_coef, (drag_force - momentum_drag) / (0.5 * r.air_density * r.speed * r.speed))
        };
        Self { area_cd, momentum_coef, prop_area: r.disc_area / r.motors as f64, air_density: r.air_density }
    }

    /// Drag force (body frame, N) at air-relative body velocity `v_air` with motor thrusts `thrusts`.
    pub fn force(&self, v_air: &Vector3<f64>, thrusts: &[f64]) -> Vector3<f64> {
        let quadratic = v_air.map(|v| 0.5 * self.air_density * self.area_cd * v * v.abs());
        let root_thrust: f64 = thrusts.iter().map(|t| t.abs().sqrt()).sum();
        let momentum = v_air * (self.momentum_coef * (self.air_density * self.prop_area).sqrt() * root_thrust);
        -(quadratic + momentum)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn reference() -> DragReference {
        DragReference {
            mass: 3.0,
            gravity: 9.80665,
            speed: 15.08,
            angle_rad: 45f64.to_radians(),
            air_density: 1.1568,
            disc_area: 0.385,
            momentum_coef: 0.2,
            motors: 4,
        }
    }

    #[test]
    fn the_reference_flight_is_in_force_balance() {
        // ArduPilot's split: m g tan θ = cos θ · (momentum drag at V cos θ) + ½ρ A C_d V².
        let r = reference();
        let d = DragModel::from_reference(&r);
        assert!(d.area_cd > 0.1 && d.area_cd < 0.3, "{d:?}");
        let c = r.angle_rad.cos();
        let thrust_each = r.mass * r.gravity / c / 4.0;
        let momentum_only = DragModel { area_cd: 0.0, ..d };
        let momentum = -momentum_only.force(&Vector3::new(r.speed * c, 0.0, 0.0), &[thrust_each; 4]).x;
        let quadratic = 0.5 * d.air_density * d.area_cd * r.speed * r.speed;
        let weight_tan = r.mass * r.gravity * r.angle_rad.tan();
        assert!((c * momentum + quadratic - weight_tan).abs() < 1e-9, "{momentum} {quadratic} {weight_tan}");
    }

    proptest! {
        #[test]
        fn drag_vanishes_in_still_relative_air(t in proptest::collection::vec(0.0f64..30.0, 4)) {
            let d = DragModel::from_reference(&reference());
            prop_assert_eq!(d.force(&Vector3::zeros(), &t), Vector3::zeros());
        }

        #[test]
        fn drag_never_does_positive_work_on_the_relative_air(
            vx in -30.0f64..30.0, vy in -30.0f64..30.0, vz in -30.0f64..30.0,
            t in proptest::collection::vec(0.0f64..30.0, 4),
        ) {
            let d = DragModel::from_reference(&reference());
            let v = Vector3::new(vx, vy, vz);
            let f = d.force(&v, &t);
            prop_assert!(f.dot(&v) <= 0.0);
            // Each axis opposes its own component.
            for k in 0..3 {
                prop_assert!(f[k] * v[k] <= 0.0);
            }
        }
    }
}
