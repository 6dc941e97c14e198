//! Keeping clear of other vehicles: a setpoint filter between the formation force and the
//! limits. Pure. Not in the paper: its bots are points that may pass through each other; real
//! drones may not, and a dead drone hovers where it was (docs/physics.md, "Separation").
//!
//! For every other vehicle j (distance d, unit vector ê from j to us, t̂ = ê turned 90°
//! counter-clockwise, closing speed v_c = −v·ê, gap g = d − d_min):
//! 1. braking: when v_c exceeds the speed that can still be shed in the gap at half the
//!    acceleration limit, v_safe = √(a_max g), all of the requested acceleration towards j is
//!    removed and c (v_c − v_safe) ê is added, c = 4 s⁻¹;
//! 2. within the safety distance d_s = 1.5 d_min (s = clamp((d_s − d)/(d_s − d_min), 0, 1)),
//!    the part of the request towards j is removed in proportion s (all of it at d ≤ d_min)
//!    and a repulsion a_max · s · (ê + ½ t̂) is added: the tangential half makes a drone slide
//!    round a vehicle in its way instead of stopping dead in front of it (both drones of a
//!    pair turn the same way, so they pass on opposite sides).
//!
//! The sum is then limited by [`crate::setpoint::decide`] like any request.

use nalgebra::Vector2;

/// Braking gain on the closing speed inside d_s, s⁻¹.
const CLOSING_GAIN: f64 = 4.0;
/// Tangential share of the repulsion.
const SLIDE: f64 = 0.5;
/// d_s / d_min.
const SAFETY_FACTOR: f64 = 1.5;

/// The safety distance for a minimum separation `d_min`: the filter acts inside it.
pub fn safety_distance(d_min: f64) -> f64 {
    SAFETY_FACTOR * d_min
}

/// Another vehicle: where it is and how it moves (zero for a dead drone's last position).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Other {
    pub pos: Vector2<f64>,
    pub vel: Vector2<f64>,
}

