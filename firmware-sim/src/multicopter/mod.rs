//! A 6-DoF multicopter: a rigid quad-X or quad-+ body driven by four motors from PWM, with body
//! drag relative to the local wind, ground contact and an IMU. Pure: `step(dt, pwm, wind)`.
//!
//! The airframe defaults are ArduPilot SITL's own quad (`SIM_Frame.cpp`, `SIM_Motor.cpp`): 3 kg,
//! motors 0.35 m from the centre, hover at 39 % thrust, MOT_THST_EXPO 0.65, PWM 1000–2000 with
//! spin 0.15–0.95, inertia from "half the mass on a ring", drag split from the 15.08 m/s / 45°
//! reference test. Axes: world NED, body FRD, attitude body → NED.

pub mod drag;
pub mod frame;
pub mod ground;
pub mod imu;
pub mod motor;

use nalgebra::{Matrix3, UnitQuaternion, Vector3};
use serde::{Deserialize, Serialize};

pub use drag::DragModel;
pub use frame::{FrameKind, MotorGeometry};
pub use imu::{Imu, ImuParams, ImuSample};
pub use motor::MotorModel;

/// Standard gravity, m/s².
pub const GRAVITY: f64 = 9.80665;

/// The airframe (ArduPilot `SIM_Frame` names in brackets).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct MulticopterParams {
    pub frame: FrameKind,
    /// Mass, kg [mass].
    pub mass: f64,
    /// Motor distance from the centre, m [diagonal_size].
    pub diagonal_size: f64,
    /// Thrust fraction of full at hover [hoverThrOut].
    pub hover_throttle: f64,
    /// Thrust curve expo [propExpo = MOT_THST_EXPO].
    pub thrust_expo: f64,
    /// PWM range and spin limits [pwmMin, pwmMax, spin_min, spin_max].
    pub pwm_min: f64,
    pub pwm_max: f64,
    pub spin_min: f64,
    pub spin_max: f64,
    /// First-order motor lag, s (ArduPilot's SITL has a slew limit of 150 /s instead).
    pub motor_tau: f64,
    /// Hover current and voltage of the reference test, A and V [refCurrent, refVoltage].
    pub ref_current: f64,
    pub ref_voltage: f64,
    /// Reference test: level flight at `ref_speed` m/s leaning `ref_angle_deg` [refSpd, refAngle].
    pub ref_speed: f64,
    pub ref_angle_deg: f64,
    /// Total rotor disc area, m² [disc_area].
    pub disc_area: f64,
    /// Momentum drag coefficient [mdrag_coef].
    pub momentum_drag_coef: f64,
    /// Rotational air resistance: terminal rate scale, deg/s; 0 = none [refRotRate].
    pub ref_rot_rate_deg: f64,
    /// Principal moments of inertia, kg m²; none = ArduPilot's estimate from mass and size.
    pub inertia: Option<[f64; 3]>,
    /// Air density, kg/m³ (ISA at ArduPilot's reference altitude, 593 m).
    pub air_density: f64,
}

impl Default for MulticopterParams {
    fn default() -> Self {
        Self {
            frame: FrameKind::X,
            mass: 3.0,
            diagonal_size: 0.35,
            hover_throttle: 0.39,
            thrust_expo: 0.65,
            pwm_min: 1000.0,
            pwm_max: 2000.0,
            spin_min: 0.15,
            spin_max: 0.95,
            motor_tau: 0.01,
            ref_current: 29.3,
            ref_voltage: 12.09,
            ref_speed: 15.08,
            ref_angle_deg: 45.0,
            disc_area: 0.385,
            momentum_drag_coef: 0.2,
            ref_rot_rate_deg: 120.0,
            inertia: None,
            air_density: 1.1567,
        }
    }
}

