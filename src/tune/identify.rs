//! Identification of an autopilot's response to acceleration setpoints and of its position
//! noise, as the daemon sees them, from a log of what it sent and what the autopilot reported.
//!
//! - **Response**: per axis, v̇ = −γ v + a + c, τ ȧ = a_cmd(t − δ) − a (a first-order lag τ,
//!   a pure delay δ, drag γ, a constant c: the steady wind's drag or a bias). Output-error fit:
//!   for each (τ, δ, γ) the velocity is linear in the gain, c and the initial state, solved by
//!   least squares; (τ, δ, γ) by a grid and a coordinate refinement of the residual.
//! - **Noise**: e(t) = p(t) − ∫v dt removes the vehicle's real motion (both are the estimate's,
//!   with the same latency); its structure function D(Δ) = ⟨(e(t+Δ) − e(t))²⟩ is fitted by
//!   2σ²(1 − e^(−Δ/τ_σ)) + q Δ + r Δ² (q: the velocity noise's random walk, r: a velocity
//!   bias). An EKF that fuses position into velocity correlates the two errors; then σ comes out
//!   low (docs/physics.md).
//!
//! [`Maneuver`] is the bounded identification flight a shell streams: acceleration steps.
//! Pure.

use nalgebra::{DMatrix, DVector};
use serde::{Deserialize, Serialize};

/// One logged instant: the acceleration setpoint in force (north, east; m/s²) and the
/// position (m) and velocity (m/s) the autopilot reported.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Sample {
    pub t: f64,
    pub a_cmd: [f64; 2],
    pub pos: [f64; 2],
    pub vel: [f64; 2],
}

#[derive(Debug, thiserror::Error, PartialEq)]
pub enum IdentifyError {
    #[error("{got} samples; identification needs at least {need}")]
    TooShort { got: usize, need: usize },
    #[error("sample {index}: time {t} is not after the previous one or a value is not finite")]
    BadSample { index: usize, t: f64 },
    #[error("log line {line}: {reason}")]
    Parse { line: usize, reason: String },
    #[error("the setpoints never change: nothing excites the response (fly a step or a chirp)")]
    NoExcitation,
}

/// The fitted response.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Response {
    /// Lag τ (s), delay δ (s), drag γ (s⁻¹) and gain (delivered per commanded acceleration).
    pub tau: f64,
    pub delay: f64,
    pub gamma: f64,
    pub gain: f64,
    /// R.m.s. velocity residual of the fit, m/s.
    pub residual: f64,
}

/// The fitted position noise.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Noise {
    /// σ (m, per axis) and its correlation time τ_σ (s; 0: white at the sample rate).
    pub sigma: f64,
    pub tau_sigma: f64,
    /// The velocity noise's diffusion q (m² s⁻¹): σ_v² × the sample period for white noise.
    pub vel_diffusion: f64,
}

fn check(s: &[Sample], need: usize) -> Result<(), IdentifyError> {
    if s.len() < need {
        return Err(IdentifyError::TooShort { got: s.len(), need });
    }
    for (k, x) in s.iter().enumerate() {
        let finite =
            [x.t, x.a_cmd[0], x.a_cmd[1], x.pos[0], x.pos[1], x.vel[0], x.vel[1]].iter().all(|v| v.is_finite());
        if !finite || (k > 0 && x.t <= s[k - 1].t) {
            return Err(IdentifyError::BadSample { index: k, t: x.t });
        }
    }
    Ok(())
}

