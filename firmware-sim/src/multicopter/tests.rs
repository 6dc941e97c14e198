//! Unit and property tests of the 6-DoF multicopter.

use super::*;
use proptest::prelude::*;

fn quad(frame: FrameKind) -> Multicopter {
    Multicopter::new(&MulticopterParams { frame, ..Default::default() }, Vector3::new(0.0, 0.0, -10.0), 0.0).unwrap()
}

/// Motors that hold whatever command they are given (an infinite lag), so that tests can fly
/// exact commands rather than whole-microsecond PWM.
fn held(frame: FrameKind) -> Multicopter {
    let p = MulticopterParams { frame, motor_tau: f64::MAX, ..Default::default() };
    Multicopter::new(&p, Vector3::new(0.0, 0.0, -10.0), 0.0).unwrap()
}

fn hover_command(q: &Multicopter) -> f64 {
    q.motor.command(q.hover_pwm())
}

/// A vehicle in the air at rest, motors settled at `commands`.
fn airborne(frame: FrameKind, commands: [f64; 4]) -> Multicopter {
    let mut q = held(frame);
    q.set_state(RigidState {
        position: Vector3::new(0.0, 0.0, -10.0),
        velocity: Vector3::zeros(),
        attitude: UnitQuaternion::identity(),
        rate: Vector3::zeros(),
    });
    q.commands = commands;
    q
}

fn pwm_of(q: &Multicopter, c: [f64; 4]) -> [u16; 4] {
    c.map(|c| q.motor.pwm_for_command(c).round() as u16)
}

#[test]
fn hover_pwm_balances_gravity() {
    for frame in [FrameKind::X, FrameKind::Plus] {
        let c = hover_command(&quad(frame));
        let mut q = airborne(frame, [c; 4]);
        let (force, torque) = q.wrench(&Vector3::zeros());
        assert!((force.z + q.mass() * GRAVITY).abs() < 1e-9, "{frame:?}: {force}");
        assert!(force.xy().norm() < 1e-12 && torque.norm() < 1e-12, "{frame:?}: {force} {torque}");
    }
    // ArduPilot's quad hovers at 39 % thrust: command 0.551, PWM ≈ 1590.7.
    let q = quad(FrameKind::X);
    assert!((q.hover_pwm() - 1590.7).abs() < 0.1, "{}", q.hover_pwm());
}

#[test]
fn the_weight_lies_between_the_thrusts_of_the_two_whole_microsecond_pwms_around_hover() {
    let q = quad(FrameKind::X);
    let m = q.motor;
    let total = |pwm: f64| 4.0 * m.thrust(m.command(pwm), 0.0);
    let w = q.mass() * GRAVITY;
    assert!(total(q.hover_pwm().floor()) < w && w < total(q.hover_pwm().ceil()));
    // One microsecond is about 0.34 % of the weight.
    assert!((total(q.hover_pwm().ceil()) - total(q.hover_pwm().floor())) / w < 0.004);
}

#[test]
fn at_the_integer_hover_pwm_the_vehicle_drifts_only_slowly() {
    let mut q = quad(FrameKind::X);
    let pwm = [q.hover_pwm().round() as u16; 4];
    q.set_state(RigidState { position: Vector3::new(0.0, 0.0, -10.0), ..*q.state() });
    q.settle_motors(&pwm);
    for _ in 0..6000 {
        q.step(1.0 / 1200.0, &pwm, &Vector3::zeros());
    }
    let s = q.state();
    // Measured: 0.10 m up and 0.033 m/s after 5 s; inflow and momentum drag bound the climb.
    assert!((s.position.z + 10.0).abs() < 0.2 && s.velocity.norm() < 0.05, "{s:?}");
    assert!(s.position.xy().norm() < 1e-9);
}

/// Commands (a, b) for the CCW pair and the CW pair with the same total thrust as hover.
fn yaw_pair(q: &Multicopter, delta: f64) -> (f64, f64) {
    let m = q.motor;
    let hover_fraction = m.thrust(hover_command(q), 0.0) / m.thrust(1.0, 0.0);
    let a = hover_command(q) + delta;
    let fa = m.thrust(a, 0.0) / m.thrust(1.0, 0.0);
    (a, m.command_for_fraction(2.0 * hover_fraction - fa))
}

