//! Agreeing on floppy/rigid across the swarm. A model command carries a 16-bit sequence number
//! compared in serial-number arithmetic (RFC 1982): `b` is newer than `a` when it is ahead by
//! 1 … 2¹⁵ − 1 modulo 2¹⁶, so no value — 65535 included — is "newest for good", and the next
//! command after any sequence an attacker sent is newer again. Sequence 0 is "the next one":
//! the daemon takes what it holds + 1. Peers' heartbeats carry (model, seq) as gossip, so a
//! drone that missed every copy of a command catches up; gossip may move a daemon forward by at
//! most [`GOSSIP_STEP`] (what a burst of real commands can do), so a spoofed status cannot
//! push the sequence by itself.

use crate::formation::Model;

use super::protocol::SEQ_NEXT;

/// Largest step gossip may take a daemon's sequence forward (a daemon that missed more
/// commands than this waits for the next command, which the ground sends to everyone).
pub const GOSSIP_STEP: u16 = 64;

/// `b` is newer than `a` (serial-number arithmetic on 16 bits).
pub fn newer(b: u16, a: u16) -> bool {
    let d = b.wrapping_sub(a);
    d != 0 && d < 0x8000
}

/// The sequence after `seq`, skipping [`SEQ_NEXT`].
pub fn after(seq: u16) -> u16 {
    match seq.wrapping_add(1) {
        SEQ_NEXT => 1,
        s => s,
    }
}

/// The model the swarm agreed on, and the sequence number of the command that set it.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct ModeAgreement {
    pub model: Model,
    pub seq: u16,
    /// Whether anything (a command or a peer's status) has been heard since start: a daemon
    /// that just started takes the first peer status whatever its sequence (joining a swarm).
    joined: bool,
}

/// What hearing a command or a peer's status did.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Outcome {
    /// Newer than ours: adopted. `changed` says whether the model itself changed.
    Adopted { changed: bool },
    /// The state we already hold.
    Duplicate,
    /// Older than ours: ignored (a late copy must not undo a newer switch).
    Stale,
    /// Same sequence number, different model: two ground stations collided; ours is kept.
    Conflict,
    /// Gossip further ahead than [`GOSSIP_STEP`]: ignored.
    TooFar,
}

impl ModeAgreement {
    pub fn new(model: Model) -> Self {
        Self { model, seq: 0, joined: false }
    }

    fn adopt(&mut self, seq: u16, model: Model) -> Outcome {
        let changed = model != self.model;
        *self = Self { model, seq, joined: true };
        Outcome::Adopted { changed }
    }

    fn compare(&self, seq: u16, model: Model) -> Option<Outcome> {
        if seq == self.seq {
            Some(if model == self.model { Outcome::Duplicate } else { Outcome::Conflict })
        } else if !newer(seq, self.seq) {
            Some(Outcome::Stale)
        } else {
            None
        }
    }

    /// A command from the ground (directly or relayed). The first one since start is taken
    /// whatever its sequence (there is nothing to order it against).
    pub fn command(&mut self, seq: u16, model: Model) -> Outcome {
        let seq = if seq == SEQ_NEXT { after(self.seq) } else { seq };
        if !self.joined {
            return self.adopt(seq, model);
        }
        self.compare(seq, model).unwrap_or_else(|| self.adopt(seq, model))
    }

    /// A peer's status (its HEARTBEAT).
    pub fn gossip(&mut self, seq: u16, model: Model) -> Outcome {
        if !self.joined {
            return if seq == self.seq && model == self.model {
                self.joined = true;
                Outcome::Duplicate
            } else {
                self.adopt(seq, model)
            };
        }
        match self.compare(seq, model) {
            Some(o) => o,
            None if seq.wrapping_sub(self.seq) > GOSSIP_STEP => Outcome::TooFar,
            None => self.adopt(seq, model),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    #[test]
    fn newer_commands_win_late_and_repeated_copies_change_nothing() {
        let mut m = ModeAgreement::new(Model::Floppy);
        assert_eq!(m.command(1, Model::Rigid), Outcome::Adopted { changed: true });
        assert_eq!(m.command(1, Model::Rigid), Outcome::Duplicate);
        assert_eq!(m.command(2, Model::Floppy), Outcome::Adopted { changed: true });
        assert_eq!(m.command(1, Model::Rigid), Outcome::Stale, "a late copy of #1 must not undo #2");
        assert_eq!(m.command(2, Model::Rigid), Outcome::Conflict);
        assert_eq!((m.model, m.seq), (Model::Floppy, 2));
        assert_eq!(m.command(3, Model::Floppy), Outcome::Adopted { changed: false });
    }

    #[test]
    fn sequence_65535_does_not_lock_the_model() {
        let mut m = ModeAgreement::new(Model::Floppy);
        assert_eq!(m.command(65_535, Model::Rigid), Outcome::Adopted { changed: true });
        assert_eq!(m.command(SEQ_NEXT, Model::Floppy), Outcome::Adopted { changed: true });
        assert_eq!(m.seq, 1, "65535 + 1 wraps past 0 (the 'next' marker) to 1");
        assert_eq!(m.command(2, Model::Rigid), Outcome::Adopted { changed: true });
    }

    #[test]
    fn gossip_joins_once_then_moves_only_by_small_steps() {
        let mut m = ModeAgreement::new(Model::Floppy);
        assert_eq!(m.gossip(900, Model::Rigid), Outcome::Adopted { changed: true }, "a new daemon joins");
        assert_eq!(m.gossip(900 + GOSSIP_STEP + 1, Model::Floppy), Outcome::TooFar);
        assert_eq!(m.gossip(900 + 3, Model::Floppy), Outcome::Adopted { changed: true }, "missed 3 commands");
        assert_eq!(m.gossip(65_535, Model::Rigid), Outcome::Stale, "far behind in serial order");
        assert_eq!(m.model, Model::Floppy);
    }

    proptest! {
        /// Whatever sequence an attacker sent, the operator's next command ("next", or the
        /// held sequence + 1) is adopted.
        #[test]
        fn the_operator_always_regains_control(junk in proptest::collection::vec((any::<u16>(), any::<bool>()), 0..20),
                                                rigid in any::<bool>()) {
            let mut m = ModeAgreement::new(Model::Floppy);
            for (seq, r) in junk {
                let model = if r { Model::Rigid } else { Model::Floppy };
                m.command(seq, model);
                m.gossip(seq, model);
            }
            let want = if rigid { Model::Rigid } else { Model::Floppy };
            let adopted = matches!(m.command(SEQ_NEXT, want), Outcome::Adopted { .. });
            prop_assert!(adopted, "next refused");
            prop_assert_eq!(m.model, want);
            let mut n = m;
            let explicit = matches!(n.command(after(m.seq), want), Outcome::Adopted { .. });
            prop_assert!(explicit, "held + 1 refused");
        }

        #[test]
        fn serial_order_is_antisymmetric(a in any::<u16>(), b in any::<u16>()) {
            prop_assert!(!(newer(a, b) && newer(b, a)));
            prop_assert!(!newer(a, a));
            prop_assert!(newer(after(a), a));
        }
    }
}