/// Reads a log: CSV with the header `t,ax_cmd,ay_cmd,x,y,vx,vy` (s, m/s², m, m/s; north,
/// east), one sample a line, in time order; `#` lines are comments.
pub fn parse_log(text: &str) -> Result<Vec<Sample>, IdentifyError> {
    const HEADER: &str = "t,ax_cmd,ay_cmd,x,y,vx,vy";
    let mut lines = text.lines().enumerate().filter(|(_, l)| !l.trim().is_empty() && !l.starts_with('#'));
    match lines.next() {
        Some((_, h)) if h.replace(' ', "") == HEADER => {}
        Some((k, _)) => {
            return Err(IdentifyError::Parse { line: k + 1, reason: format!("expected the header {HEADER}") })
        }
        None => return Err(IdentifyError::TooShort { got: 0, need: 20 }),
    }
    let mut out = Vec::new();
    for (k, l) in lines {
        let v: Result<Vec<f64>, _> = l.split(',').map(|x| x.trim().parse::<f64>()).collect();
        let v = v.map_err(|e| IdentifyError::Parse { line: k + 1, reason: e.to_string() })?;
        if v.len() != 7 {
            return Err(IdentifyError::Parse { line: k + 1, reason: format!("{} fields, expected 7", v.len()) });
        }
        out.push(Sample { t: v[0], a_cmd: [v[1], v[2]], pos: [v[3], v[4]], vel: [v[5], v[6]] });
    }
    check(&out, 1)?;
    Ok(out)
}

/// The setpoint in force at time `t` (the last one logged at or before it; zero before).
fn command_at(s: &[Sample], t: f64, axis: usize) -> f64 {
    let k = s.partition_point(|x| x.t <= t);
    if k == 0 {
        0.0
    } else {
        s[k - 1].a_cmd[axis]
    }
}

/// Responses at the sample times to: the commands (axis 0 and 1), a unit constant, a unit
/// initial velocity and a unit initial acceleration, for (τ, δ, γ).
fn basis(s: &[Sample], tau: f64, delay: f64, gamma: f64) -> [Vec<f64>; 5] {
    const SUB: usize = 4;
    let sim = |input: &dyn Fn(f64) -> f64, c: f64, v0: f64, a0: f64| {
        let (mut v, mut a) = (v0, a0);
        let mut out = Vec::with_capacity(s.len());
        out.push(v);
        for w in s.windows(2) {
            let h = (w[1].t - w[0].t) / SUB as f64;
            for j in 0..SUB {
                let t = w[0].t + h * j as f64;
                let u = input(t - delay);
                // Exact for the lag over the substep, midpoint for the velocity.
                let a_new = u + (a - u) * (-h / tau).exp();
                let am = 0.5 * (a + a_new);
                v += h * (-gamma * v + am + c) / (1.0 + 0.5 * gamma * h);
                a = a_new;
            }
            out.push(v);
        }
        out
    };
    let zero = |_t: f64| 0.0;
    [
        sim(&|t| command_at(s, t, 0), 0.0, 0.0, 0.0),
        sim(&|t| command_at(s, t, 1), 0.0, 0.0, 0.0),
        sim(&zero, 1.0, 0.0, 0.0),
        sim(&zero, 0.0, 1.0, 0.0),
        sim(&zero, 0.0, 0.0, 1.0),
    ]
}

/// Least squares over [gain, c_x, c_y, v0_x, v0_y, a0_x, a0_y]; returns (sum of squares, gain).
fn fit_linear(s: &[Sample], tau: f64, delay: f64, gamma: f64) -> (f64, f64) {
    let [ux, uy, c, v0, a0] = basis(s, tau, delay, gamma);
    let n = s.len();
    let m = DMatrix::from_fn(2 * n, 7, |r, col| {
        let (k, ax) = (r / 2, r % 2);
        match (col, ax) {
            (0, 0) => ux[k],
            (0, 1) => uy[k],
            (1, 0) | (2, 1) => c[k],
            (3, 0) | (4, 1) => v0[k],
            (5, 0) | (6, 1) => a0[k],
            _ => 0.0,
        }
    });
    let y = DVector::from_iterator(2 * n, s.iter().flat_map(|x| x.vel));
    let Ok(coef) = m.clone().svd(true, true).solve(&y, 1e-12) else { return (f64::INFINITY, 0.0) };
    ((y - m * &coef).norm_squared(), coef[0])
}

impl Response {
    /// τ + δ: the first-order lag the closed-loop model uses (`model::Airframe::tau`).
    pub fn lag(&self) -> f64 {
        self.tau + self.delay
    }
}