#[test]
fn a_pure_yaw_torque_spins_without_translating() {
    for frame in [FrameKind::X, FrameKind::Plus] {
        let probe = quad(frame);
        let (a, b) = yaw_pair(&probe, 0.1);
        // Servos 1, 2 are the CCW props in both layouts.
        let c = [a, a, b, b];
        let mut q = airborne(frame, c);
        let pwm_exact: Vec<f64> = c.iter().map(|&c| q.motor.pwm_for_command(c)).collect();
        for _ in 0..1200 {
            let (force, torque) = q.wrench(&Vector3::zeros());
            assert!(force.xy().norm() < 1e-9 && (force.z + q.mass() * GRAVITY).abs() < 1e-9);
            assert!(torque.x.abs() < 1e-12 && torque.y.abs() < 1e-12 && torque.z > 0.0);
            q.step(1.0 / 1200.0, &[0; 4], &Vector3::zeros());
        }
        let s = q.state();
        let (roll, pitch, yaw) = s.attitude.euler_angles();
        assert!(s.rate.z > 0.5, "{frame:?}: yaw rate {}", s.rate.z);
        assert!(yaw > 0.1 && roll.abs() < 1e-9 && pitch.abs() < 1e-9, "{frame:?}: {roll} {pitch} {yaw}");
        assert!((s.position - Vector3::new(0.0, 0.0, -10.0)).norm() < 1e-3, "{frame:?}: {}", s.position);
        assert!(pwm_exact.iter().all(|p| (1150.0..1950.0).contains(p)));
    }
}

#[test]
fn more_thrust_on_the_right_rolls_left_and_more_at_the_front_pitches_up() {
    let h = hover_command(&quad(FrameKind::X));
    // X: servo 1 front-right, 2 back-left, 3 front-left, 4 back-right.
    let mut q = airborne(FrameKind::X, [h + 0.05, h, h, h + 0.05]);
    let (_, torque) = q.wrench(&Vector3::zeros());
    assert!(torque.x < 0.0 && torque.y.abs() < 1e-9, "{torque}");
    let mut q = airborne(FrameKind::X, [h + 0.05, h, h + 0.05, h]);
    let (_, torque) = q.wrench(&Vector3::zeros());
    assert!(torque.y > 0.0 && torque.x.abs() < 1e-9, "{torque}");
    // +: servo 1 right, 2 left, 3 front, 4 back.
    let mut q = airborne(FrameKind::Plus, [h + 0.05, h, h, h]);
    let (_, torque) = q.wrench(&Vector3::zeros());
    assert!(torque.x < 0.0 && torque.y.abs() < 1e-9, "{torque}");
}

#[test]
fn drag_vanishes_when_the_air_moves_with_the_vehicle() {
    let h = hover_command(&quad(FrameKind::X));
    let wind = Vector3::new(4.0, -3.0, 0.0);
    let mut q = airborne(FrameKind::X, [h; 4]);
    q.state.velocity = wind;
    for _ in 0..1200 {
        q.step(1.0 / 1200.0, &[0; 4], &wind);
    }
    let s = q.state();
    assert!((s.velocity - wind).norm() < 1e-9, "{}", s.velocity);
    // The same vehicle at rest in that wind is pushed downwind.
    let mut q = airborne(FrameKind::X, [h; 4]);
    let (force, _) = q.wrench(&wind);
    assert!(force.xy().dot(&wind.xy()) > 0.0, "{force}");
}

#[test]
fn in_free_fall_the_accelerometer_reads_zero_and_at_rest_minus_g() {
    let mut q = airborne(FrameKind::X, [0.0; 4]);
    for _ in 0..120 {
        q.step(1.0 / 1200.0, &[1000; 4], &Vector3::zeros());
    }
    // Only the body's own drag at 1 m/s (about 0.03 m/s²).
    assert!(q.specific_force().xy().norm() < 1e-12 && q.specific_force().z.abs() < 0.05, "{}", q.specific_force());
    assert!((q.state().velocity.z - 0.1 * GRAVITY).abs() < 0.01);
    let mut q = Multicopter::new(&MulticopterParams::default(), Vector3::zeros(), 1.0).unwrap();
    for _ in 0..1200 {
        q.step(1.0 / 1200.0, &[1300; 4], &Vector3::new(3.0, 0.0, 0.0));
    }
    assert!(q.landed());
    assert_eq!(q.state().position, Vector3::zeros());
    assert!((q.specific_force() - Vector3::new(0.0, 0.0, -GRAVITY)).norm() < 1e-12);
}