/// A parameter that failed validation.
#[derive(Debug, thiserror::Error, PartialEq)]
#[error("multicopter.{what} = {got}: must be {rule}")]
pub struct ParamError {
    pub what: &'static str,
    pub rule: &'static str,
    pub got: f64,
}

impl MulticopterParams {
    /// Checks every range once.
    pub fn validate(&self) -> Result<(), ParamError> {
        let check = |what, ok: bool, got: f64, rule| {
            if ok && got.is_finite() {
                Ok(())
            } else {
                Err(ParamError { what, rule, got })
            }
        };
        let positive = |what, v: f64| check(what, v > 0.0, v, "finite and > 0");
        positive("mass", self.mass)?;
        positive("diagonal_size", self.diagonal_size)?;
        check(
            "hover_throttle",
            self.hover_throttle > 0.0 && self.hover_throttle < 1.0,
            self.hover_throttle,
            "in (0, 1)",
        )?;
        check("thrust_expo", (0.0..1.0).contains(&self.thrust_expo), self.thrust_expo, "in [0, 1)")?;
        check("pwm_max", self.pwm_max > self.pwm_min, self.pwm_max, "> pwm_min")?;
        check("pwm_min", self.pwm_min >= 0.0, self.pwm_min, "≥ 0")?;
        check("spin_min", self.spin_min >= 0.0 && self.spin_min < self.spin_max, self.spin_min, "in [0, spin_max)")?;
        check("spin_max", self.spin_max <= 1.0, self.spin_max, "≤ 1")?;
        check("motor_tau", self.motor_tau >= 0.0, self.motor_tau, "finite and ≥ 0")?;
        for (what, v) in [
            ("ref_current", self.ref_current),
            ("ref_voltage", self.ref_voltage),
            ("ref_speed", self.ref_speed),
            ("disc_area", self.disc_area),
            ("air_density", self.air_density),
        ] {
            positive(what, v)?;
        }
        check(
            "ref_angle_deg",
            self.ref_angle_deg > 0.0 && self.ref_angle_deg < 90.0,
            self.ref_angle_deg,
            "in (0, 90)",
        )?;
        check("momentum_drag_coef", self.momentum_drag_coef >= 0.0, self.momentum_drag_coef, "finite and ≥ 0")?;
        check("ref_rot_rate_deg", self.ref_rot_rate_deg >= 0.0, self.ref_rot_rate_deg, "finite and ≥ 0")?;
        if let Some(i) = self.inertia {
            for v in i {
                positive("inertia", v)?;
            }
        }
        Ok(())
    }

    /// Principal moments of inertia: given, or ArduPilot's "half the mass on a ring of radius d/2".
    pub fn moments_of_inertia(&self) -> Vector3<f64> {
        match self.inertia {
            Some(i) => Vector3::from(i),
            None => {
                let r2 = (self.diagonal_size * 0.5).powi(2);
                Vector3::new(self.mass * 0.25 * r2, self.mass * 0.25 * r2, self.mass * 0.5 * r2)
            }
        }
    }

    /// The per-motor model, derived as ArduPilot's `Frame::init` does: the hover outflow
    /// velocity from hover power 2P/T, the effective disc area from momentum theory at hover, and
    /// the full-command outflow so that hover is at `hover_throttle` of full thrust.
    pub fn motor_model(&self) -> MotorModel {
        let hover_thrust = self.mass * GRAVITY;
        let hover_velocity_out = 2.0 * self.ref_current * self.ref_voltage / hover_thrust;
        let effective_disc_area = hover_thrust / (0.5 * self.air_density * hover_velocity_out.powi(2));
        let range = self.pwm_max - self.pwm_min;
        MotorModel {
            pwm_thrust_min: self.pwm_min + self.spin_min * range,
            pwm_thrust_max: self.pwm_min + self.spin_max * range,
            expo: self.thrust_expo,
            velocity_max: hover_velocity_out / self.hover_throttle.sqrt(),
            effective_area: effective_disc_area / 4.0,
            air_density: self.air_density,
            tau: self.motor_tau,
        }
    }