/// Fits τ, δ, γ and the gain to a log with acceleration steps (or any varying setpoint).
pub fn response(s: &[Sample]) -> Result<Response, IdentifyError> {
    check(s, 20)?;
    let varies = s.windows(2).any(|w| w[0].a_cmd != w[1].a_cmd);
    if !varies {
        return Err(IdentifyError::NoExcitation);
    }
    let cost = |p: &[f64; 3]| {
        if p[0] < 0.005 || p[1] < 0.0 || p[2] < 0.0 {
            return f64::INFINITY;
        }
        fit_linear(s, p[0], p[1], p[2]).0
    };
    let mut best = ([0.15, 0.02, 0.5], f64::INFINITY);
    for &tau in &[0.02, 0.05, 0.1, 0.2, 0.35, 0.6, 1.0, 1.6] {
        for &delay in &[0.0, 0.03, 0.08, 0.15] {
            for &gamma in &[0.0, 0.2, 0.5, 1.0, 2.0] {
                let c = cost(&[tau, delay, gamma]);
                if c < best.1 {
                    best = ([tau, delay, gamma], c);
                }
            }
        }
    }
    // Coordinate refinement with shrinking steps (relative for τ and γ, absolute for δ).
    let mut step = [0.3, 0.03, 0.3];
    let (mut p, mut c0) = best;
    for _ in 0..40 {
        let mut moved = false;
        for i in 0..3 {
            for dir in [1.0, -1.0] {
                let mut q = p;
                q[i] = if i == 1 {
                    p[i] + dir * step[i]
                } else {
                    p[i] * (1.0 + dir * step[i]).max(0.01) + if p[i] == 0.0 { dir.max(0.0) * 0.05 } else { 0.0 }
                };
                let c = cost(&q);
                if c < c0 {
                    (p, c0, moved) = (q, c, true);
                }
            }
        }
        if !moved {
            step.iter_mut().for_each(|x| *x *= 0.5);
            if step[0] < 1e-3 {
                break;
            }
        }
    }
    let (ss, gain) = fit_linear(s, p[0], p[1], p[2]);
    Ok(Response { tau: p[0], delay: p[1], gamma: p[2], gain, residual: (ss / (2 * s.len()) as f64).sqrt() })
}

/// Fits the position noise from a log (hovering, or flying: the real motion cancels).
pub fn noise(s: &[Sample]) -> Result<Noise, IdentifyError> {
    check(s, 50)?;
    let n = s.len();
    let dt = (s[n - 1].t - s[0].t) / (n - 1) as f64;
    // e = p − ∫v (trapezoid), per axis.
    let mut e = vec![[0.0; 2]; n];
    let mut int = [0.0; 2];
    for k in 1..n {
        let h = s[k].t - s[k - 1].t;
        for ax in 0..2 {
            int[ax] += 0.5 * h * (s[k].vel[ax] + s[k - 1].vel[ax]);
            e[k][ax] = s[k].pos[ax] - s[0].pos[ax] - int[ax];
        }
    }
    // Lags from one sample to a quarter of the record, geometrically spaced.
    let mut lags: Vec<usize> = Vec::new();
    let mut l = 1.0f64;
    while (l as usize) < n / 4 {
        if lags.last() != Some(&(l as usize)) {
            lags.push(l as usize);
        }
        l *= 1.25;
    }
    let d: Vec<(f64, f64)> = lags
        .iter()
        .map(|&l| {
            let sum: f64 = (0..n - l).map(|k| (0..2).map(|ax| (e[k + l][ax] - e[k][ax]).powi(2)).sum::<f64>()).sum();
            (l as f64 * dt, sum / (2 * (n - l)) as f64)
        })
        .collect();
    let mut best = (f64::INFINITY, Noise { sigma: 0.0, tau_sigma: 0.0, vel_diffusion: 0.0 });
    let mut ts = dt / 4.0;
    while ts < 200.0 {
        if let Some((cost, nz)) = fit_structure(&d, ts) {
            if cost < best.0 {
                best = (cost, nz);
            }
        }
        ts *= 1.05;
    }
    let mut nz = best.1;
    if nz.tau_sigma < dt {
        // Below the sample period the correlation time cannot be told apart from white.
        nz.tau_sigma = 0.0;
    }
    Ok(nz)
}

