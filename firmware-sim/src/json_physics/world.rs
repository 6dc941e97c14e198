//! The shared world of `json-physics`: N 6-DoF multicopters in one wind field on one clock.
//! Pure: the lock-step hands it a frame's PWM and step; it answers each instance with its state.
//! Positions are NED from one world origin (every SITL gets the same `--home`), vehicles spawn
//! on a grid; each instance's timestamps count from when it (re)joined, so a restarted SITL sees
//! its physics time start near zero while the world's clock runs on.

use super::config::JsonPhysicsConfig;
use super::protocol::{ImuFields, State};
use crate::multicopter::{Imu, Multicopter, GRAVITY};
use crate::sim::truth::VehicleTruth;
use crate::wind::WindField;
use nalgebra::Vector3;
use serde::Serialize;
use stencil::formation::Point;

struct Vehicle {
    body: Multicopter,
    imu: Imu,
    spawn: Vector3<f64>,
    /// World time at which this instance (re)joined: its timestamps count from here.
    epoch: f64,
    pwm: Vec<u16>,
}

/// One vehicle in a ground-truth sample: the point-mass simulators' fields plus attitude and motors.
#[derive(Clone, Debug, Serialize)]
pub struct MulticopterTruth {
    #[serde(flatten)]
    pub common: VehicleTruth,
    /// Roll, pitch, yaw, rad.
    pub att: [f64; 3],
    /// Body rates, rad/s.
    pub rate: [f64; 3],
    /// Total rotor thrust, N.
    pub thrust: f64,
    /// Motor PWM (outputs 1..4), µs.
    pub pwm: [u16; 4],
}

/// The world.
pub struct World {
    time: f64,
    max_step: f64,
    vehicles: Vec<Vehicle>,
    wind: Box<dyn WindField>,
    points: Vec<Point<2>>,
    winds: Vec<Point<2>>,
}

/// A motor output above this (µs) counts as armed in the ground truth: ArduCopter idles armed
/// motors at MOT_SPIN_ARM (1100 µs with the defaults) and sends 1000 when disarmed.
pub const ARMED_PWM: u16 = 1050;

impl World {
    /// From a validated configuration and its wind field.
    pub fn new(cfg: &JsonPhysicsConfig, wind: Box<dyn WindField>) -> Result<Self, crate::multicopter::ParamError> {
        let n = cfg.vehicles;
        let mut vehicles = Vec::with_capacity(n);
        for i in 0..n {
            let spawn = crate::sim::world::spawn(i, n, cfg.spacing);
            let imu_seed = cfg.seed.wrapping_mul(1000).wrapping_add(i as u64);
            vehicles.push(Vehicle {
                body: Multicopter::new(&cfg.multicopter, spawn, 0.0)?,
                imu: Imu::new(&cfg.imu, imu_seed),
                spawn,
                epoch: 0.0,
                pwm: vec![0; 4],
            });
        }
        let mut w = Self {
            time: 0.0,
            max_step: cfg.max_step,
            vehicles,
            wind,
            points: vec![Point::<2>::zeros(); n],
            winds: vec![Point::<2>::zeros(); n],
        };
        w.sample_wind();
        Ok(w)
    }

    /// World time, s.
    pub fn time(&self) -> f64 {
        self.time
    }

    pub fn len(&self) -> usize {
        self.vehicles.len()
    }

    pub fn is_empty(&self) -> bool {
        self.vehicles.is_empty()
    }

    pub fn vehicle(&self, i: usize) -> &Multicopter {
        &self.vehicles[i].body
    }

    /// Wind (north, east) at vehicle `i` now, m/s.
    pub fn wind_at(&self, i: usize) -> Point<2> {
        self.winds[i]
    }

    fn sample_wind(&mut self) {
        for (p, v) in self.points.iter_mut().zip(&self.vehicles) {
            let s = v.body.state();
            *p = Point::<2>::new(s.position.x, s.position.y);
        }
        self.wind.velocity(&self.points, &mut self.winds);
    }

    /// Instance `i` joined or restarted: its vehicle back at rest at its spawn point, its clock from now.
    pub fn reset(&mut self, i: usize) {
        let v = &mut self.vehicles[i];
        v.body.reset(v.spawn, 0.0);
        v.epoch = self.time;
        v.pwm = vec![0; 4];
        self.sample_wind();
    }

    /// Instance `i` (re)joined without restarting: its clock from now, its vehicle as it is.
    pub fn rejoin(&mut self, i: usize) {
        self.vehicles[i].epoch = self.time;
    }

    /// Advances the world by `dt` (in sub-steps of at most `max_step`); `pwm[i]` None = motors off.
    pub fn step(&mut self, dt: f64, pwm: &[Option<Vec<u16>>]) {
        for (v, p) in self.vehicles.iter_mut().zip(pwm) {
            v.pwm.clear();
            v.pwm.extend(p.as_deref().unwrap_or(&[]).iter().take(4));
        }
        let n = (dt / self.max_step).ceil().max(1.0) as usize;
        let h = dt / n as f64;
        for _ in 0..n {
            for (v, w) in self.vehicles.iter_mut().zip(&self.winds) {
                v.body.step(h, &v.pwm, &Vector3::new(w.x, w.y, 0.0));
            }
            self.wind.advance(h);
            self.time += h;
            self.sample_wind();
        }
    }

    /// The answer to instance `i` now (a fresh IMU sample).
    pub fn state(&mut self, i: usize) -> State {
        let v = &mut self.vehicles[i];
        let s = *v.body.state();
        let imu = v.imu.sample(&s.rate, &v.body.specific_force());
        let q = s.attitude.quaternion();
        let (roll, pitch, yaw) = s.attitude.euler_angles();
        State {
            timestamp: self.time - v.epoch,
            imu: ImuFields { gyro: imu.gyro.into(), accel_body: imu.accel.into() },
            position: s.position.into(),
            velocity: s.velocity.into(),
            quaternion: [q.w, q.i, q.j, q.k],
            attitude: [roll, pitch, yaw],
        }
    }

    /// The true state of every vehicle (system id i + 1; `active[i]`: its SITL is in the lock-step).
    pub fn truth(&self, active: &[bool], out: &mut Vec<MulticopterTruth>) {
        out.clear();
        for (i, v) in self.vehicles.iter().enumerate() {
            let s = v.body.state();
            let acc = v.body.thrust_acceleration() + Vector3::new(0.0, 0.0, GRAVITY);
            let (roll, pitch, yaw) = s.attitude.euler_angles();
            let mut pwm = [0u16; 4];
            for (o, p) in pwm.iter_mut().zip(&v.pwm) {
                *o = *p;
            }
            let spinning = pwm.iter().any(|&p| p > ARMED_PWM);
            out.push(MulticopterTruth {
                common: VehicleTruth {
                    id: (i + 1) as u8,
                    pos: s.position.into(),
                    vel: s.velocity.into(),
                    acc: acc.into(),
                    wind: [self.winds[i].x, self.winds[i].y],
                    mode: if active.get(i).copied().unwrap_or(false) { "sitl" } else { "absent" },
                    armed: spinning,
                    landed: v.body.landed(),
                },
                att: [roll, pitch, yaw],
                rate: s.rate.into(),
                thrust: v.body.thrusts().iter().sum(),
                pwm,
            });
        }
    }
}