    /// The drag model from the reference test.
    pub fn drag_model(&self) -> DragModel {
        DragModel::from_reference(&drag::DragReference {
            mass: self.mass,
            gravity: GRAVITY,
            speed: self.ref_speed,
            angle_rad: self.ref_angle_deg.to_radians(),
            air_density: self.air_density,
            disc_area: self.disc_area,
            momentum_coef: self.momentum_drag_coef,
            motors: 4,
        })
    }
}

/// The rigid body's state.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RigidState {
    /// Position NED, m.
    pub position: Vector3<f64>,
    /// Velocity NED, m/s.
    pub velocity: Vector3<f64>,
    /// Attitude, body FRD → NED.
    pub attitude: UnitQuaternion<f64>,
    /// Angular rate, body, rad/s.
    pub rate: Vector3<f64>,
}

/// One multicopter.
#[derive(Clone, Debug)]
pub struct Multicopter {
    mass: f64,
    motors: Vec<MotorGeometry>,
    motor: MotorModel,
    drag: DragModel,
    inertia: Vector3<f64>,
    /// Rotational air resistance, 1/s.
    rot_damping: f64,
    /// Yaw torque per newton of thrust per unit command, m.
    yaw_scale: f64,
    state: RigidState,
    /// Lagged motor commands in [0, 1].
    commands: [f64; 4],
    thrusts: [f64; 4],
    /// Specific force in body axes, m/s², after the last step.
    specific_force: Vector3<f64>,
    landed: bool,
}

impl Multicopter {
    /// A vehicle at rest on the ground at `position` (its z is taken as is) with heading `yaw`.
    pub fn new(params: &MulticopterParams, position: Vector3<f64>, yaw: f64) -> Result<Self, ParamError> {
        params.validate()?;
        let rot_damping =
            if params.ref_rot_rate_deg > 0.0 { 400f64.to_radians() / params.ref_rot_rate_deg } else { 0.0 };
        let attitude = UnitQuaternion::from_euler_angles(0.0, 0.0, yaw);
        Ok(Self {
            mass: params.mass,
            motors: frame::motors(params.frame, params.diagonal_size),
            motor: params.motor_model(),
            drag: params.drag_model(),
            inertia: params.moments_of_inertia(),
            rot_damping,
            yaw_scale: 0.05 * params.diagonal_size,
            state: RigidState { position, velocity: Vector3::zeros(), attitude, rate: Vector3::zeros() },
            commands: [0.0; 4],
            thrusts: [0.0; 4],
            specific_force: attitude.inverse_transform_vector(&Vector3::new(0.0, 0.0, -GRAVITY)),
            landed: position.z >= 0.0,
        })
    }

    /// Puts the vehicle back at rest at `position`, heading `yaw`, motors stopped.
    pub fn reset(&mut self, position: Vector3<f64>, yaw: f64) {
        let attitude = UnitQuaternion::from_euler_angles(0.0, 0.0, yaw);
        self.state = RigidState { position, velocity: Vector3::zeros(), attitude, rate: Vector3::zeros() };
        self.commands = [0.0; 4];
        self.thrusts = [0.0; 4];
        self.specific_force = attitude.inverse_transform_vector(&Vector3::new(0.0, 0.0, -GRAVITY));
        self.landed = position.z >= 0.0;
    }

    /// Sets the state directly (tests, and starting in the air).
    pub fn set_state(&mut self, state: RigidState) {
        self.state = state;
        self.landed = false;
    }

    /// Settles the motors at the steady command of `pwm` (no lag transient), e.g. hovering.
    pub fn settle_motors(&mut self, pwm: &[u16]) {
        for (k, m) in self.motors.iter().enumerate() {
            self.commands[k] = self.motor.command(pwm.get(m.servo).copied().unwrap_or(0) as f64);
        }
    }

