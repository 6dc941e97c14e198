//! Motor layouts of a quadcopter frame, as ArduPilot's SITL (`SIM_Frame.cpp`) places them: motor
//! k on servo output k at `angle` from the nose, `diagonal_size` from the centre, spinning so that
//! its reaction torque has the sign of `yaw_factor` (+1 CCW prop → clockwise body torque).

use nalgebra::Vector3;
use serde::{Deserialize, Serialize};

/// The frame's motor arrangement.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum FrameKind {
    /// Quad-X (ArduPilot `x`, FRAME_CLASS 1 / FRAME_TYPE 1).
    #[default]
    X,
    /// Quad-+ (ArduPilot `+` / `quad`, FRAME_TYPE 0).
    Plus,
}

/// One motor: where it is (body FRD, m) and its yaw-torque sign.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MotorGeometry {
    /// Servo output (0-based) that drives it.
    pub servo: usize,
    pub position: Vector3<f64>,
    pub yaw_factor: f64,
}

/// (angle from the nose in degrees, yaw factor) per servo output 1..4, from `SIM_Frame.cpp`.
fn layout(kind: FrameKind) -> [(f64, f64); 4] {
    const CCW: f64 = 1.0;
    const CW: f64 = -1.0;
    match kind {
        FrameKind::X => [(45.0, CCW), (-135.0, CCW), (-45.0, CW), (135.0, CW)],
        FrameKind::Plus => [(90.0, CCW), (-90.0, CCW), (0.0, CW), (180.0, CW)],
    }
}

/// The four motors of `kind` at `arm` metres from the centre.
pub fn motors(kind: FrameKind, arm: f64) -> Vec<MotorGeometry> {
    layout(kind)
        .iter()
        .enumerate()
        .map(|(servo, &(angle, yaw_factor))| {
            let a = angle.to_radians();
            MotorGeometry { servo, position: Vector3::new(a.cos() * arm, a.sin() * arm, 0.0), yaw_factor }
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn layouts_are_balanced_in_position_and_yaw() {
        for kind in [FrameKind::X, FrameKind::Plus] {
            let m = motors(kind, 0.35);
            let centroid: Vector3<f64> = m.iter().map(|m| m.position).sum();
            assert!(centroid.norm() < 1e-12, "{kind:?}");
            assert_eq!(m.iter().map(|m| m.yaw_factor).sum::<f64>(), 0.0);
            assert!(m.iter().all(|m| (m.position.norm() - 0.35).abs() < 1e-12));
        }
    }

    #[test]
    fn quad_x_motor_one_is_front_right_and_ccw() {
        let m = motors(FrameKind::X, 1.0);
        assert!(m[0].position.x > 0.0 && m[0].position.y > 0.0);
        assert_eq!(m[0].yaw_factor, 1.0);
        // Motor 3 (servo 3) front-left, clockwise.
        assert!(m[2].position.x > 0.0 && m[2].position.y < 0.0);
        assert_eq!(m[2].yaw_factor, -1.0);
    }
}
