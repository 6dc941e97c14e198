//! The regime map (`stencil-sim regime`): where flying Stencil saves thrust against per-drone
//! position hold, in real-drone units. A sweep is a grid of flight [`Conditions`] — a 2-D map
//! over two axes and 1-D lines through a base point along the others — flown in several wind
//! realisations each; every job is one realisation of one point, flown twice in the same wind
//! (Stencil: Model A then Model B; position hold over the same windows). What is pure lives
//! here (the grid, the judged numbers, their summary); the flights are the CLI's.

pub mod plot;
pub mod share;
pub mod stats;
pub mod sweep;
pub mod wind;

use serde::{Deserialize, Serialize};

use stats::Ci;

/// The demo's limits keep vehicles 2 m apart and need slots 1.5× that apart.
pub const MIN_SLOT_SPACING_M: f64 = 3.0;

/// One point of the map, SI units.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Conditions {
    pub vehicles: usize,
    /// Ring radius R_s, m.
    pub radius_m: f64,
    /// R.m.s. wind speed √⟨|U|²⟩, m/s.
    pub wind_rms_m_s: f64,
    /// The wind's integral length over the ring radius, L/R_s.
    pub l_over_r: f64,
    /// The airframe's lag from commanded to delivered acceleration, s.
    pub tau_s: f64,
    /// Position-estimate noise (std, per axis), m.
    pub sigma_m: f64,
    /// Both models' |h_X| as a multiple of the demo's (A 0.5 s⁻², B 0.3 s⁻²).
    pub gain: f64,
    /// Non-affine velocity damping of both models, s⁻¹.
    pub damping_per_s: f64,
    /// Model A's damping of the ring's affine velocity field (`control.affine_hold.damping`),
    /// s⁻¹: what keeps a floppy ring's size and orientation, paid for in thrust.
    pub affine_damping_per_s: f64,
}

impl Default for Conditions {
    /// The base point: the demo's 16-drone ring of 8 m in 2 m/s wind with L = 5 R_s, a 0.15 s
    /// lag, RTK-grade noise, the demo's gains.
    fn default() -> Self {
        Self {
            vehicles: 16,
            radius_m: 8.0,
            wind_rms_m_s: 2.0,
            l_over_r: 5.0,
            tau_s: 0.15,
            sigma_m: 0.02,
            gain: 1.0,
            damping_per_s: 0.5,
            affine_damping_per_s: 0.3,
        }
    }
}

/// A swept parameter.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Axis {
    Wind,
    Length,
    Radius,
    Vehicles,
    Tau,
    Sigma,
    Gain,
    Damping,
    Affine,
}

impl Axis {
    pub const ALL: [Axis; 9] = [
        Axis::Wind,
        Axis::Length,
        Axis::Radius,
        Axis::Vehicles,
        Axis::Tau,
        Axis::Sigma,
        Axis::Gain,
        Axis::Damping,
        Axis::Affine,
    ];

    /// The name on the command line (`--x wind=…`) and in the configuration.
    pub fn name(self) -> &'static str {
        match self {
            Axis::Wind => "wind",
            Axis::Length => "length",
            Axis::Radius => "radius",
            Axis::Vehicles => "vehicles",
            Axis::Tau => "tau",
            Axis::Sigma => "sigma",
            Axis::Gain => "gain",
            Axis::Damping => "damping",
            Axis::Affine => "affine",
        }
    }

    pub fn get(self, c: &Conditions) -> f64 {
        match self {
            Axis::Wind => c.wind_rms_m_s,
            Axis::Length => c.l_over_r,
            Axis::Radius => c.radius_m,
            Axis::Vehicles => c.vehicles as f64,
            Axis::Tau => c.tau_s,
            Axis::Sigma => c.sigma_m,
            Axis::Gain => c.gain,
            Axis::Damping => c.damping_per_s,
            Axis::Affine => c.affine_damping_per_s,
        }
    }

    pub fn set(self, c: &mut Conditions, v: f64) {
        match self {
            Axis::Wind => c.wind_rms_m_s = v,
            Axis::Length => c.l_over_r = v,
            Axis::Radius => c.radius_m = v,
            Axis::Vehicles => c.vehicles = v.round() as usize,
            Axis::Tau => c.tau_s = v,
            Axis::Sigma => c.sigma_m = v,
            Axis::Gain => c.gain = v,
            Axis::Damping => c.damping_per_s = v,
            Axis::Affine => c.affine_damping_per_s = v,
        }
    }

    /// Axis label with its unit.
    pub fn label(self) -> &'static str {
        match self {
            Axis::Wind => "r.m.s. wind speed (m/s)",
            Axis::Length => "wind integral length / ring radius, L/R_s",
            Axis::Radius => "ring radius R_s (m)",
            Axis::Vehicles => "vehicles N",
            Axis::Tau => "autopilot lag tau (s)",
            Axis::Sigma => "position noise sigma (m)",
            Axis::Gain => "|h_X| / demo's",
            Axis::Damping => "non-affine damping (1/s)",
            Axis::Affine => "Model A affine damping (1/s)",
        }
    }
}

