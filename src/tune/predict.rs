//! The swarm-level prediction: every mode of [`Modes`] through [`model::mode_response`], the
//! wind's variance on each from [`wind::covariance`], summed into X = (2N)⁻¹ Σ λ ⟨q²⟩ and the
//! vehicles' mean thrust ⟨|a|²⟩ = N⁻¹ Σ ⟨a²⟩ (mean |a| = √(π⟨|a|²⟩)/2 for a 2-D Gaussian).
//! Pure.

use serde::{Deserialize, Serialize};

use super::model::{self, Airframe, Loop, Wind};
use super::modes::{Kind, Modes};
use super::wind;

/// The stencil's gains (SI, per unit mass): |h_X| (s⁻²), non-affine damping c (s⁻¹), and
/// Model A's affine hold k (s⁻²) and c_a (s⁻¹) (ignored for Model B).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Gains {
    pub h_x: f64,
    pub damping: f64,
    pub affine_k: f64,
    pub affine_c: f64,
}

/// The autopilot's own position hold, per axis: velocity setpoint k_p (pos error), thrust
/// k_v (vel error) + k_i ∫(vel error) (PX4 MPC_XY_P / MPC_XY_VEL_P_ACC / _I_ACC, ArduPilot
/// PSC_POSXY_P / PSC_VELXY_P / _I).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Hold {
    pub kp: f64,
    pub kv: f64,
    pub ki: f64,
}

impl Hold {
    /// The emulated PX4's gains (firmware-sim `autopilot::control`).
    pub const EMULATED_PX4: Self = Self { kp: 0.95, kv: 1.8, ki: 0.4 };
    /// The emulated (and ArduCopter's default) PSC gains.
    pub const ARDUPILOT: Self = Self { kp: 1.0, kv: 2.0, ki: 1.0 };
}

/// What the model predicts for one controller.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Prediction {
    /// Every mode's loop is stable.
    pub stable: bool,
    /// X of the model's own χ (m²); infinite when unstable.
    pub x: f64,
    /// Mean |a| and ⟨|a|²⟩ of the delivered thrust per vehicle (m s⁻², m² s⁻⁴).
    pub accel_mean: f64,
    pub accel_sq: f64,
    /// The stiffest non-affine mode's stiffness over its Routh–Hurwitz limit (< 1: stable).
    pub load: f64,
}

impl Prediction {
    const UNSTABLE: Self = Self {
        stable: false,
        x: f64::INFINITY,
        accel_mean: f64::INFINITY,
        accel_sq: f64::INFINITY,
        load: f64::INFINITY,
    };
}

/// The loop acting on one mode of the stencil with `gains`.
fn stencil_loop(kind: Kind, lambda: f64, g: &Gains, modes: &Modes) -> Loop {
    match (kind, modes.model) {
        (Kind::NonAffine, _) => Loop::pd(g.h_x * lambda, g.damping * lambda),
        (Kind::Affine, crate::formation::Model::Floppy) => Loop::pd(g.affine_k, g.affine_c),
        _ => Loop::pd(0.0, 0.0),
    }
}

/// Sums per-mode responses; `loop_of` gives each mode's controller.
fn sum(modes: &Modes, air: &Airframe, w: &Wind, loop_of: impl Fn(Kind, f64) -> Loop) -> Prediction {
    let c = wind::covariance(&modes.reference, w.rms, w.integral_length);
    let n = modes.len() as f64;
    let (mut x, mut a2, mut load) = (0.0, 0.0, 0.0f64);
    for m in &modes.modes {
        let l = loop_of(m.kind, m.lambda);
        if l.stiffness == 0.0 && l.damping == 0.0 && l.ki == 0.0 {
            // Nothing acts on it (translation, Model B's rotation): it drifts, X does not see it.
            continue;
        }
        if l.ki == 0.0 {
            load = load.max(l.stiffness / model::stiffness_limit(air, l.damping));
        }
        let Some(r) = model::mode_response(air, &l, wind::on_mode(&c, &m.vector), w.correlation_time) else {
            return Prediction::UNSTABLE;
        };
        if m.lambda > 0.0 {
            x += m.lambda * r.q;
        }
        a2 += r.a;
    }
    let accel_sq = a2 / n;
    Prediction {
        stable: true,
        x: x / (2.0 * n),
        accel_mean: (std::f64::consts::PI * accel_sq).sqrt() / 2.0,
        accel_sq,
        load,
    }
}

/// The stencil's prediction with `gains` on the modes of its model.
pub fn stencil(modes: &Modes, air: &Airframe, w: &Wind, gains: &Gains) -> Prediction {
    sum(modes, air, w, |k, l| stencil_loop(k, l, gains, modes))
}