    pub fn state(&self) -> &RigidState {
        &self.state
    }

    /// Specific force in body axes, m/s² (the accelerometer's truth).
    pub fn specific_force(&self) -> Vector3<f64> {
        self.specific_force
    }

    /// Each motor's thrust after the last step, N.
    pub fn thrusts(&self) -> &[f64; 4] {
        &self.thrusts
    }

    /// The rotor thrust's acceleration in NED, m/s² (without drag and gravity).
    pub fn thrust_acceleration(&self) -> Vector3<f64> {
        let total: f64 = self.thrusts.iter().sum();
        self.state.attitude * Vector3::new(0.0, 0.0, -total / self.mass)
    }

    pub fn landed(&self) -> bool {
        self.landed
    }

    pub fn mass(&self) -> f64 {
        self.mass
    }

    pub fn motor_model(&self) -> &MotorModel {
        &self.motor
    }

    /// The PWM at which the four motors together carry the weight in still air.
    pub fn hover_pwm(&self) -> f64 {
        let full = self.motor.thrust(1.0, 0.0) * 4.0;
        self.motor.pwm_for_command(self.motor.command_for_fraction(self.mass * GRAVITY / full))
    }

    /// Body force (N) and torque (N m) at the current state and commands, with `wind` NED (m/s).
    pub fn wrench(&mut self, wind: &Vector3<f64>) -> (Vector3<f64>, Vector3<f64>) {
        let s = &self.state;
        let v_air = s.attitude.inverse_transform_vector(&(s.velocity - wind));
        let mut force = Vector3::zeros();
        let mut torque = Vector3::zeros();
        for (k, m) in self.motors.iter().enumerate() {
            // Thrust along body −z; the inflow is the air coming down through the disc.
            let t = self.motor.thrust(self.commands[k], -v_air.z);
            self.thrusts[k] = t;
            let f = Vector3::new(0.0, 0.0, -t);
            force += f;
            torque +=
                m.position.cross(&f) + Vector3::new(0.0, 0.0, m.yaw_factor * self.yaw_scale * self.commands[k] * t);
        }
        force += self.drag.force(&v_air, &self.thrusts);
        (force, torque)
    }

    /// Advances by `dt` with servo outputs `pwm` (µs; output k drives motor k) in `wind` (NED, m/s,
    /// the air's velocity at the vehicle).
    pub fn step(&mut self, dt: f64, pwm: &[u16], wind: &Vector3<f64>) {
        for (k, m) in self.motors.iter().enumerate() {
            let target = self.motor.command(pwm.get(m.servo).copied().unwrap_or(0) as f64);
            self.commands[k] = self.motor.lag(self.commands[k], target, dt);
        }
        let (force, torque) = self.wrench(wind);
        let was_landed = self.landed;
        let s = &mut self.state;
        let before = s.position;
        let i = Matrix3::from_diagonal(&self.inertia);
        let gyroscopic = s.rate.cross(&(i * s.rate));
        let angular_acc = (torque - gyroscopic).component_div(&self.inertia) - s.rate * self.rot_damping;
        s.rate += angular_acc * dt;
        s.attitude *= UnitQuaternion::from_scaled_axis(s.rate * dt);
        let specific = force / self.mass;
        let acc = s.attitude * specific + Vector3::new(0.0, 0.0, GRAVITY);
        s.velocity += acc * dt;
        s.position += s.velocity * dt;
        self.landed = ground::contact(&mut s.position, &mut s.velocity, &mut s.attitude, &mut s.rate);
        if self.landed && was_landed {
            // Static friction: a vehicle resting on the ground does not slide.
            s.position.x = before.x;
            s.position.y = before.y;
        }
        self.specific_force =
            if self.landed { s.attitude.inverse_transform_vector(&Vector3::new(0.0, 0.0, -GRAVITY)) } else { specific };
    }
}

#[cfg(test)]
mod tests;
