//! Which flights a campaign flies: its points (L/R_s, U_rms), backends and wind realisations,
//! cut into jobs (one realisation of one point on one backend: a Stencil flight, then a
//! position-hold flight in the same wind), each job's seed and folder name, the windows both
//! flights are judged over. Pure: no files, no clocks.

use serde::{Deserialize, Serialize};

use crate::autopilot::Flavour;
use crate::experiments::batch::Shard;
use crate::regime::MIN_SLOT_SPACING_M;

/// What flies the vehicles, through which simulator.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "kebab-case")]
pub enum Backend {
    /// Real ArduCopter SITL (`arducopter --model JSON`) on `stencil-sim json-physics`, with
    /// this `GUID_OPTIONS` (32: acceleration targets as pure feed-forward).
    Arducopter { guid_options: u32 },
    /// Real PX4 SITL (`none_iris`) on `stencil-sim px4-hil`.
    Px4,
    /// The emulated autopilots of `stencil-sim run` (what CI flies); `guid_options` is set on
    /// the emulated ArduPilot only.
    Emulated { flavour: Flavour, guid_options: u32 },
}

impl Backend {
    /// A short name for folders and tables, e.g. `arducopter-g32`.
    pub fn name(&self) -> String {
        match self {
            Backend::Arducopter { guid_options } => format!("arducopter-g{guid_options}"),
            Backend::Px4 => "px4".into(),
            Backend::Emulated { flavour: Flavour::Px4, .. } => "emulated-px4".into(),
            Backend::Emulated { flavour: Flavour::Ardupilot, guid_options } => {
                format!("emulated-ardupilot-g{guid_options}")
            }
        }
    }

    /// Parses `arducopter`, `px4` or `emulated-px4` / `emulated-ardupilot`, each ArduPilot one
    /// with the given `GUID_OPTIONS`.
    pub fn parse(name: &str, guid_options: u32) -> Result<Self, PlanError> {
        Ok(match name {
            "arducopter" => Backend::Arducopter { guid_options },
            "px4" => Backend::Px4,
            "emulated-px4" => Backend::Emulated { flavour: Flavour::Px4, guid_options: 0 },
            "emulated-ardupilot" => Backend::Emulated { flavour: Flavour::Ardupilot, guid_options },
            other => return Err(PlanError::Backend(other.into())),
        })
    }
}

/// One point of the campaign.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Point {
    /// The wind's integral length over the ring radius, L/R_s.
    pub l_over_r: f64,
    /// R.m.s. wind speed √⟨|U|²⟩, m/s.
    pub wind_rms_m_s: f64,
}

/// A campaign.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Config {
    pub vehicles: usize,
    /// Ring radius R_s, m.
    pub radius_m: f64,
    pub points: Vec<Point>,
    pub backends: Vec<Backend>,
    /// Wind realisations per point (realisation r: wind seed `seed + r`).
    pub realisations: usize,
    pub seed: u64,
    /// Seconds flown floppy (from formation) and rigid.
    pub floppy_s: f64,
    pub rigid_s: f64,
    /// h_X of Model A and Model B, s⁻² (negative), their non-affine damping, s⁻¹, and Model
    /// A's affine damping, s⁻¹.
    pub h_floppy: f64,
    pub h_rigid: f64,
    pub damping_per_s: f64,
    pub affine_damping_per_s: f64,
    /// Formation altitude, m.
    pub altitude_m: f64,
}

impl Default for Config {
    /// Issue 23's first point: 8 vehicles, R_s = 8 m, (L/R_s, U_rms) = (5, 1 m/s), the demo's
    /// gains, 30 s per mode, real ArduCopter with GUID_OPTIONS 32.
    fn default() -> Self {
        Self {
            vehicles: 8,
            radius_m: 8.0,
            points: vec![Point { l_over_r: 5.0, wind_rms_m_s: 1.0 }],
            backends: vec![Backend::Arducopter { guid_options: 32 }],
            realisations: 6,
            seed: 2026,
            floppy_s: 30.0,
            rigid_s: 30.0,
            h_floppy: -0.5,
            h_rigid: -0.3,
            damping_per_s: 0.5,
            affine_damping_per_s: 0.3,
            altitude_m: 10.0,
        }
    }
}