/// Every vehicle on its own position hold, judged with the model's χ (X of `modes`).
pub fn hold(modes: &Modes, air: &Airframe, w: &Wind, h: &Hold) -> Prediction {
    sum(modes, air, w, |_, _| Loop { stiffness: h.kv * h.kp, damping: h.kv, ki: h.ki, kp: h.kp })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::formation::{Model, Pattern};
    use proptest::prelude::*;

    fn ring() -> Modes {
        Modes::of(&Pattern::ring(16, 8.0).unwrap(), Model::Rigid).unwrap()
    }

    fn demo() -> Gains {
        Gains { h_x: 0.3, damping: 0.5, affine_k: 0.01, affine_c: 0.3 }
    }

    #[test]
    fn no_noise_and_no_wind_give_x_zero() {
        let m = ring();
        let air = Airframe { sigma: 0.0, sigma_vel: 0.0, ..Airframe::EMULATED };
        let w = Wind { rms: 0.0, integral_length: 40.0, correlation_time: 5.0 };
        let p = stencil(&m, &air, &w, &demo());
        assert!(p.stable && p.x == 0.0 && p.accel_mean == 0.0, "{p:?}");
    }

    #[test]
    fn the_hold_pays_for_the_mean_wind_and_the_stencil_does_not() {
        let m = ring();
        let w = Wind::kolmogorov(2.0, 40.0, 8.0);
        let s = stencil(&m, &Airframe::EMULATED, &w, &demo());
        let h = hold(&m, &Airframe::EMULATED, &w, &Hold::EMULATED_PX4);
        assert!(s.stable && h.stable);
        // The hold fights all of the wind (mean |a| ≈ γ U_rms √π/2), the stencil its non-rigid part.
        let all = 0.5 * 2.0 * std::f64::consts::PI.sqrt() / 2.0;
        assert!((h.accel_mean / all - 1.0).abs() < 0.1, "{h:?}");
        assert!(s.accel_mean < 0.7 * h.accel_mean && s.x < h.x, "{s:?} vs {h:?}");
    }

    proptest! {
        #![proptest_config(ProptestConfig { cases: 32, ..ProptestConfig::default() })]

        #[test]
        fn stability_boundary_falls_with_the_lag(tau in 0.02f64..1.0, dt in 0.01f64..1.0, d in 0.0f64..2.0) {
            let a1 = Airframe { tau, ..Airframe::EMULATED };
            let a2 = Airframe { tau: tau + dt, ..Airframe::EMULATED };
            prop_assert!(model::stiffness_limit(&a2, d) < model::stiffness_limit(&a1, d));
        }

        #[test]
        fn x_falls_with_gain_well_inside_the_stable_region(
            tau in 0.05f64..0.5, c in 0.2f64..1.5, f1 in 0.02f64..0.2, r in 1.05f64..2.0, rms in 0.3f64..3.0
        ) {
            // Wind only (no noise): a stiffer stencil is pushed less far, up to a quarter of the
            // stiffest mode's limit (nearer the limit the loop's resonance takes over).
            let m = ring();
            let air = Airframe { tau, sigma: 0.0, sigma_vel: 0.0, ..Airframe::EMULATED };
            let w = Wind::kolmogorov(rms, 40.0, 8.0);
            let lim = model::stiffness_limit(&air, c * m.lambda_max()) / m.lambda_max();
            let g = |f: f64| Gains { h_x: f * lim, damping: c, affine_k: 0.01, affine_c: 0.3 };
            let p1 = stencil(&m, &air, &w, &g(f1));
            let p2 = stencil(&m, &air, &w, &g((f1 * r).min(0.25)));
            prop_assert!(p1.stable && p2.stable);
            prop_assert!(p2.x <= p1.x * (1.0 + 1e-9), "{} then {}", p1.x, p2.x);
        }

        #[test]
        fn gains_beyond_the_limit_are_unstable(tau in 0.05f64..0.5, c in 0.0f64..1.5, over in 1.01f64..3.0) {
            let m = ring();
            let air = Airframe { tau, ..Airframe::EMULATED };
            let w = Wind::kolmogorov(1.0, 40.0, 8.0);
            let lm = m.lambda_max();
            let h = over * model::stiffness_limit(&air, c * lm) / lm;
            let p = stencil(&m, &air, &w, &Gains { h_x: h, damping: c, affine_k: 0.01, affine_c: 0.3 });
            prop_assert!(!p.stable && p.load > 1.0);
        }
    }
}
