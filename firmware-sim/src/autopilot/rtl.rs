//! PX4's Return mode for a multicopter (navigator `rtl.cpp` / `rtl_direct.cpp`, PX4 master):
//! climb to the return altitude, fly to home at it, descend to RTL_DESCEND_ALT, land. Heights are
//! above home, m; positions NED relative to the world, m. Pure.

use super::control::{Axis, Target};
use nalgebra::Vector3;

/// The parameters of Return mode, with PX4 master's multicopter defaults (`rc.mc_defaults`:
/// RTL_RETURN_ALT 30, RTL_DESCEND_ALT 10, NAV_ACC_RAD 2; `rtl_params.c`: RTL_MIN_DIST 10,
/// RTL_CONE_ANG 45).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RtlParams {
    pub return_alt: f64,
    pub descend_alt: f64,
    pub min_dist: f64,
    pub cone_deg: f64,
    pub acc_rad: f64,
}

/// `RTL::computeReturnAltitude` (rotary wing, cone enabled): the height above home to return at,
/// from the horizontal distance to home and the current height.
pub fn return_altitude(p: &RtlParams, dist: f64, height: f64) -> f64 {
    let max_alt = p.return_alt;
    let alt = if p.cone_deg <= 0.0 {
        return height.max(max_alt);
    } else if dist <= p.acc_rad {
        2.0 * dist
    } else {
        let mut a = max_alt;
        if dist <= p.min_dist {
            let cone = p.cone_deg.clamp(1.0, 89.0).to_radians();
            a = a.min(dist / cone.tan());
        }
        a.max(2.0 * p.acc_rad)
    };
    // PX4's `constrain(alt, current, max)`: the current height wins when above the maximum.
    if alt < height {
        height
    } else {
        alt.min(max_alt)
    }
}

/// The leg Return mode is flying.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Leg {
    Climb,
    Return,
    Descend,
    Land,
}

/// One Return: its home, its return height and the current leg.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Rtl {
    pub home: Vector3<f64>,
    pub alt: f64,
    pub leg: Leg,
}

/// Within this of a leg's goal the next leg starts, m (the navigator's acceptance radius).
const REACHED: f64 = 0.5;

impl Rtl {
    /// Return mode entered at `pos` for home `home` (the ground point, NED).
    pub fn start(p: &RtlParams, home: Vector3<f64>, pos: Vector3<f64>) -> Self {
        let dist = (pos.xy() - home.xy()).norm();
        let height = home.z - pos.z;
        let alt = return_altitude(p, dist, height);
        Self { home, alt, leg: Leg::Climb }
    }

    /// Advances the leg from the position `pos` and returns the target to fly, with the descent
    /// speed `land_speed` (m/s, down) on the last leg.
    pub fn step(&mut self, p: &RtlParams, pos: Vector3<f64>, land_speed: f64) -> Target {
        let above_home = Vector3::new(self.home.x, self.home.y, self.home.z - self.alt);
        let here_at_alt = Vector3::new(pos.x, pos.y, self.home.z - self.alt);
        let descend_to = Vector3::new(self.home.x, self.home.y, self.home.z - p.descend_alt.min(self.alt));
        let goal = match self.leg {
            Leg::Climb => here_at_alt,
            Leg::Return => above_home,
            Leg::Descend => descend_to,
            Leg::Land => pos,
        };
        if self.leg != Leg::Land && (goal - pos).norm() < REACHED {
            self.leg = match self.leg {
                Leg::Climb => Leg::Return,
                Leg::Return => Leg::Descend,
                _ => Leg::Land,
            };
        }
        match self.leg {
            Leg::Climb => Target::hold(here_at_alt),
            Leg::Return => Target::hold(above_home),
            Leg::Descend => Target::hold(descend_to),
            Leg::Land => {
                let mut t = Target::hold(Vector3::new(self.home.x, self.home.y, pos.z));
                t.axes[2] = Axis { pos: None, vel: Some(land_speed), acc: None };
                t
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const P: RtlParams =
        RtlParams { return_alt: 30.0, descend_alt: 10.0, min_dist: 10.0, cone_deg: 45.0, acc_rad: 2.0 };

    #[test]
    fn return_altitude_follows_the_cone_near_home_and_never_descends_to_return() {
        assert_eq!(return_altitude(&P, 100.0, 10.0), 30.0, "far: RTL_RETURN_ALT");
        assert_eq!(return_altitude(&P, 100.0, 45.0), 45.0, "above it: returns at its height");
        assert!((return_altitude(&P, 8.0, 2.0) - 8.0).abs() < 1e-9, "in the 45° cone: the distance");
        assert_eq!(return_altitude(&P, 8.0, 12.0), 12.0, "never below the current height");
        assert_eq!(return_altitude(&P, 3.0, 0.5), 4.0, "at least 2 NAV_ACC_RAD outside the radius");
        assert_eq!(return_altitude(&P, 1.0, 0.5), 2.0, "inside it: twice the distance");
    }

    #[test]
    fn legs_climb_return_descend_land() {
        let home = Vector3::new(0.0, 0.0, 0.0);
        let mut r = Rtl::start(&P, home, Vector3::new(50.0, 0.0, -10.0));
        assert_eq!(r.alt, 30.0);
        let t = r.step(&P, Vector3::new(50.0, 0.0, -10.0), 0.7);
        assert_eq!((r.leg, t.axes[2].pos), (Leg::Climb, Some(-30.0)));
        r.step(&P, Vector3::new(50.0, 0.0, -30.0), 0.7);
        assert_eq!(r.leg, Leg::Return);
        r.step(&P, Vector3::new(0.0, 0.0, -30.0), 0.7);
        assert_eq!(r.leg, Leg::Descend);
        let t = r.step(&P, Vector3::new(0.0, 0.0, -10.0), 0.7);
        assert_eq!((r.leg, t.axes[2].vel), (Leg::Land, Some(0.7)));
    }
}