/// A campaign that cannot be flown.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum PlanError {
    #[error("{0:?}: backends are arducopter, px4, emulated-px4, emulated-ardupilot")]
    Backend(String),
    #[error("a campaign needs ≥ 1 point, backend and realisation")]
    Empty,
    #[error("vehicles = {0}: a ring needs 5 … 254")]
    Vehicles(usize),
    #[error("each phase must be ≥ 5 s (floppy {floppy_s} s, rigid {rigid_s} s)")]
    ShortPhase { floppy_s: f64, rigid_s: f64 },
    #[error("{vehicles} vehicles on a ring of {radius_m} m are {spacing_m:.2} m apart; the limits need ≥ {MIN_SLOT_SPACING_M} m")]
    Crowded { vehicles: usize, radius_m: f64, spacing_m: f64 },
    #[error("a point outside what can be flown: {0:?}")]
    Unflyable(Point),
    #[error("gains: h_X must be < 0 and damping ≥ 0 (h_X {h_floppy}/{h_rigid}, damping {damping}, affine {affine})")]
    Gains { h_floppy: f64, h_rigid: f64, damping: f64, affine: f64 },
}

/// One job: one realisation of one point on one backend.
#[derive(Clone, Debug, PartialEq)]
pub struct Job {
    pub index: usize,
    pub point: Point,
    pub backend: Backend,
    pub realisation: usize,
    /// The wind's seed (also the IMU noise's).
    pub seed: u64,
}

impl Job {
    /// The job's folder in the campaign's output, e.g. `L5-U1-arducopter-g32-s2026`.
    pub fn dir_name(&self) -> String {
        format!("L{}-U{}-{}-s{}", self.point.l_over_r, self.point.wind_rms_m_s, self.backend.name(), self.seed)
    }
}

impl Config {
    /// Refuses what cannot be flown.
    pub fn validate(&self) -> Result<(), PlanError> {
        if self.points.is_empty() || self.backends.is_empty() || self.realisations == 0 {
            return Err(PlanError::Empty);
        }
        if !(5..=254).contains(&self.vehicles) {
            return Err(PlanError::Vehicles(self.vehicles));
        }
        if !(self.floppy_s >= 5.0 && self.rigid_s >= 5.0) {
            return Err(PlanError::ShortPhase { floppy_s: self.floppy_s, rigid_s: self.rigid_s });
        }
        let spacing = 2.0 * self.radius_m * (std::f64::consts::PI / self.vehicles as f64).sin();
        if !(spacing.is_finite() && spacing >= MIN_SLOT_SPACING_M) {
            return Err(PlanError::Crowded { vehicles: self.vehicles, radius_m: self.radius_m, spacing_m: spacing });
        }
        if let Some(p) = self.points.iter().find(|p| !(p.l_over_r > 0.0 && p.wind_rms_m_s >= 0.0)) {
            return Err(PlanError::Unflyable(*p));
        }
        let gains_ok = self.h_floppy < 0.0
            && self.h_rigid < 0.0
            && self.damping_per_s >= 0.0
            && self.affine_damping_per_s >= 0.0
            && self.altitude_m > 0.0;
        if !gains_ok {
            return Err(PlanError::Gains {
                h_floppy: self.h_floppy,
                h_rigid: self.h_rigid,
                damping: self.damping_per_s,
                affine: self.affine_damping_per_s,
            });
        }
        Ok(())
    }

    pub fn jobs(&self) -> usize {
        self.points.len() * self.backends.len() * self.realisations
    }

    /// Job `index`: point outermost, then backend, then realisation (a point's realisations on
    /// one backend are consecutive, so `--shard` spreads them over the shards).
    pub fn job(&self, index: usize) -> Job {
        let r = index % self.realisations;
        let b = (index / self.realisations) % self.backends.len();
        let p = index / (self.realisations * self.backends.len());
        Job { index, point: self.points[p], backend: self.backends[b], realisation: r, seed: self.seed + r as u64 }
    }

    /// The jobs of `shard` (all without), in order.
    pub fn shard_jobs(&self, shard: Option<Shard>) -> Vec<Job> {
        let shard = shard.unwrap_or(Shard { index: 0, count: 1 });
        shard.jobs(self.jobs()).map(|j| self.job(j)).collect()
    }
}

/// When a flight reached formation, was switched to rigid, and ended its rigid phase
/// (simulator seconds on the world's clock).
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Milestones {
    pub t_floppy: f64,
    pub t_switch: f64,
    pub t_end: f64,
}

