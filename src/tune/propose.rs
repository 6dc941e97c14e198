//! Gains from the model: for each model the (h_X, c) — and Model A's affine damping — that
//! give the smallest predicted X at a mean |a| no larger than the goal against the
//! autopilot's own position hold (Model B: ≤ hold's; Model A: ≤ 0.6× hold's), with the
//! stiffest mode at most half-way to its Routh–Hurwitz limit (a 2× margin for the model's
//! errors). Where no gain meets the effort bound, the least effort found, flagged. Pure.

use serde::{Deserialize, Serialize};

use super::model::{stiffness_limit, Airframe, Wind};
use super::modes::Modes;
use super::predict::{self, Gains, Hold, Prediction};
use crate::formation::Model;

/// The largest share of the stiffness limit a proposal uses.
pub const MAX_LOAD: f64 = 0.5;
/// Model A's affine hold stiffness (s⁻²): the config's default, kept (it sets the ring's size
/// over minutes, not the loop's response).
pub const AFFINE_K: f64 = 0.01;

/// An autopilot as the model sees it: its response, noise and own position hold.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Profile {
    pub air: Airframe,
    pub hold: Hold,
}

impl Profile {
    /// The emulated PX4 (OFFBOARD acceleration = thrust feed-forward), lag as the daemon sees it.
    pub fn px4() -> Self {
        Self { air: Airframe { tau: 0.17, ..Airframe::EMULATED }, hold: Hold::EMULATED_PX4 }
    }

    /// ArduPilot GUIDED with GUID_OPTIONS bit 5 (acceleration as feed-forward): as PX4.
    pub fn ardupilot_feed_forward() -> Self {
        Self { air: Airframe { tau: 0.17, ..Airframe::EMULATED }, hold: Hold::ARDUPILOT }
    }

    /// ArduPilot GUIDED without bit 5: the autopilot tracks a path integrated from the targets,
    /// so the daemon sees no drag (identified γ ≈ 0, lag ≈ 0.10 s on the emulation:
    /// firmware-sim/tests/tune_identify.rs). The wind is then fought by ArduPilot's own loop,
    /// which the model does not see: its |a| counts only the stencil's command.
    pub fn ardupilot_path() -> Self {
        Self { air: Airframe { tau: 0.10, gamma: 0.0, ..Airframe::EMULATED }, hold: Hold::ARDUPILOT }
    }
}

/// One model's proposal.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Proposal {
    pub gains: Gains,
    pub predicted: Prediction,
    pub hold: Prediction,
    /// The effort bound (Model B: hold's mean |a|; Model A: 0.6× it) is met.
    pub meets_effort_goal: bool,
}

/// The effort bound of the goal, as a fraction of position hold's mean |a|.
pub fn effort_bound(model: Model) -> f64 {
    match model {
        Model::Floppy => 0.6,
        Model::Rigid => 1.0,
    }
}