/// A sweep that cannot be flown.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum SweepError {
    #[error("realisations must be ≥ 1")]
    NoRealisations,
    #[error("each phase must be ≥ 5 s (floppy {floppy_s} s, rigid {rigid_s} s)")]
    ShortPhase { floppy_s: f64, rigid_s: f64 },
    #[error("a point outside what can be flown: {0:?}")]
    Unflyable(Conditions),
    #[error(
        "{vehicles} vehicles on a ring of {radius_m} m are {spacing_m:.2} m apart; the limits need ≥ {MIN_SLOT_SPACING_M} m (a larger radius or fewer vehicles)"
    )]
    Crowded { vehicles: usize, radius_m: f64, spacing_m: f64 },
}

/// A sweep.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Config {
    pub base: Conditions,
    /// The map: x axis and values, y axis and values (every pair flown).
    pub map: [(Axis, Vec<f64>); 2],
    /// Lines through the base point, one axis each.
    pub lines: Vec<(Axis, Vec<f64>)>,
    /// Wind realisations per point (realisation r: wind seed `seed + r`).
    pub realisations: usize,
    /// Seconds flown floppy (from formation) and rigid (the last 10 s, or half, judged).
    pub floppy_s: f64,
    pub rigid_s: f64,
    pub seed: u64,
    /// Correlation time of the position noise, s (0: white; GNSS error wanders over seconds).
    pub noise_tau_s: f64,
    pub autopilot: crate::autopilot::Flavour,
    /// Autopilot parameters set on every vehicle (e.g. ArduPilot's GUID_OPTIONS).
    #[serde(default)]
    pub autopilot_params: std::collections::BTreeMap<String, f64>,
}

impl Config {
    /// The paper-size map: L/R_s × wind speed, and lines along every other axis.
    pub fn full() -> Self {
        Self {
            base: Conditions::default(),
            map: [(Axis::Length, vec![0.5, 1.0, 2.0, 5.0, 10.0, 20.0]), (Axis::Wind, vec![0.5, 1.0, 2.0, 3.5, 5.0])],
            lines: vec![
                (Axis::Length, vec![50.0, 100.0, 200.0]),
                (Axis::Tau, vec![0.05, 0.3, 0.5]),
                (Axis::Sigma, vec![0.1, 0.3, 1.0]),
                // 16 slots need R ≥ 7.7 m for the limits' 3 m slot spacing (1.5 × the 2 m
                // minimum separation); so does N ≤ 16 at R = 8 m.
                (Axis::Radius, vec![12.0, 16.0, 32.0]),
                (Axis::Vehicles, vec![8.0, 12.0]),
                (Axis::Gain, vec![0.5, 2.0, 4.0]),
                (Axis::Damping, vec![0.0, 1.5]),
                (Axis::Affine, vec![0.0, 0.1, 1.0]),
            ],
            realisations: 6,
            floppy_s: 30.0,
            rigid_s: 30.0,
            seed: 2026,
            noise_tau_s: 1.0,
            autopilot: crate::autopilot::Flavour::Px4,
            autopilot_params: Default::default(),
        }
    }