#[test]
fn full_throttle_takes_off_from_the_ground() {
    let mut q = Multicopter::new(&MulticopterParams::default(), Vector3::zeros(), 0.0).unwrap();
    for _ in 0..1200 {
        q.step(1.0 / 1200.0, &[1800; 4], &Vector3::zeros());
    }
    assert!(!q.landed() && q.state().position.z < -1.0, "{:?}", q.state());
}

#[test]
fn parameters_are_validated() {
    let bad = MulticopterParams { mass: -1.0, ..Default::default() };
    assert_eq!(bad.validate().unwrap_err().what, "mass");
    let bad = MulticopterParams { hover_throttle: 1.5, ..Default::default() };
    assert!(Multicopter::new(&bad, Vector3::zeros(), 0.0).is_err());
    let i = MulticopterParams::default().moments_of_inertia();
    assert!((i.x - 3.0 * 0.25 * 0.175f64.powi(2)).abs() < 1e-12 && (i.z - 2.0 * i.x).abs() < 1e-12);
}

proptest! {
    #[test]
    fn drag_vanishes_for_any_common_velocity_and_attitude(
        vx in -15.0f64..15.0, vy in -15.0f64..15.0, roll in -0.5f64..0.5, pitch in -0.5f64..0.5, yaw in -3.0f64..3.0,
    ) {
        let h = hover_command(&quad(FrameKind::X));
        let mut q = airborne(FrameKind::X, [h; 4]);
        let v = Vector3::new(vx, vy, 0.0);
        q.state.velocity = v;
        q.state.attitude = UnitQuaternion::from_euler_angles(roll, pitch, yaw);
        let (force, _) = q.wrench(&v);
        // Only thrust remains: along body −z, the same as in still air at rest.
        prop_assert!(force.xy().norm() < 1e-9);
        prop_assert!((force.z + q.mass() * GRAVITY).abs() < 1e-9);
    }

    #[test]
    fn yaw_differential_never_translates_horizontally_or_tilts(delta in -0.2f64..0.2) {
        let probe = quad(FrameKind::X);
        let (a, b) = yaw_pair(&probe, delta);
        let c = [a, a, b, b];
        let mut q = airborne(FrameKind::X, c);
        for _ in 0..600 {
            q.step(1.0 / 1200.0, &[0; 4], &Vector3::zeros());
        }
        let (roll, pitch, _) = q.state().attitude.euler_angles();
        prop_assert!(q.state().position.xy().norm() < 1e-9);
        prop_assert!(roll.abs() < 1e-9 && pitch.abs() < 1e-9);
        prop_assert!(q.state().rate.z * delta >= 0.0);
    }

    #[test]
    fn never_below_ground_and_the_attitude_stays_unit(
        pwms in proptest::collection::vec(proptest::array::uniform4(1000u16..2000), 1..40),
        wn in -10.0f64..10.0, we in -10.0f64..10.0,
    ) {
        let mut q = Multicopter::new(&MulticopterParams::default(), Vector3::zeros(), 0.3).unwrap();
        for pwm in &pwms {
            for _ in 0..30 {
                q.step(1.0 / 400.0, pwm, &Vector3::new(wn, we, 0.0));
                prop_assert!(q.state().position.z <= 0.0);
                prop_assert!((q.state().attitude.quaternion().norm() - 1.0).abs() < 1e-9);
                prop_assert!(q.state().position.iter().all(|x| x.is_finite()));
            }
        }
    }
}

#[test]
fn pwm_helper_rounds_into_the_thrust_range() {
    let q = quad(FrameKind::X);
    let p = pwm_of(&q, [0.0, 0.5, 1.0, hover_command(&q)]);
    assert_eq!(p, [1150, 1550, 1950, 1591]);
}