/// `request` (m s⁻², horizontal) filtered for a drone at `pos` moving at `vel`, clear of every
/// vehicle in `others` by `d_min` (m; 0 turns the filter off); `a_max` scales the repulsion.
/// Closing speeds are relative. Others with a non-finite position are ignored.
pub fn filter(
    request: Vector2<f64>,
    pos: Vector2<f64>,
    vel: Vector2<f64>,
    others: &[Other],
    d_min: f64,
    a_max: f64,
) -> Vector2<f64> {
    if d_min <= 0.0 {
        return request;
    }
    let d_s = safety_distance(d_min);
    let mut a = request;
    let mut push = Vector2::zeros();
    for o in others.iter().filter(|o| o.pos.iter().all(|c| c.is_finite())) {
        let r = pos - o.pos;
        let d = r.norm();
        // Exactly on top of each other: any fixed direction beats none.
        let e = if d > 1e-9 { r / d } else { Vector2::new(1.0, 0.0) };
        let rel = if o.vel.iter().all(|c| c.is_finite()) { vel - o.vel } else { vel };
        let closing = -rel.dot(&e);
        let v_safe = (a_max * (d - d_min).max(0.0)).sqrt();
        let braking = closing > v_safe;
        if d >= d_s && !braking {
            continue;
        }
        let s = ((d_s - d) / (d_s - d_min)).clamp(0.0, 1.0);
        let share = if braking { 1.0 } else { s };
        let towards = -a.dot(&e);
        if towards > 0.0 {
            a += share * towards * e;
        }
        let t = Vector2::new(-e.y, e.x);
        push += a_max * s * (e + SLIDE * t);
        if braking {
            push += CLOSING_GAIN * (closing - v_safe) * e;
        }
    }
    a + push
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn v(x: f64, y: f64) -> Vector2<f64> {
        Vector2::new(x, y)
    }

    fn at(pos: Vector2<f64>) -> Other {
        Other { pos, vel: v(0.0, 0.0) }
    }

    #[test]
    fn beyond_the_safety_distance_nothing_changes() {
        let a = filter(v(0.3, -0.2), v(0.0, 0.0), v(1.0, 0.0), &[at(v(3.01, 0.0)), at(v(0.0, -5.0))], 2.0, 3.0);
        assert_eq!(a, v(0.3, -0.2));
        assert_eq!(filter(v(0.3, 0.0), v(0.0, 0.0), v(0.0, 0.0), &[at(v(0.5, 0.0))], 0.0, 3.0), v(0.3, 0.0));
    }

    #[test]
    fn at_the_minimum_separation_nothing_pushes_towards_the_other() {
        // Asked to accelerate straight at a vehicle 2 m ahead (east): the result points away.
        let a = filter(v(0.0, 3.0), v(0.0, 0.0), v(0.0, 0.0), &[at(v(0.0, 2.0))], 2.0, 3.0);
        assert!(a.y < 0.0, "{a:?}");
        assert!(a.x.abs() > 0.0, "the tangential slide");
    }

    #[test]
    fn nan_obstacles_are_ignored() {
        assert_eq!(filter(v(0.1, 0.0), v(0.0, 0.0), v(0.0, 0.0), &[at(v(f64::NAN, 0.0))], 2.0, 3.0), v(0.1, 0.0));
    }

    /// A drone pulled towards a goal behind a hovering obstacle, flown as a double integrator
    /// with an acceleration limit and a first-order autopilot lag: it never comes closer than
    /// d_min and still gets past.
    #[test]
    fn a_drone_goes_round_an_obstacle_in_its_way_and_keeps_clear() {
        let (d_min, a_max, dt, tau) = (2.0, 3.0, 0.02, 0.2);
        let obstacle = v(10.0, 0.0);
        let goal = v(20.0, 0.05);
        let (mut p, mut vel, mut acc) = (v(0.0, 0.0), v(0.0, 0.0), v(0.0, 0.0));
        let mut closest = f64::INFINITY;
        for _ in 0..(60.0 / dt) as usize {
            // A position loop like the formation force near its slot: k (goal − p) − c v.
            let want = 0.4 * (goal - p) - 1.2 * vel;
            let mut cmd = filter(want, p, vel, &[at(obstacle)], d_min, a_max);
            if cmd.norm() > a_max {
                cmd *= a_max / cmd.norm();
            }
            acc += (cmd - acc) * (dt / tau);
            vel += acc * dt;
            p += vel * dt;
            closest = closest.min((p - obstacle).norm());
        }
        assert!(closest >= 0.9 * d_min, "closest approach {closest} m");
        assert!((p - goal).norm() < 1.0, "stuck at {p:?}");
    }

    /// Two drones swapping places head-on, each filtering against the other: they pass on
    /// opposite sides, never closer than d_min (within the lag's 10 %).
    #[test]
    fn two_drones_swapping_places_pass_each_other() {
        let (d_min, a_max, dt, tau) = (2.0, 3.0, 0.02, 0.2);
        let goals = [v(10.0, 0.0), v(0.0, 0.0)];
        let (mut p, mut vel, mut acc) = ([v(0.0, 0.0), v(10.0, 0.0)], [v(0.0, 0.0); 2], [v(0.0, 0.0); 2]);
        let mut closest = f64::INFINITY;
        for _ in 0..(60.0 / dt) as usize {
            let cmds: Vec<Vector2<f64>> = (0..2)
                .map(|i| {
                    let want = 0.4 * (goals[i] - p[i]) - 1.2 * vel[i];
                    let c = filter(want, p[i], vel[i], &[Other { pos: p[1 - i], vel: vel[1 - i] }], d_min, a_max);
                    if c.norm() > a_max {
                        c * (a_max / c.norm())
                    } else {
                        c
                    }
                })
                .collect();
            for i in 0..2 {
                acc[i] += (cmds[i] - acc[i]) * (dt / tau);
                vel[i] += acc[i] * dt;
                p[i] += vel[i] * dt;
            }
            closest = closest.min((p[0] - p[1]).norm());
        }
        assert!(closest >= 0.9 * d_min, "closest approach {closest} m");
        assert!((p[0] - goals[0]).norm() < 1.0 && (p[1] - goals[1]).norm() < 1.0, "stuck at {p:?}");
    }

    proptest! {
        /// Inside d_min, the filtered request never has a component towards the only other
        /// vehicle, whatever was asked.
        #[test]
        fn inside_the_minimum_no_component_points_at_the_other(
            ax in -10.0f64..10.0, ay in -10.0f64..10.0, ang in 0.0f64..std::f64::consts::TAU, d in 0.0f64..2.0,
            vx in -5.0f64..5.0, vy in -5.0f64..5.0,
        ) {
            let q = v(d * ang.cos(), d * ang.sin());
            let a = filter(v(ax, ay), v(0.0, 0.0), v(vx, vy), &[at(q)], 2.0, 3.0);
            if d > 1e-6 {
                prop_assert!(a.dot(&(q / d)) <= 1e-9, "{a:?} towards {q:?}");
            }
        }
    }
}
