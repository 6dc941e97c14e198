//! Lock-step of one world with N PX4 instances over `simulator_mavlink`, pure. PX4's clock is the
//! HIL_SENSOR time stamps: it runs one control cycle per sensor message and answers with
//! HIL_ACTUATOR_CONTROLS. Per instance: connecting (a new TCP connection is a new PX4 process)
//! joins it unlocked — while PX4 boots it sends no controls, and the world runs paced by the
//! shell's wall clock for it, as Gazebo's `mavlink_interface` does before its first actuator
//! message; its first HIL_ACTUATOR_CONTROLS locks it. The world steps when every locked instance
//! has answered the sensors last sent to it; a disconnected instance is out.

use super::protocol::Motors;

#[derive(Clone, Copy, Debug, Default, PartialEq)]
struct Instance {
    connected: bool,
    locked: bool,
    /// Sensors were sent and not yet answered.
    awaiting: bool,
    motors: Option<Motors>,
}

/// What a HIL_ACTUATOR_CONTROLS meant.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Answer {
    /// The first controls of this connection: the instance is lock-stepped from now.
    Locked,
    /// The answer to the last sensors.
    Answered,
    /// Controls without sensors outstanding (PX4 publishing between steps): motors updated only.
    Extra,
    /// From an instance that is not connected: ignored.
    Ignored,
}

/// The lock-step state of N instances.
#[derive(Clone, Debug)]
pub struct Lockstep {
    instances: Vec<Instance>,
}

impl Lockstep {
    pub fn new(n: usize) -> Self {
        Self { instances: vec![Instance::default(); n] }
    }

    pub fn len(&self) -> usize {
        self.instances.len()
    }

    pub fn is_empty(&self) -> bool {
        self.instances.is_empty()
    }

    pub fn is_connected(&self, i: usize) -> bool {
        self.instances[i].connected
    }

    pub fn is_locked(&self, i: usize) -> bool {
        self.instances[i].locked
    }

    /// Instance `i` connected (again): unlocked, motors off until it says otherwise.
    pub fn connect(&mut self, i: usize) {
        self.instances[i] = Instance { connected: true, ..Instance::default() };
    }

    pub fn disconnect(&mut self, i: usize) {
        self.instances[i] = Instance::default();
    }

    /// Sensors went out to instance `i`.
    pub fn sent(&mut self, i: usize) {
        let inst = &mut self.instances[i];
        if inst.connected {
            inst.awaiting = true;
        }
    }

    /// HIL_ACTUATOR_CONTROLS `m` from instance `i`.
    pub fn controls(&mut self, i: usize, m: Motors) -> Answer {
        let inst = &mut self.instances[i];
        if !inst.connected {
            return Answer::Ignored;
        }
        inst.motors = Some(m);
        let answer = match (inst.locked, inst.awaiting) {
            (false, _) => Answer::Locked,
            (true, true) => Answer::Answered,
            (true, false) => Answer::Extra,
        };
        inst.locked = true;
        inst.awaiting = false;
        answer
    }

    /// Whether the world may step: someone is connected and every locked instance answered.
    pub fn ready(&self) -> bool {
        self.instances.iter().any(|s| s.connected) && self.instances.iter().all(|s| !(s.locked && s.awaiting))
    }

    /// Whether some connected instance is not lock-stepped yet, so the shell must pace the
    /// world to its wall clock (PX4 booting would otherwise see time race ahead).
    pub fn needs_pacing(&self) -> bool {
        self.instances.iter().any(|s| s.connected && !s.locked)
    }

    /// Locked instances the world is waiting for.
    pub fn waiting_on(&self) -> Vec<usize> {
        self.instances.iter().enumerate().filter(|(_, s)| s.locked && s.awaiting).map(|(i, _)| i).collect()
    }

    /// The motors of instance `i`: None when not connected or no controls yet (motors off).
    pub fn motors(&self, i: usize) -> Option<Motors> {
        let s = &self.instances[i];
        s.motors.filter(|_| s.connected)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn m() -> Motors {
        Motors { time_usec: 0, armed: true, lockstep: true, thrust: [0.5; 4] }
    }

    #[test]
    fn a_booting_instance_is_paced_and_its_first_controls_lock_it() {
        let mut l = Lockstep::new(2);
        assert!(!l.ready(), "nobody connected");
        l.connect(0);
        l.sent(0);
        assert!(l.ready() && l.needs_pacing(), "booting PX4 sends nothing: paced, not blocking");
        assert_eq!(l.controls(0, m()), Answer::Locked);
        assert!(l.ready() && !l.needs_pacing());
        l.sent(0);
        assert!(!l.ready(), "locked: waits for the answer");
        assert_eq!(l.waiting_on(), vec![0]);
        assert_eq!(l.controls(0, m()), Answer::Answered);
        assert!(l.ready());
        assert_eq!(l.controls(0, m()), Answer::Extra);
        assert_eq!(l.controls(1, m()), Answer::Ignored);
    }

    #[test]
    fn the_world_waits_for_every_locked_instance_and_drops_a_disconnected_one() {
        let mut l = Lockstep::new(2);
        for i in 0..2 {
            l.connect(i);
            l.controls(i, m());
            l.sent(i);
        }
        l.controls(0, m());
        assert!(!l.ready(), "instance 1 has not answered");
        l.disconnect(1);
        assert!(l.ready(), "a closed connection is out of the lock-step");
        assert_eq!(l.motors(1), None);
        l.connect(1);
        assert!(l.needs_pacing() && !l.is_locked(1), "reconnected: a new PX4, unlocked");
    }
}
