//! Ground contact: a flat ground at NED z = 0 that stops a vehicle moving into it and holds it
//! level (yaw kept), as ArduPilot's SITL does for a landed copter.

use nalgebra::{UnitQuaternion, Vector3};

/// Whether the body is on or below the ground and not lifting off; if so, puts it on the ground
/// at rest, level, with its yaw kept.
pub fn contact(
    position: &mut Vector3<f64>,
    velocity: &mut Vector3<f64>,
    attitude: &mut UnitQuaternion<f64>,
    rate: &mut Vector3<f64>,
) -> bool {
    if position.z < 0.0 || (position.z == 0.0 && velocity.z < 0.0) {
        return false;
    }
    position.z = 0.0;
    *velocity = Vector3::zeros();
    *rate = Vector3::zeros();
    let (_, _, yaw) = attitude.euler_angles();
    *attitude = UnitQuaternion::from_euler_angles(0.0, 0.0, yaw);
    true
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_body_below_ground_is_put_on_it_level_with_its_yaw() {
        let mut p = Vector3::new(1.0, 2.0, 0.3);
        let mut v = Vector3::new(1.0, 0.0, 2.0);
        let mut q = UnitQuaternion::from_euler_angles(0.2, -0.1, 1.0);
        let mut w = Vector3::new(0.5, 0.0, 0.1);
        assert!(contact(&mut p, &mut v, &mut q, &mut w));
        assert_eq!(p, Vector3::new(1.0, 2.0, 0.0));
        assert_eq!(v, Vector3::zeros());
        let (r, pi, y) = q.euler_angles();
        assert!(r.abs() < 1e-12 && pi.abs() < 1e-12 && (y - 1.0).abs() < 1e-12);
    }

    #[test]
    fn a_body_in_the_air_or_lifting_off_is_free() {
        let (mut q, mut w) = (UnitQuaternion::identity(), Vector3::zeros());
        let mut v = Vector3::new(0.0, 0.0, 1.0);
        assert!(!contact(&mut Vector3::new(0.0, 0.0, -0.1), &mut v, &mut q, &mut w));
        let mut v = Vector3::new(0.0, 0.0, -0.5);
        assert!(!contact(&mut Vector3::zeros(), &mut v, &mut q, &mut w));
        assert_eq!(v.z, -0.5);
    }
}
