//! The HIL simulator's core, pure: the shared world of `json_physics` (N 6-DoF multicopters in
//! one wind on one clock), the lock-step of `lockstep`, and the messages of `protocol`. The
//! shell feeds it connections and decoded messages and asks it for the bytes to send; the
//! world's clock is only ever advanced by `step`.

use super::lockstep::{Answer, Lockstep};
use super::noise::{NoiseParams, SensorNoise};
use super::protocol::{self, Home, Kinematics, MagField, Motors};
use crate::json_physics::world::{MulticopterTruth, World};
use crate::json_physics::JsonPhysicsConfig;
use crate::wind::WindField;
use mavlink::dialects::ardupilotmega::MavMessage;
use nalgebra::{Quaternion, UnitQuaternion, Vector3};

/// The sensor step, s: 250 Hz, PX4's IMU rate in its own simulators (4 ms).
pub const STEP: f64 = 0.004;
/// HIL_GPS and HIL_STATE_QUATERNION every this many steps (10 Hz).
pub const GPS_EVERY: u64 = 25;

/// The vehicle PX4's airframe 10016 `none_iris` is tuned for: Gazebo-classic's iris (1.5 kg,
/// inertia 0.029 / 0.029 / 0.055 kg m²), on our quad-X with motors 0.25 m from the centre (the
/// iris' are 0.24–0.29 m). `px4-hil`'s default vehicle: on `json-physics`' ArduPilot quad (3 kg,
/// 0.023 kg m², twice the thrust per command) PX4's iris rate gains held a pitch limit cycle
/// (pitch rate ±1.78 rad/s, motors swinging 1080–2000 µs, measured), on this one not.
pub fn iris(frame: crate::multicopter::FrameKind) -> crate::multicopter::MulticopterParams {
    crate::multicopter::MulticopterParams {
        frame,
        mass: 1.5,
        diagonal_size: 0.5,
        hover_throttle: 0.5,
        inertia: Some([0.029125, 0.029125, 0.055225]),
        ..Default::default()
    }
}

/// What the simulated sensors see beyond the vehicle's state: Earth's field and the noise.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Sensors {
    pub field: MagField,
    pub noise: NoiseParams,
}

impl Default for Sensors {
    fn default() -> Self {
        Self { field: MagField::PX4_DEFAULT_HOME, noise: NoiseParams::default() }
    }
}

/// N PX4 instances flying one world.
pub struct Hil {
    world: World,
    lock: Lockstep,
    home: Home,
    sensors: Sensors,
    noise: Vec<SensorNoise>,
    noise_seed: u64,
    steps: u64,
    seq: Vec<u8>,
    pwm_range: (f64, f64),
}

impl Hil {
    /// `sensors.noise` must be valid (`NoiseParams::is_valid`).
    pub fn new(
        cfg: &JsonPhysicsConfig,
        wind: Box<dyn WindField>,
        home: Home,
        sensors: Sensors,
    ) -> Result<Self, crate::multicopter::ParamError> {
        let n = cfg.vehicles;
        // Apart from the world's IMU seeds (seed·1000 + i).
        let noise_seed = cfg.seed.wrapping_mul(1000).wrapping_add(500);
        Ok(Self {
            world: World::new(cfg, wind)?,
            lock: Lockstep::new(n),
            home,
            sensors,
            noise: (0..n).map(|i| SensorNoise::new(sensors.noise, noise_seed + i as u64)).collect(),
            noise_seed,
            steps: 0,
            seq: vec![0; n],
            pwm_range: (cfg.multicopter.pwm_min, cfg.multicopter.pwm_max),
        })
    }

    pub fn world(&self) -> &World {
        &self.world
    }

    pub fn lockstep(&self) -> &Lockstep {
        &self.lock
    }

    /// Steps taken.
    pub fn steps(&self) -> u64 {
        self.steps
    }

    /// Instance `i` connected: a new PX4, its vehicle back at its spawn point at rest, its
    /// clock from now. The bytes to send it at once (its first sensors).
    pub fn connect(&mut self, i: usize) -> Vec<u8> {
        self.lock.connect(i);
        self.world.reset(i);
        self.noise[i] = SensorNoise::new(self.sensors.noise, self.noise_seed + i as u64);
        self.outgoing(i, true)
    }