/// Weighted (relative) least squares of D(Δ) on [2(1 − e^(−Δ/τ_σ)), Δ, Δ²] with non-negative
/// coefficients (a negative one is dropped and the rest refitted).
fn fit_structure(d: &[(f64, f64)], ts: f64) -> Option<(f64, Noise)> {
    let cols: [&dyn Fn(f64) -> f64; 3] = [&|x| 2.0 * (1.0 - (-x / ts).exp()), &|x| x, &|x| x * x];
    let mut keep = [true; 3];
    for _ in 0..3 {
        let idx: Vec<usize> = (0..3).filter(|&i| keep[i]).collect();
        let m = DMatrix::from_fn(d.len(), idx.len(), |r, c| cols[idx[c]](d[r].0) / d[r].1.max(1e-300));
        let y = DVector::from_element(d.len(), 1.0);
        let coef = m.clone().svd(true, true).solve(&y, 1e-14).ok()?;
        if let Some(neg) = idx.iter().zip(coef.iter()).find(|(_, c)| **c < 0.0) {
            keep[*neg.0] = false;
            continue;
        }
        let mut full = [0.0; 3];
        for (i, c) in idx.iter().zip(coef.iter()) {
            full[*i] = *c;
        }
        let cost = (y - m * coef).norm_squared();
        return Some((cost, Noise { sigma: full[0].sqrt(), tau_sigma: ts, vel_diffusion: full[1] }));
    }
    None
}

/// The identification flight: on each axis in turn, `repeats` doublets of acceleration
/// +a for `hold` s, −a for 2·`hold` s, +a for `hold` s (velocity and position return near where
/// they started: peak excursion ≈ a·hold² — 2.25 m for a = 1 m/s², hold = 1.5 s), separated
/// by `rest` s of zero setpoint.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Maneuver {
    pub accel: f64,
    pub hold: f64,
    pub rest: f64,
    pub repeats: usize,
}

impl Default for Maneuver {
    fn default() -> Self {
        Self { accel: 1.0, hold: 1.5, rest: 3.0, repeats: 2 }
    }
}

impl Maneuver {
    /// Length of one doublet with its rest, s.
    fn period(&self) -> f64 {
        4.0 * self.hold + self.rest
    }

    /// Total duration, s.
    pub fn duration(&self) -> f64 {
        2.0 * self.repeats as f64 * self.period() + self.rest
    }

