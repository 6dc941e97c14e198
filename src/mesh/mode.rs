//! Agreeing on floppy/rigid across the swarm. A mode command carries a sequence number; a
//! daemon adopts a command newer than what it holds, relays it once, and treats late or
//! repeated copies as harmless. Peers' status carries (model, seq) too, so a drone that missed
//! every copy catches up from the next status it hears.

use crate::formation::Model;

/// The model the swarm agreed on, and the sequence number of the command that set it.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct ModeAgreement {
    pub model: Model,
    pub seq: u16,
}

/// What hearing a command or a peer's status did.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Outcome {
    /// Newer than ours: adopted. `changed` says whether the model itself changed; relay it.
    Adopted { changed: bool },
    /// The command we already hold (a relayed or repeated copy): acknowledge, don't relay.
    Duplicate,
    /// Older than ours: ignored (a late copy must not undo a newer switch).
    Stale,
    /// Same sequence number, different model: two ground stations collided; ours is kept.
    Conflict,
}

impl ModeAgreement {
    pub fn new(model: Model) -> Self {
        Self { model, seq: 0 }
    }

    pub fn hear(&mut self, seq: u16, model: Model) -> Outcome {
        if seq > self.seq {
            let changed = model != self.model;
            *self = Self { model, seq };
            Outcome::Adopted { changed }
        } else if seq < self.seq {
            Outcome::Stale
        } else if model == self.model {
            Outcome::Duplicate
        } else {
            Outcome::Conflict
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn newer_commands_win_late_and_repeated_copies_change_nothing() {
        let mut m = ModeAgreement::new(Model::Floppy);
        assert_eq!(m.hear(1, Model::Rigid), Outcome::Adopted { changed: true });
        assert_eq!(m.hear(1, Model::Rigid), Outcome::Duplicate);
        assert_eq!(m.hear(2, Model::Floppy), Outcome::Adopted { changed: true });
        assert_eq!(m.hear(1, Model::Rigid), Outcome::Stale, "a late copy of #1 must not undo #2");
        assert_eq!(m.model, Model::Floppy);
        assert_eq!(m.hear(2, Model::Rigid), Outcome::Conflict);
        assert_eq!(m, ModeAgreement { model: Model::Floppy, seq: 2 });
        assert_eq!(m.hear(3, Model::Floppy), Outcome::Adopted { changed: false });
    }
}