    /// A quick map: 3 × 3 points, 2 realisations, shorter phases.
    pub fn quick() -> Self {
        Self {
            map: [(Axis::Length, vec![1.0, 5.0, 20.0]), (Axis::Wind, vec![0.5, 2.0, 5.0])],
            lines: vec![(Axis::Tau, vec![0.5]), (Axis::Sigma, vec![0.3])],
            realisations: 2,
            floppy_s: 20.0,
            rigid_s: 20.0,
            ..Self::full()
        }
    }

    /// Every point flown: the map (x fastest), then the lines; no point twice.
    pub fn points(&self) -> Vec<Conditions> {
        let mut out: Vec<Conditions> = Vec::new();
        let mut push = |c: Conditions| {
            if !out.contains(&c) {
                out.push(c);
            }
        };
        let [(ax, xs), (ay, ys)] = &self.map;
        for &y in ys {
            for &x in xs {
                let mut c = self.base;
                ax.set(&mut c, x);
                ay.set(&mut c, y);
                push(c);
            }
        }
        for (axis, values) in &self.lines {
            for &v in values {
                let mut c = self.base;
                axis.set(&mut c, v);
                push(c);
            }
        }
        out
    }

    /// Refuses points the flights cannot fly.
    pub fn validate(&self) -> Result<(), SweepError> {
        if self.realisations == 0 {
            return Err(SweepError::NoRealisations);
        }
        if !(self.floppy_s >= 5.0 && self.rigid_s >= 5.0) {
            return Err(SweepError::ShortPhase { floppy_s: self.floppy_s, rigid_s: self.rigid_s });
        }
        for c in self.points() {
            let ok = (5..=254).contains(&c.vehicles)
                && c.radius_m > 0.0
                && c.wind_rms_m_s >= 0.0
                && c.l_over_r > 0.0
                && c.tau_s > 0.0
                && c.sigma_m >= 0.0
                && c.gain > 0.0
                && c.damping_per_s >= 0.0
                && c.affine_damping_per_s >= 0.0;
            if !ok {
                return Err(SweepError::Unflyable(c));
            }
            let spacing = 2.0 * c.radius_m * (std::f64::consts::PI / c.vehicles as f64).sin();
            if spacing < MIN_SLOT_SPACING_M {
                return Err(SweepError::Crowded { vehicles: c.vehicles, radius_m: c.radius_m, spacing_m: spacing });
            }
        }
        Ok(())
    }
}

/// The judged numbers of one law over one window, per vehicle-sample.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Metrics {
    /// X of the window's model (A: Model A's, B: Model B's), m².
    pub x_m2: f64,
    /// R.m.s. distance from the fixed slots, m.
    pub slot_rms_m: f64,
    /// Horizontal thrust acceleration: mean |a|, m/s², and mean |a|², m²/s⁴.
    pub accel_mean: f64,
    pub accel_sq_mean: f64,
    /// Mean thrust above hover per unit mass, √(g² + |a|²) − g, m/s² (altitude held).
    pub thrust_above_hover: f64,
    pub tangles: usize,
}

/// One law's flight: Model A's window (floppy) and Model B's settled window.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Judged {
    pub floppy: Metrics,
    pub rigid: Metrics,
    /// Share of the daemons' setpoints clamped to the limits.
    pub clamped: f64,
}

/// One job: one realisation of one point.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Outcome {
    pub stencil: Judged,
    pub hold: Judged,
    /// The predicted shares at the slots over the two windows.
    pub share_floppy: f64,
    pub share_rigid: f64,
    /// √⟨|U|²⟩ at the slots over the windows, m/s.
    pub wind_at_ring: f64,
    /// Why the flights did not finish, if they did not.
    pub failure: Option<String>,
}

/// Means and intervals of one law's metrics over realisations.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct MetricsCi {
    pub x_m2: Ci,
    pub slot_rms_m: Ci,
    pub accel_mean: Ci,
    pub accel_sq_mean: Ci,
    pub thrust_above_hover: Ci,
    pub tangles: usize,
}

