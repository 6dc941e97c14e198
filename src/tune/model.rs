//! The closed loop of one vehicle under the stencil, as a linear system (docs/physics.md,
//! "The closed-loop model"). Per mode q of G (`tune::modes`), in SI per unit mass:
//!
//!   q̇ = v,  v̇ = −γ v + a + γ w,  τ ȧ = a_cmd − a,
//!   a_cmd = −s (q + n) − d (v + n_v) − k_i z,  ż = k_p (q + n) + (v + n_v),
//!
//! with w the wind's projection on the mode, n and n_v the position and velocity noise the
//! daemon sees (first-order Gauss–Markov, σ and τ_σ; σ_v and the sample period), s and d the
//! mode's stiffness and damping (non-affine mode: s = |h_X| λ, d = c λ; Model A's affine modes:
//! the affine hold's k and c) and the integrator z only for the autopilot's own position hold
//! (s = k_v k_p, d = k_v). The stationary covariance comes from the Lyapunov equation; from it
//! X = (2N)⁻¹ Σ λ ⟨q²⟩ and ⟨|a|²⟩ = N⁻¹ Σ ⟨a²⟩. Pure.

use nalgebra::DMatrix;
use serde::{Deserialize, Serialize};

/// How a vehicle responds to acceleration setpoints, as the daemon sees it.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Airframe {
    /// Drag rate γ on the airspeed, s⁻¹ (the rate at which a constant acceleration target's
    /// velocity settles; ≈ 0 where the autopilot integrates targets into a path).
    pub gamma: f64,
    /// First-order lag from commanded to delivered acceleration, s (latency included).
    pub tau: f64,
    /// Position noise of the estimate (std per axis), m, and its correlation time, s.
    pub sigma: f64,
    pub tau_sigma: f64,
    /// Velocity noise (std per axis), m/s; white at the sample period.
    pub sigma_vel: f64,
    /// The estimate's sample period, s: white noise is modelled as Gauss–Markov with half of it.
    pub sample: f64,
    /// A pure delay of the command (s; first-order Padé), e.g. the neighbours' mesh reports'
    /// age: unlike the lag, it destabilises strong velocity feedback (d δ ≳ π/2).
    pub delay: f64,
}

impl Airframe {
    /// The emulated PX4 / ArduPilot airframe's defaults (firmware-sim `PlantConfig`,
    /// `EstimateConfig`: γ = 0.5 s⁻¹, τ = 0.15 s, σ = σ_v = 0.02, white, 50 Hz).
    pub const EMULATED: Self =
        Self { gamma: 0.5, tau: 0.15, sigma: 0.02, tau_sigma: 0.0, sigma_vel: 0.02, sample: 0.02, delay: 0.0 };
}

/// The wind at the slots: r.m.s. speed √⟨|U|²⟩, integral length L and the correlation time
/// of its projection on each mode.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Wind {
    pub rms: f64,
    pub integral_length: f64,
    pub correlation_time: f64,
}

impl Wind {
    /// Correlation time from Kolmogorov scaling: the eddy turnover time at the ring's radius,
    /// R_s / u(R_s) with u(r) = U_rms (r/L)^(1/3).
    pub fn kolmogorov(rms: f64, integral_length: f64, radius: f64) -> Self {
        let u = rms * (radius / integral_length).min(1.0).cbrt();
        Self { rms, integral_length, correlation_time: radius / u.max(1e-9) }
    }
}

/// A mode's controller: stiffness s (s⁻²), damping d (s⁻¹), and the position hold's integrator
/// (k_i in s⁻¹ on the velocity error, k_p its position gain in s⁻¹; k_i = 0: none).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Loop {
    pub stiffness: f64,
    pub damping: f64,
    pub ki: f64,
    pub kp: f64,
}

impl Loop {
    pub fn pd(stiffness: f64, damping: f64) -> Self {
        Self { stiffness, damping, ki: 0.0, kp: 0.0 }
    }
}

/// Stationary variances of one mode.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ModeResponse {
    /// ⟨q²⟩ (m²; infinite when nothing holds the mode), ⟨a²⟩ (m² s⁻⁴).
    pub q: f64,
    pub a: f64,
}

