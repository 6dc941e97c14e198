//! Lock-step of one world with N SITL instances, pure: the world advances one frame when every
//! active instance has sent its servo packet for it. Per instance: the first packet joins it; a
//! repeated frame count is SITL resending (answer again with the last state, do not step); a
//! frame count going backwards is SITL restarted (reset its vehicle); a gap is lost frames.
//! Nothing starts until all N have joined; an instance the shell finds silent can be dropped
//! (`leave`) so the others fly on, and rejoins with its next packet.

use super::protocol::ServoPacket;

/// What a packet meant.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Arrival {
    /// First packet of this instance (or first after it was dropped).
    Joined,
    /// The next frame (`missed` frames lost before it).
    Fresh { missed: u32 },
    /// The same frame again while the world already answered it: resend the last state.
    Resend,
    /// The same frame again while the world has not yet answered it: nothing to do.
    Waiting,
    /// Frame count went backwards: SITL restarted; its vehicle must be reset.
    Reset,
    /// A new frame before the world answered the previous one (not SITL's behaviour): replaces it.
    Overrun,
}

#[derive(Clone, Debug, Default)]
struct Instance {
    active: bool,
    last_frame: Option<u32>,
    frame_rate: u16,
    pending: Option<Vec<u16>>,
}

/// One world frame's inputs: PWM per instance (`None`: not active, motors off) and the step.
#[derive(Clone, Debug, PartialEq)]
pub struct Frame {
    pub pwm: Vec<Option<Vec<u16>>>,
    /// The step, s: 1 / the highest frame rate the instances asked for.
    pub dt: f64,
}

/// The lock-step state of N instances.
#[derive(Clone, Debug)]
pub struct Lockstep {
    instances: Vec<Instance>,
    started: bool,
    /// Step used when no instance gives a usable frame rate, s.
    default_dt: f64,
}

impl Lockstep {
    pub fn new(n: usize, default_dt: f64) -> Self {
        Self { instances: vec![Instance::default(); n], started: false, default_dt }
    }

    pub fn len(&self) -> usize {
        self.instances.len()
    }

    pub fn is_empty(&self) -> bool {
        self.instances.is_empty()
    }

    /// Whether all instances have joined once (the world has started).
    pub fn started(&self) -> bool {
        self.started
    }

    pub fn is_active(&self, i: usize) -> bool {
        self.instances[i].active
    }

    /// Classifies packet `p` from instance `i` and records it.
    pub fn arrive(&mut self, i: usize, p: &ServoPacket) -> Arrival {
        let inst = &mut self.instances[i];
        inst.frame_rate = p.frame_rate;
        let arrival = match (inst.active, inst.last_frame) {
            (false, Some(last)) if p.frame_count < last => Arrival::Reset,
            (false, _) => Arrival::Joined,
            (true, None) => Arrival::Joined,
            (true, Some(last)) if p.frame_count == last => {
                return if inst.pending.is_some() { Arrival::Waiting } else { Arrival::Resend };
            }
            (true, Some(last)) if p.frame_count < last => Arrival::Reset,
            (true, Some(last)) => {
                if inst.pending.is_some() {
                    Arrival::Overrun
                } else {
                    Arrival::Fresh { missed: p.frame_count - last - 1 }
                }
            }
        };
        inst.active = true;
        inst.last_frame = Some(p.frame_count);
        inst.pending = Some(p.pwm.clone());
        if !self.started && self.instances.iter().all(|s| s.active) {
            self.started = true;
        }
        arrival
    }

    /// Drops instance `i` from the lock-step (the shell found it silent).
    pub fn leave(&mut self, i: usize) {
        let inst = &mut self.instances[i];
        inst.active = false;
        inst.pending = None;
    }

    /// Active instances the world is waiting for.
    pub fn waiting_on(&self) -> Vec<usize> {
        self.instances.iter().enumerate().filter(|(_, s)| s.active && s.pending.is_none()).map(|(i, _)| i).collect()
    }