impl MetricsCi {
    pub fn of(m: &[Metrics]) -> Self {
        let f = |g: fn(&Metrics) -> f64| Ci::of(&m.iter().map(g).collect::<Vec<_>>());
        Self {
            x_m2: f(|m| m.x_m2),
            slot_rms_m: f(|m| m.slot_rms_m),
            accel_mean: f(|m| m.accel_mean),
            accel_sq_mean: f(|m| m.accel_sq_mean),
            thrust_above_hover: f(|m| m.thrust_above_hover),
            tangles: m.iter().map(|m| m.tangles).sum(),
        }
    }
}

/// One model against position hold at one point.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Versus {
    pub stencil: MetricsCi,
    pub hold: MetricsCi,
    /// Thrust saved: hold's mean |a| over Stencil's, paired per realisation (geometric mean).
    pub saving: Ci,
    /// … of |a|² (the quadratic effort), and of the thrust above hover.
    pub saving_sq: Ci,
    pub saving_hover: Ci,
    /// Pattern error: Stencil's X over hold's.
    pub x_ratio: Ci,
    /// The non-affine share of the wind at the ring (this model's free motions removed), and
    /// the |a|² saving it predicts, 1/share.
    pub share: Ci,
    pub predicted_saving_sq: f64,
}

/// One point's summary.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct PointSummary {
    pub conditions: Conditions,
    pub flown: usize,
    pub failures: Vec<String>,
    pub floppy: Versus,
    pub rigid: Versus,
    pub wind_at_ring: Ci,
    pub clamped_stencil: f64,
    pub clamped_hold: f64,
}

/// The best saving found.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Best {
    pub point: usize,
    pub model: String,
    pub conditions: Conditions,
    pub saving: Ci,
    pub saving_sq: Ci,
    pub x_ratio: Ci,
}

/// The sweep's summary.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Summary {
    pub config: Config,
    pub points: Vec<PointSummary>,
    /// The largest mean |a| saving over every point and model.
    pub best: Best,
}

impl Default for Config {
    fn default() -> Self {
        Self::full()
    }
}

fn versus(ok: &[&Outcome], pick: fn(&Judged) -> Metrics, share: fn(&Outcome) -> f64) -> Versus {
    let s: Vec<Metrics> = ok.iter().map(|o| pick(&o.stencil)).collect();
    let h: Vec<Metrics> = ok.iter().map(|o| pick(&o.hold)).collect();
    let ratio =
        |f: fn(&Metrics, &Metrics) -> f64| Ci::ratio(&s.iter().zip(&h).map(|(s, h)| f(s, h)).collect::<Vec<_>>());
    let share = Ci::of(&ok.iter().map(|o| share(o)).collect::<Vec<_>>());
    Versus {
        stencil: MetricsCi::of(&s),
        hold: MetricsCi::of(&h),
        saving: ratio(|s, h| h.accel_mean / s.accel_mean),
        saving_sq: ratio(|s, h| h.accel_sq_mean / s.accel_sq_mean),
        saving_hover: ratio(|s, h| h.thrust_above_hover / s.thrust_above_hover),
        x_ratio: ratio(|s, h| s.x_m2 / h.x_m2),
        predicted_saving_sq: 1.0 / share.mean,
        share,
    }
}

impl Config {
    /// Jobs: point p, realisation r at index p·realisations + r.
    pub fn job(&self, index: usize) -> (Conditions, u64) {
        let points = self.points();
        (points[index / self.realisations], self.seed + (index % self.realisations) as u64)
    }

    pub fn jobs(&self) -> usize {
        self.points().len() * self.realisations
    }