/// The largest stiffness a PD mode takes before it oscillates. Without delay, Routh–Hurwitz on
/// τ λ³ + (1 + γτ) λ² + (γ + d) λ + s: s < (1 + γτ)(γ + d)/τ; with a delay, bisection below
/// that on the eigenvalues (0 when the damping alone is already unstable).
pub fn stiffness_limit(air: &Airframe, damping: f64) -> f64 {
    let rh = (1.0 + air.gamma * air.tau) * (air.gamma + damping) / air.tau;
    if air.delay <= 0.0 {
        return rh;
    }
    let (mut lo, mut hi) = (0.0, rh);
    if !is_stable(air, &Loop::pd(rh * 1e-6, damping)) {
        return 0.0;
    }
    for _ in 0..50 {
        let mid = 0.5 * (lo + hi);
        if is_stable(air, &Loop::pd(mid, damping)) {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    lo
}

/// State indices in the full model.
const Q: usize = 0;
const V: usize = 1;
const A: usize = 2;
const Z: usize = 3;
const W: usize = 4;
const N: usize = 5;
const NV: usize = 6;
/// The Padé state of the command's delay.
const P: usize = 7;

/// The drift matrix and the diffusion (diagonal) of the full 8-state model.
fn system(air: &Airframe, l: &Loop, wind_var: f64, t_w: f64) -> (DMatrix<f64>, [f64; 8]) {
    let mut m = DMatrix::zeros(8, 8);
    let tau_n = air.tau_sigma.max(air.sample / 2.0);
    let tau_v = air.sample / 2.0;
    m[(Q, V)] = 1.0;
    m[(V, V)] = -air.gamma;
    m[(V, A)] = 1.0;
    m[(V, W)] = air.gamma;
    // a_cmd = Σ cmd_j x_j.
    let cmd = [(Q, -l.stiffness), (N, -l.stiffness), (V, -l.damping), (NV, -l.damping), (Z, -l.ki)];
    let k = 1.0 / air.tau;
    m[(A, A)] = -k;
    if air.delay > 0.0 {
        // e^(−sδ) ≈ (1 − sδ/2)/(1 + sδ/2) = −1 + 2/(1 + sδ/2): ṗ = (a_cmd − p)/(δ/2),
        // delayed command 2p − a_cmd.
        let kp = 2.0 / air.delay;
        m[(P, P)] = -kp;
        m[(A, P)] = 2.0 * k;
        for (j, c) in cmd {
            m[(P, j)] += kp * c;
            m[(A, j)] -= k * c;
        }
    } else {
        for (j, c) in cmd {
            m[(A, j)] += k * c;
        }
    }
    m[(Z, Q)] = l.kp;
    m[(Z, N)] = l.kp;
    m[(Z, V)] = 1.0;
    m[(Z, NV)] = 1.0;
    m[(W, W)] = -1.0 / t_w;
    m[(N, N)] = -1.0 / tau_n;
    m[(NV, NV)] = -1.0 / tau_v;
    let mut diff = [0.0; 8];
    diff[W] = 2.0 * wind_var / t_w;
    diff[N] = 2.0 * air.sigma * air.sigma / tau_n;
    diff[NV] = 2.0 * air.sigma_vel * air.sigma_vel / tau_v;
    (m, diff)
}

/// Which states take part: a mode with no stiffness and no integrator drifts freely (its q and
/// the position noise do not act on anything), and without an integrator there is no z.
fn active(air: &Airframe, l: &Loop) -> Vec<usize> {
    let holds_q = l.stiffness != 0.0 || l.ki != 0.0;
    [Q, V, A, Z, W, N, NV, P]
        .into_iter()
        .filter(|&s| match s {
            Q | N => holds_q,
            Z => l.ki != 0.0,
            P => air.delay > 0.0,
            _ => true,
        })
        .collect()
}

fn sub(m: &DMatrix<f64>, idx: &[usize]) -> DMatrix<f64> {
    DMatrix::from_fn(idx.len(), idx.len(), |r, c| m[(idx[r], idx[c])])
}

/// Whether the mode's loop (q, v, a, z: the states fed back) is asymptotically stable.
pub fn is_stable(air: &Airframe, l: &Loop) -> bool {
    if !(air.tau > 0.0 && air.gamma >= 0.0) {
        return false;
    }
    let (m, _) = system(air, l, 0.0, 1.0);
    let idx: Vec<usize> = active(air, l).into_iter().filter(|s| matches!(*s, Q | V | A | Z | P)).collect();
    let block = sub(&m, &idx);
    // A free mode (no stiffness, no damping, no drag) has a zero eigenvalue in v: marginal.
    block.complex_eigenvalues().iter().all(|e| e.re < -1e-12)
}

/// Stationary variances of one mode driven by wind of variance `wind_var` (m² s⁻²) and
/// correlation time `t_w` (s), or `None` when the loop is unstable.
pub fn mode_response(air: &Airframe, l: &Loop, wind_var: f64, t_w: f64) -> Option<ModeResponse> {
    if !is_stable(air, l) || t_w.is_nan() || t_w <= 0.0 {
        return None;
    }
    let (m, diff) = system(air, l, wind_var, t_w);
    let idx = active(air, l);
    let a = sub(&m, &idx);
    let qd: Vec<f64> = idx.iter().map(|&s| diff[s]).collect();
    let p = lyapunov(&a, &qd)?;
    let at = |s: usize| idx.iter().position(|&x| x == s).map(|k| p[(k, k)]);
    Some(ModeResponse { q: at(Q).unwrap_or(f64::INFINITY), a: at(A).unwrap_or(0.0).max(0.0) })
}

/// Solves A P + P Aᵀ + diag(q) = 0 by the Kronecker form (n ≤ 8: at most 64 unknowns).
fn lyapunov(a: &DMatrix<f64>, q: &[f64]) -> Option<DMatrix<f64>> {
    let n = a.nrows();
    let eye = DMatrix::<f64>::identity(n, n);
    let k = eye.kronecker(a) + a.kronecker(&eye);
    let mut rhs = nalgebra::DVector::zeros(n * n);
    for (i, &qi) in q.iter().enumerate() {
        rhs[i * n + i] = -qi;
    }
    let x = k.lu().solve(&rhs)?;
    let p = DMatrix::from_column_slice(n, n, x.as_slice());
    Some((&p + p.transpose()) * 0.5)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn air() -> Airframe {
        Airframe::EMULATED
    }

    #[test]
    fn routh_hurwitz_limit_agrees_with_the_eigenvalues() {
        let a = air();
        for d in [0.0, 0.3, 1.0] {
            let lim = stiffness_limit(&a, d);
            assert!(is_stable(&a, &Loop::pd(0.98 * lim, d)), "d {d}");
            assert!(!is_stable(&a, &Loop::pd(1.02 * lim, d)), "d {d}");
        }
    }

    #[test]
    fn a_delay_destabilises_strong_velocity_feedback_that_a_lag_does_not() {
        let lag = air();
        let delayed = Airframe { delay: 0.1, ..air() };
        assert!(is_stable(&lag, &Loop::pd(0.1, 40.0)));
        assert!(!is_stable(&delayed, &Loop::pd(0.1, 40.0)));
        assert!(is_stable(&delayed, &Loop::pd(0.1, 2.0)));
        let l = stiffness_limit(&delayed, 2.0);
        assert!(l > 0.0 && l < stiffness_limit(&lag, 2.0));
        assert!(is_stable(&delayed, &Loop::pd(0.98 * l, 2.0)) && !is_stable(&delayed, &Loop::pd(1.02 * l, 2.0)));
    }

    #[test]
    fn quasi_static_wind_gives_the_static_deflection() {
        // Slow wind on a stiff, well-damped mode: q = γ w / s, so ⟨q²⟩ = γ² V / s².
        let a = Airframe { sigma: 0.0, sigma_vel: 0.0, ..air() };
        let l = Loop::pd(0.5, 1.0);
        let r = mode_response(&a, &l, 1.0, 1e4).unwrap();
        let expect = a.gamma * a.gamma / (0.5 * 0.5);
        assert!((r.q / expect - 1.0).abs() < 1e-2, "{} vs {expect}", r.q);
        // Thrust balances the drag of the wind it is not allowed to follow: a = −γ w.
        assert!((r.a / (a.gamma * a.gamma) - 1.0).abs() < 1e-2, "{}", r.a);
    }

    #[test]
    fn white_position_noise_through_a_slow_loop_is_filtered() {
        let a = Airframe { sigma_vel: 0.0, ..air() };
        let r = mode_response(&a, &Loop::pd(0.2, 0.5), 0.0, 1.0).unwrap();
        assert!(r.q > 0.0 && r.q < a.sigma * a.sigma, "{}", r.q);
    }

    #[test]
    fn a_free_mode_drifts_and_an_unstable_one_has_no_answer() {
        let a = air();
        let r = mode_response(&a, &Loop::pd(0.0, 0.3), 1.0, 5.0).unwrap();
        assert!(r.q.is_infinite() && r.a > 0.0);
        assert!(mode_response(&a, &Loop::pd(2.0 * stiffness_limit(&a, 0.3), 0.3), 1.0, 5.0).is_none());
    }

    #[test]
    fn the_position_hold_integrator_removes_steady_wind() {
        let a = Airframe { sigma: 0.0, sigma_vel: 0.0, ..air() };
        let hold = Loop { stiffness: 1.8 * 0.95, damping: 1.8, ki: 0.4, kp: 0.95 };
        let pd = Loop { ki: 0.0, ..hold };
        let with = mode_response(&a, &hold, 1.0, 1e3).unwrap();
        let without = mode_response(&a, &pd, 1.0, 1e3).unwrap();
        assert!(with.q < 0.1 * without.q, "{} vs {}", with.q, without.q);
    }
}