/// The simulated-time windows both flights of a job are judged over: Model A's from the later
/// formation to Stencil's switch; Model B's settled window from 10 s after the switch (or half
/// the rigid phase) to Stencil's end (the regime map's and the demo's windows).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Windows {
    pub floppy: (f64, f64),
    pub settled: (f64, f64),
}

impl Windows {
    pub fn of(stencil: &Milestones, hold: &Milestones) -> Self {
        let a0 = stencil.t_floppy.max(hold.t_floppy);
        let b0 = stencil.t_switch + (0.5 * (stencil.t_end - stencil.t_switch)).min(10.0);
        Self { floppy: (a0, stencil.t_switch), settled: (b0, stencil.t_end) }
    }

    /// Whether `hold` flew over both windows (it must fly on to Stencil's end).
    pub fn covered_by(&self, hold: &Milestones) -> bool {
        hold.t_end + 0.5 >= self.settled.1 && self.floppy.0 < self.floppy.1
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn jobs_enumerate_points_backends_and_realisations_once() {
        let c = Config {
            points: vec![Point { l_over_r: 5.0, wind_rms_m_s: 1.0 }, Point { l_over_r: 20.0, wind_rms_m_s: 1.0 }],
            backends: vec![Backend::Arducopter { guid_options: 0 }, Backend::Arducopter { guid_options: 32 }],
            realisations: 3,
            ..Config::default()
        };
        c.validate().unwrap();
        assert_eq!(c.jobs(), 12);
        let names: std::collections::BTreeSet<String> = (0..c.jobs()).map(|j| c.job(j).dir_name()).collect();
        assert_eq!(names.len(), 12, "every job its own folder");
        let j = c.job(4);
        assert_eq!((j.point.l_over_r, j.backend, j.realisation, j.seed), (5.0, c.backends[1], 1, 2027));
        assert_eq!(c.job(7).dir_name(), "L20-U1-arducopter-g0-s2027");
        let shard: Vec<usize> = c.shard_jobs(Some(Shard { index: 1, count: 5 })).iter().map(|j| j.index).collect();
        assert_eq!(shard, vec![1, 6, 11]);
        assert_eq!(c.shard_jobs(None).len(), 12);
    }

    #[test]
    fn unflyable_campaigns_are_refused() {
        let ok = Config::default();
        ok.validate().unwrap();
        assert_eq!(Config { vehicles: 4, ..ok.clone() }.validate(), Err(PlanError::Vehicles(4)));
        assert!(matches!(Config { radius_m: 2.0, ..ok.clone() }.validate(), Err(PlanError::Crowded { .. })));
        assert!(matches!(Config { floppy_s: 2.0, ..ok.clone() }.validate(), Err(PlanError::ShortPhase { .. })));
        assert_eq!(Config { realisations: 0, ..ok.clone() }.validate(), Err(PlanError::Empty));
        assert!(matches!(Config { h_rigid: 0.3, ..ok.clone() }.validate(), Err(PlanError::Gains { .. })));
        let bad = Point { l_over_r: 0.0, wind_rms_m_s: 1.0 };
        assert_eq!(Config { points: vec![bad], ..ok }.validate(), Err(PlanError::Unflyable(bad)));
        assert_eq!(Backend::parse("arducopter", 32), Ok(Backend::Arducopter { guid_options: 32 }));
        assert_eq!(Backend::parse("emulated-px4", 32).unwrap().name(), "emulated-px4");
        assert!(Backend::parse("inav", 0).is_err());
    }

    #[test]
    fn windows_are_stencils_and_the_hold_must_cover_them() {
        let st = Milestones { t_floppy: 60.0, t_switch: 90.0, t_end: 120.0 };
        let hold = Milestones { t_floppy: 62.0, t_switch: 92.0, t_end: 120.4 };
        let w = Windows::of(&st, &hold);
        assert_eq!(w, Windows { floppy: (62.0, 90.0), settled: (100.0, 120.0) });
        assert!(w.covered_by(&hold));
        assert!(!w.covered_by(&Milestones { t_end: 110.0, ..hold }));
        let short = Milestones { t_end: 98.0, ..st };
        assert_eq!(Windows::of(&short, &hold).settled, (94.0, 98.0));
    }
}