/// Searches the gains for `modes`' model.
pub fn propose(modes: &Modes, p: &Profile, wind: &Wind) -> Proposal {
    let hold = predict::hold(modes, &p.air, wind, &p.hold);
    let bound = effort_bound(modes.model) * hold.accel_mean;
    let lm = modes.lambda_max().max(f64::MIN_POSITIVE);
    let affine: &[f64] = if modes.model == Model::Floppy { &[0.1, 0.3, 1.0] } else { &[0.0] };
    let mut best: Option<(Gains, Prediction)> = None;
    let mut cheapest: Option<(Gains, Prediction)> = None;
    for &c in &[0.1, 0.2, 0.3, 0.5, 0.7, 1.0, 1.5, 2.0] {
        let limit = stiffness_limit(&p.air, c * lm) / lm;
        for k in 0..24 {
            let h = limit * MAX_LOAD * 0.75f64.powi(k);
            for &ca in affine {
                let g = Gains {
                    h_x: h,
                    damping: c,
                    affine_k: if modes.model == Model::Floppy { AFFINE_K } else { 0.0 },
                    affine_c: ca,
                };
                let pr = predict::stencil(modes, &p.air, wind, &g);
                if !pr.stable || pr.load > MAX_LOAD * (1.0 + 1e-9) {
                    continue;
                }
                if cheapest.is_none_or(|(_, q)| pr.accel_mean < q.accel_mean) {
                    cheapest = Some((g, pr));
                }
                if pr.accel_mean <= bound && best.is_none_or(|(_, q)| pr.x < q.x) {
                    best = Some((g, pr));
                }
            }
        }
    }
    let meets = best.is_some();
    let (gains, predicted) = best.or(cheapest).unwrap_or((
        Gains { h_x: 0.0, damping: 0.0, affine_k: 0.0, affine_c: 0.0 },
        Prediction {
            stable: false,
            x: f64::INFINITY,
            accel_mean: f64::INFINITY,
            accel_sq: f64::INFINITY,
            load: f64::INFINITY,
        },
    ));
    Proposal { gains, predicted, hold, meets_effort_goal: meets }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::formation::Pattern;

    #[test]
    fn proposals_at_the_regime_base_point_are_stable_and_within_the_effort_bound() {
        let pattern = Pattern::ring(16, 8.0).unwrap();
        let wind = Wind::kolmogorov(2.0, 40.0, 8.0);
        for model in [Model::Floppy, Model::Rigid] {
            let m = Modes::of(&pattern, model).unwrap();
            let p = propose(&m, &Profile::px4(), &wind);
            assert!(p.predicted.stable && p.predicted.load <= MAX_LOAD + 1e-9, "{p:?}");
            assert!(p.meets_effort_goal, "{model:?}: {p:?}");
            assert!(p.predicted.accel_mean <= effort_bound(model) * p.hold.accel_mean + 1e-12);
        }
    }

    #[test]
    fn a_slower_autopilot_gets_softer_gains() {
        let pattern = Pattern::ring(16, 8.0).unwrap();
        let m = Modes::of(&pattern, Model::Rigid).unwrap();
        let wind = Wind::kolmogorov(1.0, 40.0, 8.0);
        let fast = propose(&m, &Profile::px4(), &wind);
        let mut slow = Profile::px4();
        slow.air.tau = 0.6;
        let slow = propose(&m, &slow, &wind);
        let limit = |g: &Gains, a: &Airframe| g.h_x * m.lambda_max() / stiffness_limit(a, g.damping * m.lambda_max());
        assert!(limit(&slow.gains, &Airframe { tau: 0.6, ..Profile::px4().air }) <= MAX_LOAD + 1e-9);
        assert!(slow.predicted.x >= fast.predicted.x, "{slow:?} vs {fast:?}");
    }
}

/// The autopilot a swarm flies, by name: `px4`, `ardupilot` (GUID_OPTIONS bit 5 unset: path
/// tracking) or `ardupilot-ff` (bit 5 set: acceleration as feed-forward).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Autopilot {
    Px4,
    ArduPilot,
    ArduPilotFeedForward,
}

impl Autopilot {
    pub fn profile(self) -> Profile {
        match self {
            Autopilot::Px4 => Profile::px4(),
            Autopilot::ArduPilot => Profile::ardupilot_path(),
            Autopilot::ArduPilotFeedForward => Profile::ardupilot_feed_forward(),
        }
    }
}

#[derive(Debug, thiserror::Error, PartialEq)]
#[error("unknown autopilot {0:?} (px4, ardupilot, ardupilot-ff)")]
pub struct UnknownAutopilot(pub String);

impl std::str::FromStr for Autopilot {
    type Err = UnknownAutopilot;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s {
            "px4" => Ok(Autopilot::Px4),
            "ardupilot" => Ok(Autopilot::ArduPilot),
            "ardupilot-ff" => Ok(Autopilot::ArduPilotFeedForward),
            _ => Err(UnknownAutopilot(s.to_string())),
        }
    }
}

/// The stiffest mode's load (stiffness over its Routh–Hurwitz limit) for gains |h_X| and c on
/// `modes` with `air`: > 1 oscillates, > [`MAX_LOAD`] has less than the proposals' margin.
pub fn load(modes: &Modes, air: &Airframe, h_x: f64, damping: f64) -> f64 {
    let lm = modes.lambda_max();
    h_x.abs() * lm / stiffness_limit(air, damping * lm)
}