    /// The setpoint at `t` s after the start (zero before, between and after the doublets).
    pub fn setpoint(&self, t: f64) -> [f64; 2] {
        if t < self.rest || t >= self.duration() {
            return [0.0; 2];
        }
        let k = ((t - self.rest) / self.period()) as usize;
        let axis = k / self.repeats.max(1);
        let u = t - self.rest - k as f64 * self.period();
        let h = self.hold;
        let a = if u < h {
            self.accel
        } else if u < 3.0 * h {
            -self.accel
        } else if u < 4.0 * h {
            self.accel
        } else {
            0.0
        };
        let mut out = [0.0; 2];
        out[axis.min(1)] = a;
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    /// A standard normal draw (Box–Muller).
    fn gauss(rng: &mut ChaCha8Rng) -> f64 {
        let (u1, u2): (f64, f64) = (rng.random::<f64>().max(1e-300), rng.random());
        (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
    }

    /// The model itself, integrated finely, sampled at 50 Hz, with white velocity noise and
    /// Gauss–Markov position noise.
    fn synthetic(tau: f64, delay: f64, gamma: f64, sigma: f64, ts: f64, seed: u64) -> Vec<Sample> {
        let man = Maneuver::default();
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let (fine, every) = (0.001, 20);
        let (mut v, mut a, mut p) = ([0.0; 2], [0.0; 2], [0.0; 2]);
        let mut en = [0.0; 2];
        let mut out = Vec::new();
        let steps = ((man.duration() + 60.0) / fine) as usize;
        for k in 0..steps {
            let t = k as f64 * fine;
            let u = man.setpoint(t - delay);
            for ax in 0..2 {
                a[ax] += (u[ax] - a[ax]) * (1.0 - (-fine / tau).exp());
                v[ax] += fine * (-gamma * v[ax] + a[ax] + 0.1);
                p[ax] += fine * v[ax];
            }
            if k % every == 0 {
                let rho = if ts > 0.0 { (-(every as f64 * fine) / ts).exp() } else { 0.0 };
                let mut pos = p;
                let mut vel = v;
                for ax in 0..2 {
                    en[ax] = en[ax] * rho + sigma * (1.0 - rho * rho).sqrt() * gauss(&mut rng);
                    pos[ax] += en[ax];
                    vel[ax] += 0.02 * gauss(&mut rng);
                }
                out.push(Sample { t, a_cmd: man.setpoint(t), pos, vel });
            }
        }
        out
    }

    #[test]
    fn the_model_own_parameters_come_back() {
        let s = synthetic(0.25, 0.04, 0.5, 0.02, 0.0, 1);
        let r = response(&s).unwrap();
        // Lag and delay trade off against each other at this noise (a flat valley); their sum,
        // the lag the loop feels (Response::lag), is what the fit pins down.
        assert!((r.lag() / 0.29 - 1.0).abs() < 0.1, "{r:?}");
        assert!((r.gamma / 0.5 - 1.0).abs() < 0.1, "{r:?}");
        assert!((r.gain - 1.0).abs() < 0.05, "{r:?}");
    }

    #[test]
    fn white_and_wandering_noise_come_back() {
        let w = noise(&synthetic(0.15, 0.0, 0.5, 0.02, 0.0, 2)).unwrap();
        assert!((w.sigma / 0.02 - 1.0).abs() < 0.2 && w.tau_sigma == 0.0, "{w:?}");
        let gm = noise(&synthetic(0.15, 0.0, 0.5, 0.3, 1.0, 3)).unwrap();
        assert!((gm.sigma / 0.3 - 1.0).abs() < 0.2 && (gm.tau_sigma / 1.0 - 1.0).abs() < 0.2, "{gm:?}");
    }

    #[test]
    fn bad_logs_are_errors() {
        let s = synthetic(0.15, 0.0, 0.5, 0.02, 0.0, 4);
        assert_eq!(response(&s[..5]), Err(IdentifyError::TooShort { got: 5, need: 20 }));
        let flat: Vec<Sample> = s.iter().map(|x| Sample { a_cmd: [0.0; 2], ..*x }).collect();
        assert_eq!(response(&flat), Err(IdentifyError::NoExcitation));
        let mut back = s.clone();
        back[7].t = back[6].t;
        assert!(matches!(response(&back), Err(IdentifyError::BadSample { index: 7, .. })));
    }

    #[test]
    fn logs_parse_and_bad_lines_name_themselves() {
        let ok = "# a log\nt,ax_cmd,ay_cmd,x,y,vx,vy\n0,1,0,0,0,0,0\n0.02,1,0,0.0002,0,0.02,0\n";
        let s = parse_log(ok).unwrap();
        assert_eq!(s.len(), 2);
        assert_eq!(s[1].vel, [0.02, 0.0]);
        let bad = "t,ax_cmd,ay_cmd,x,y,vx,vy\n0,1,0,0,0,0,0\n0.02,1,0,x,0,0.02,0\n";
        assert!(matches!(parse_log(bad), Err(IdentifyError::Parse { line: 3, .. })));
        assert!(matches!(parse_log("t,x\n"), Err(IdentifyError::Parse { line: 1, .. })));
    }

    #[test]
    fn the_maneuver_is_bounded_and_returns_to_rest() {
        let m = Maneuver::default();
        let dt = 0.001;
        let (mut v, mut x, mut peak) = (0.0, 0.0, 0.0f64);
        for k in 0..((m.duration() / 2.0) / dt) as usize {
            let a = m.setpoint(k as f64 * dt);
            assert!(a[1] == 0.0 && a[0].abs() <= m.accel);
            v += a[0] * dt;
            x += v * dt;
            peak = peak.max(x.abs());
        }
        assert!(v.abs() < 1e-6 && peak <= m.accel * m.hold * m.hold * 1.01, "v {v}, peak {peak}");
    }
}