    pub fn disconnect(&mut self, i: usize) {
        self.lock.disconnect(i);
    }

    /// A message from instance `i`; only HIL_ACTUATOR_CONTROLS matters to the physics.
    pub fn receive(&mut self, i: usize, msg: &MavMessage) -> Option<Answer> {
        match msg {
            MavMessage::HIL_ACTUATOR_CONTROLS(m) => Some(self.lock.controls(i, Motors::from_message(m))),
            _ => None,
        }
    }

    /// Whether the world may step now (the shell adds wall-clock pacing when `needs_pacing`).
    pub fn ready(&self) -> bool {
        self.lock.ready()
    }

    /// Advances the world one sensor step with every instance's motors; the bytes to send to
    /// each connected instance (its sensors at the new time).
    pub fn step(&mut self) -> Vec<(usize, Vec<u8>)> {
        let (lo, hi) = self.pwm_range;
        let pwm: Vec<Option<Vec<u16>>> =
            (0..self.lock.len()).map(|i| self.lock.motors(i).map(|m| m.pwm(lo, hi))).collect();
        self.world.step(STEP, &pwm);
        self.steps += 1;
        let gps = self.steps % GPS_EVERY == 0;
        let connected: Vec<usize> = (0..self.lock.len()).filter(|&i| self.lock.is_connected(i)).collect();
        connected.into_iter().map(|i| (i, self.outgoing(i, gps))).collect()
    }

    /// HIL_SENSOR (and with `gps` HIL_GPS and HIL_STATE_QUATERNION) for instance `i` now.
    fn outgoing(&mut self, i: usize, gps: bool) -> Vec<u8> {
        let s = self.world.state(i);
        // PX4's clock: time since this instance joined, plus one step so it never starts at 0.
        let usec = ((s.timestamp + STEP) * 1e6).round() as u64;
        let [w, x, y, z] = s.quaternion;
        let k = Kinematics {
            position: Vector3::from(s.position),
            velocity: Vector3::from(s.velocity),
            attitude: UnitQuaternion::from_quaternion(Quaternion::new(w, x, y, z)),
            rate: Vector3::from(s.imu.gyro),
            specific_force: Vector3::from(s.imu.accel_body),
        };
        let e = self.noise[i].sample();
        let mut msgs = vec![MavMessage::HIL_SENSOR(protocol::sensor(usec, &k, &e, &self.sensors.field, &self.home))];
        if gps {
            msgs.push(MavMessage::HIL_GPS(protocol::gps(usec, &k, &self.home)));
            msgs.push(MavMessage::HIL_STATE_QUATERNION(protocol::state(usec, &k, &self.home)));
        }
        let mut bytes = Vec::new();
        for m in &msgs {
            bytes.extend(protocol::frame(m, self.seq[i]));
            self.seq[i] = self.seq[i].wrapping_add(1);
        }
        self.lock.sent(i);
        bytes
    }

    /// The ground truth now, as `json-physics` writes it (mode "px4" while connected).
    pub fn truth(&self, out: &mut Vec<MulticopterTruth>) {
        let active: Vec<bool> = (0..self.lock.len()).map(|i| self.lock.is_connected(i)).collect();
        self.world.truth(&active, out);
        for (t, a) in out.iter_mut().zip(&active) {
            t.common.mode = if *a { "px4" } else { "absent" };
            t.common.armed = self.lock.motors(t.common.id as usize - 1).is_some_and(|m| m.armed);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::multicopter::{FrameKind, Multicopter};

    #[test]
    fn the_iris_is_valid_and_hovers_mid_range() {
        let p = iris(FrameKind::X);
        p.validate().expect("valid");
        let m = Multicopter::new(&p, Vector3::zeros(), 0.0).expect("builds");
        // PX4's hover-thrust estimate starts at MPC_THR_HOVER 0.5 and adapts; mid-range leaves
        // the rate loops room either way (measured on real PX4: about 1668 µs).
        let hover = (m.hover_pwm() - p.pwm_min) / (p.pwm_max - p.pwm_min);
        assert!((0.4..0.8).contains(&hover), "hover command {hover}");
        let j = p.moments_of_inertia();
        assert_eq!((j.x, j.z), (0.029125, 0.055225));
    }
}