    /// The summary of every job's outcome, in job order.
    pub fn summarise(&self, outcomes: Vec<Outcome>) -> Summary {
        let points: Vec<PointSummary> = self
            .points()
            .into_iter()
            .zip(outcomes.chunks(self.realisations))
            .map(|(conditions, os)| {
                let ok: Vec<&Outcome> = os.iter().filter(|o| o.failure.is_none()).collect();
                let mean = |f: fn(&Outcome) -> f64| ok.iter().map(|o| f(o)).sum::<f64>() / ok.len().max(1) as f64;
                PointSummary {
                    conditions,
                    flown: ok.len(),
                    failures: os.iter().filter_map(|o| o.failure.clone()).collect(),
                    floppy: versus(&ok, |j| j.floppy, |o| o.share_floppy),
                    rigid: versus(&ok, |j| j.rigid, |o| o.share_rigid),
                    wind_at_ring: Ci::of(&ok.iter().map(|o| o.wind_at_ring).collect::<Vec<_>>()),
                    clamped_stencil: mean(|o| o.stencil.clamped),
                    clamped_hold: mean(|o| o.hold.clamped),
                }
            })
            .collect();
        let best = points
            .iter()
            .enumerate()
            .flat_map(|(i, p)| [(i, "A (floppy)", &p.floppy), (i, "B (rigid)", &p.rigid)])
            .filter(|(_, _, v)| v.saving.mean.is_finite())
            .max_by(|a, b| a.2.saving.mean.total_cmp(&b.2.saving.mean))
            .map(|(i, m, v)| Best {
                point: i,
                model: m.into(),
                conditions: points[i].conditions,
                saving: v.saving,
                saving_sq: v.saving_sq,
                x_ratio: v.x_ratio,
            })
            .unwrap_or_default();
        Summary { config: self.clone(), points, best }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn points_cover_the_map_and_lines_once() {
        let c = Config::quick();
        let p = c.points();
        // 3 × 3 map (the base wind 2 m/s and L/R 5 are on it, so the base point is too) + 2 lines.
        assert_eq!(p.len(), 9 + 2);
        assert!(p.contains(&c.base));
        assert_eq!(c.jobs(), p.len() * c.realisations);
        assert_eq!(c.job(3).1, c.seed + 1);
        assert_eq!(c.job(3).0, p[1]);
        assert!(c.validate().is_ok());
        let mut bad = c.clone();
        bad.lines.push((Axis::Vehicles, vec![3.0]));
        assert!(bad.validate().is_err());
        let mut dense = c.clone();
        dense.lines.push((Axis::Radius, vec![4.0]));
        assert!(dense.validate().unwrap_err().to_string().contains("apart"));
        assert!(Config::full().validate().is_ok());
    }

    #[test]
    fn summary_pairs_the_flights_of_one_wind() {
        let c = Config { lines: vec![], map: [(Axis::Length, vec![5.0]), (Axis::Wind, vec![2.0])], ..Config::quick() };
        let m = |a: f64, x: f64| Metrics {
            accel_mean: a,
            accel_sq_mean: a * a,
            x_m2: x,
            thrust_above_hover: a,
            ..Default::default()
        };
        let o = |s: f64, h: f64| Outcome {
            stencil: Judged { floppy: m(s, 0.02), rigid: m(2.0 * s, 0.01), clamped: 0.0 },
            hold: Judged { floppy: m(h, 0.01), rigid: m(h, 0.01), clamped: 0.0 },
            share_floppy: 0.04,
            share_rigid: 0.2,
            ..Default::default()
        };
        let s = c.summarise(vec![o(0.1, 0.8), o(0.2, 0.8)]);
        let p = &s.points[0];
        assert_eq!(p.flown, 2);
        // Savings 8 and 4: geometric mean √32.
        assert!((p.floppy.saving.mean - 32f64.sqrt()).abs() < 1e-12);
        assert!((p.floppy.saving_sq.mean - 32.0).abs() < 1e-9);
        assert!((p.floppy.x_ratio.mean - 2.0).abs() < 1e-12);
        assert!((p.floppy.predicted_saving_sq - 25.0).abs() < 1e-9);
        assert!((p.rigid.saving.mean - 8f64.sqrt()).abs() < 1e-12);
        assert_eq!(s.best.model, "A (floppy)");
        let failed = Outcome { failure: Some("lost".into()), ..o(0.1, 0.8) };
        let s = c.summarise(vec![o(0.1, 0.8), failed]);
        assert_eq!((s.points[0].flown, s.points[0].failures.len()), (1, 1));
        assert!((s.points[0].floppy.saving.mean - 8.0).abs() < 1e-12);
    }
}