    /// Whether the world can advance: started, and every active instance (at least one) has sent.
    pub fn ready(&self) -> bool {
        self.started
            && self.instances.iter().any(|s| s.active)
            && self.instances.iter().all(|s| !s.active || s.pending.is_some())
    }

    /// Takes the frame's inputs (call when `ready`); the instances then wait for their answers.
    pub fn take(&mut self) -> Frame {
        let rate = self.instances.iter().filter(|s| s.active).map(|s| s.frame_rate).max().unwrap_or(0);
        let dt = if rate > 0 { 1.0 / rate as f64 } else { self.default_dt };
        Frame { pwm: self.instances.iter_mut().map(|s| s.pending.take()).collect(), dt }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn pkt(count: u32, pwm: u16) -> ServoPacket {
        ServoPacket { frame_rate: 1000, frame_count: count, pwm: vec![pwm; 16] }
    }

    #[test]
    fn the_world_waits_for_every_instance_then_steps_once_per_frame() {
        let mut l = Lockstep::new(2, 0.0025);
        assert_eq!(l.arrive(0, &pkt(0, 1100)), Arrival::Joined);
        assert!(!l.ready() && !l.started());
        // SITL resends after a second without an answer: still waiting.
        assert_eq!(l.arrive(0, &pkt(0, 1100)), Arrival::Waiting);
        assert_eq!(l.arrive(1, &pkt(5, 1200)), Arrival::Joined);
        assert!(l.ready());
        let f = l.take();
        assert_eq!(f.dt, 0.001);
        assert_eq!(f.pwm[0].as_ref().unwrap()[0], 1100);
        assert_eq!(f.pwm[1].as_ref().unwrap()[0], 1200);
        assert!(!l.ready());
        assert_eq!(l.arrive(1, &pkt(6, 1200)), Arrival::Fresh { missed: 0 });
        assert!(!l.ready());
        assert_eq!(l.waiting_on(), vec![0]);
        assert_eq!(l.arrive(0, &pkt(3, 1100)), Arrival::Fresh { missed: 2 });
        assert!(l.ready());
    }

    #[test]
    fn repeats_after_an_answer_are_resends_and_backwards_counts_are_resets() {
        let mut l = Lockstep::new(1, 0.0025);
        l.arrive(0, &pkt(10, 1100));
        l.take();
        assert_eq!(l.arrive(0, &pkt(10, 1100)), Arrival::Resend);
        assert!(!l.ready());
        assert_eq!(l.arrive(0, &pkt(0, 1000)), Arrival::Reset);
        assert!(l.ready());
        assert_eq!(l.arrive(0, &pkt(1, 1000)), Arrival::Overrun);
        assert_eq!(l.take().pwm[0].as_ref().unwrap()[0], 1000);
    }

    #[test]
    fn a_dropped_instance_no_longer_holds_the_world_and_rejoins() {
        let mut l = Lockstep::new(2, 0.0025);
        l.arrive(0, &pkt(0, 1100));
        l.arrive(1, &pkt(0, 1100));
        l.take();
        l.arrive(0, &pkt(1, 1100));
        assert!(!l.ready());
        l.leave(1);
        assert!(l.ready());
        let f = l.take();
        assert!(f.pwm[1].is_none());
        assert_eq!(l.arrive(1, &pkt(1, 1300)), Arrival::Joined);
        assert!(l.is_active(1));
        l.leave(1);
        assert_eq!(l.arrive(1, &pkt(0, 1300)), Arrival::Reset);
    }

    #[test]
    fn without_a_frame_rate_the_default_step_is_used() {
        let mut l = Lockstep::new(1, 0.0025);
        l.arrive(0, &ServoPacket { frame_rate: 0, frame_count: 0, pwm: vec![0; 16] });
        assert_eq!(l.take().dt, 0.0025);
    }
}
