//! `stencil analyze LOG`: the swarm as a turbulence probe, from a recorded flight. X(t) of both
//! models, the thrust effort, and the longitudinal structure function of the non-affine forces
//! S_F(r) = ⟨((F_i − F_j)·r̂_ij)²⟩ per model flown, with its fitted slope; the Eulerian S_U(r)
//! it implies (S_U ≈ S_F / γ² for a vehicle with linear drag rate γ, when the forces balance the
//! non-affine part of the drag: m dv/dt = −γ(v − U) + F, per unit mass); and, given the
//! simulator's ground truth of the same flight, the true Eulerian S_U at the vehicles. Every
//! S_F and S_U comes with moving-block bootstrap intervals (`bootstrap`), the implied S_U with
//! its calibration stated (`calibration`), and with a truth the verdict (`verdict`). Pure:
//! parsed log in, summary out.

use serde::Serialize;

use super::bootstrap::{Bootstrapped, Series, SEED};
use super::breathing::without_breathing;
pub use super::calibration::Calibration;
use super::calibration::{implied, readout, Readout};
use super::log::{Line, Log};
use super::snapshot::{snapshot, Models, ModelsError};
use super::structure::{Bin, Estimate};
use super::verdict::{verdict, Verdict, TOLERANCE};
use crate::formation::Point;

/// Structure-function bins.
pub const BINS: usize = 10;

/// One sample of X(t) and effort.
#[derive(Clone, Debug, Serialize)]
pub struct Sample {
    /// Seconds since the log's start.
    pub t: f64,
    pub model: Option<String>,
    pub x_floppy: Option<f64>,
    pub x_rigid: Option<f64>,
    pub x_daemons: Option<f64>,
    /// Mean over the daemons of their reported |F|/m, m s⁻².
    pub thrust_mean: Option<f64>,
    /// Mean over the bots of the ground-computed non-affine |F|/m, m s⁻².
    pub force_ground_mean: Option<f64>,
    pub fresh: usize,
}

/// One phase's numbers (a stretch of samples in one model).
#[derive(Clone, Debug, Default, Serialize)]
pub struct Phase {
    pub model: String,
    pub samples: usize,
    pub seconds: f64,
    pub x_floppy_mean: Option<f64>,
    pub x_rigid_mean: Option<f64>,
    pub x_daemons_mean: Option<f64>,
    /// Thrust effort: the daemons' reported |F|/m, mean and mean square (m s⁻², m² s⁻⁴).
    pub thrust_mean: Option<f64>,
    pub thrust_sq_mean: Option<f64>,
    /// The ground-computed non-affine |F|/m, mean (m s⁻²): the daemons fly this force (plus
    /// their optional velocity damping), so it is a check of the vectors S_F is made of.
    pub force_ground_mean: Option<f64>,
    /// S_F(r) of the forces of this model, m² s⁻⁴.
    pub s_f: Estimate,
    /// S_F with its moving-block bootstrap intervals (None: no sample).
    pub s_f_ci: Option<Bootstrapped>,
    /// The probe's estimator: S_F of the forces without their breathing mode (the pattern's
    /// dilation, `probe::breathing`), with its intervals; the reading and verdict use it.
    pub s_f_probe: Option<Bootstrapped>,
    /// The Eulerian S_U(r) that S_F implies, S_F / γ² (m² s⁻²), when γ is known.
    pub s_u_implied: Option<Vec<Bin>>,
}

/// The whole analysis.
#[derive(Clone, Debug, Serialize)]
pub struct Analysis {
    pub format: String,
    pub bots: usize,
    pub status_lines: usize,
    pub duration_s: f64,
    /// Model switches seen (seconds since start, new model).
    pub switches: Vec<(f64, String)>,
    pub gamma_per_s: Option<f64>,
    pub floppy: Phase,
    pub rigid: Phase,
    #[serde(skip)]
    pub series: Vec<Sample>,
}

fn mean(v: impl Iterator<Item = f64>) -> Option<f64> {
    let (s, n) = v.fold((0.0, 0usize), |(s, n), x| (s + x, n + 1));
    (n > 0).then(|| s / n as f64)
}

/// The range of pair distances of the reference pattern (the bins' span, with a margin).
pub fn pair_range(models: &Models) -> (f64, f64) {
    let r = models.swarm.formation(crate::formation::Model::Floppy).reference();
    let (mut lo, mut hi) = (f64::MAX, 0.0f64);
    for i in 0..r.len() {
        for j in i + 1..r.len() {
            let d = (r[i] - r[j]).norm();
            lo = lo.min(d);
            hi = hi.max(d);
        }
    }
    if lo > hi {
        return (0.1, 1.0);
    }
    (lo * 0.7, hi * 1.3)
}

/// `settle_s`: seconds after each model switch left out of S_F (the switch's transient);
/// `floor`: a calm-air flight's S_F as (r, S) points ([`floor_of_summary`]; empty: none),
/// subtracted from Model B's probe estimator (`Phase::s_f_probe`) bin by bin.
pub fn analyze(log: &Log, gamma: Option<f64>, settle_s: f64, floor: &[(f64, f64)]) -> Result<Analysis, ModelsError> {
    let models = Models::new(&log.swarm)?;
    let (lo, hi) = pair_range(&models);
    let mut sf = [Series::new(lo, hi, BINS), Series::new(lo, hi, BINS)];
    let mut sfp = sf.clone();
    let mut series = Vec::new();
    let mut switches = Vec::new();
    let mut last_model: Option<String> = None;
    let mut last_switch = f64::MIN;
    let mut sq = [Vec::new(), Vec::new()];
    let mut status_lines = 0;
    for l in &log.lines {
        let Line::Status { unix, rows } = l else { continue };
        status_lines += 1;
        let t = unix - log.unix0;
        let s = snapshot(&models, rows, None);
        let fresh: Vec<_> = s.slots.iter().filter(|x| !x.stale).collect();
        if s.model != last_model {
            if let (Some(m), Some(_)) = (&s.model, &last_model) {
                switches.push((t, m.clone()));
                last_switch = t;
            }
            last_model.clone_from(&s.model);
        }
        let k = usize::from(s.model.as_deref() == Some("rigid"));
        let in_formation = fresh.iter().filter(|x| x.phase.as_deref() == Some("formation")).count();
        // The probe samples only formation flight with every bot fresh.
        if s.model.is_some() && in_formation == models.len() {
            let pos: Vec<Option<Point<2>>> =
                s.slots.iter().map(|x| x.pos.map(|p| Point::<2>::new(p[0], p[1]))).collect();
            let f: Vec<Option<Point<2>>> =
                s.slots.iter().map(|x| x.force.map(|p| Point::<2>::new(p[0], p[1]))).collect();
            if t - last_switch >= settle_s {
                sf[k].add(t, &pos, &f);
                sfp[k].add(t, &pos, &without_breathing(&pos, &f));
            }
            sq[k].extend(fresh.iter().filter_map(|x| x.force_abs));
            series.push(Sample {
                t,
                model: s.model.clone(),
                x_floppy: s.x_floppy,
                x_rigid: s.x_rigid,
                x_daemons: s.x_daemons,
                thrust_mean: mean(fresh.iter().filter_map(|x| x.force_abs)),
                force_ground_mean: mean(s.slots.iter().filter_map(|x| x.force.map(|f| f[0].hypot(f[1])))),
                fresh: fresh.len(),
            });
        }
    }
    if !floor.is_empty() {
        sfp[1] = sfp[1].clone().with_floor(floor);
    }
    let phase = |k: usize, name: &str| {
        let of: Vec<&Sample> =
            series.iter().filter(|s| usize::from(s.model.as_deref() == Some("rigid")) == k).collect();
        let est = sf[k].estimate();
        let implied = gamma
            .filter(|g| *g > 0.0)
            .map(|g| est.bins.iter().map(|b| Bin { r: b.r, s: b.s / (g * g), pairs: b.pairs }).collect::<Vec<_>>());
        Phase {
            model: name.into(),
            samples: of.len(),
            seconds: of.last().zip(of.first()).map_or(0.0, |(b, a)| b.t - a.t),
            x_floppy_mean: mean(of.iter().filter_map(|s| s.x_floppy)),
            x_rigid_mean: mean(of.iter().filter_map(|s| s.x_rigid)),
            x_daemons_mean: mean(of.iter().filter_map(|s| s.x_daemons)),
            thrust_mean: mean(sq[k].iter().copied()),
            thrust_sq_mean: mean(sq[k].iter().map(|f| f * f)),
            force_ground_mean: mean(of.iter().filter_map(|s| s.force_ground_mean)),
            s_f: est,
            s_f_ci: (!sf[k].is_empty()).then(|| sf[k].bootstrap(SEED)),
            s_f_probe: (!sfp[k].is_empty()).then(|| sfp[k].bootstrap(SEED)),
            s_u_implied: implied,
        }
    };
    let (floppy, rigid) = (phase(0, "floppy"), phase(1, "rigid"));
    let duration_s = log.lines.iter().rev().find_map(|l| match l {
        Line::Status { unix, .. } => Some(unix - log.unix0),
        _ => None,
    });
    Ok(Analysis {
        format: super::log::FORMAT.into(),
        bots: models.len(),
        status_lines,
        duration_s: duration_s.unwrap_or(0.0),
        switches,
        gamma_per_s: gamma,
        floppy,
        rigid,
        series,
    })
}

/// The noise floor in a calm-air probe flight's summary.json, as (r, S) points: its probe
/// estimator's bins (`rigid.s_f_probe`, from `stencil analyze`; or `reading.s_f`, from the
/// in-process probe). None: neither is there.
pub fn floor_of_summary(v: &serde_json::Value) -> Option<Vec<(f64, f64)>> {
    let bins = v["rigid"]["s_f_probe"]["bins"].as_array().or_else(|| v["reading"]["s_f"]["bins"].as_array())?;
    Some(bins.iter().filter_map(|b| Some((b["r"].as_f64()?, b["s"].as_f64()?))).collect())
}

/// The simulator's Eulerian S_U(r) of the same flight: ⟨((U_i − U_j)·r̂_ij)²⟩ of the true wind
/// at the vehicles' true positions (`stencil-sim run --truth` `state` lines: `vehicles[].pos`
/// NED, `vehicles[].wind` north/east), over simulator times [t0, t1], in the bins `range`.
pub fn truth_structure(text: &str, window: (f64, f64), range: (f64, f64)) -> Estimate {
    truth_series(text, window, range).estimate()
}

/// [`truth_structure`] kept state line by state line (for its bootstrap intervals).
pub fn truth_series(text: &str, window: (f64, f64), range: (f64, f64)) -> Series {
    let mut s = Series::new(range.0, range.1, BINS);
    for line in text.lines() {
        let Ok(v) = serde_json::from_str::<serde_json::Value>(line) else { continue };
        if v["kind"] != "state" {
            continue;
        }
        let Some(t) = v["t"].as_f64() else { continue };
        if t < window.0 || t > window.1 {
            continue;
        }
        let Some(vs) = v["vehicles"].as_array() else { continue };
        let xy = |x: &serde_json::Value| Some(Point::<2>::new(x[0].as_f64()?, x[1].as_f64()?));
        let pos: Vec<Option<Point<2>>> = vs.iter().map(|x| xy(&x["pos"])).collect();
        let wind: Vec<Option<Point<2>>> = vs.iter().map(|x| xy(&x["wind"])).collect();
        s.add(t, &pos, &wind);
    }
    s
}

/// The probe's reading of Model B's phase: S_F with intervals, the implied S_U under the
/// calibration, and with the truth its S_U (intervals), the amplitude readout and the verdict.
#[derive(Clone, Debug, Serialize)]
pub struct Reading {
    /// The probe's S_F (breathing mode removed, `Phase::s_f_probe`; the literal one if absent).
    pub s_f: Bootstrapped,
    /// The literal S_F of the forces as flown (the paper's reading), for comparison.
    pub literal: Option<Bootstrapped>,
    pub calibration: Option<Calibration>,
    pub calibration_text: Option<String>,
    pub s_u_implied: Option<Vec<super::bootstrap::BinCi>>,
    pub truth: Option<Bootstrapped>,
    /// S_F / (γ² S_U) of this flight and κ = A γ/|h_X|: what a calibration flight gives.
    pub readout: Option<Readout>,
    /// Geometric mean over bins of implied S_U / truth S_U (1: the amplitude read right).
    pub implied_over_truth: Option<f64>,
    pub verdict: Option<Verdict>,
}

/// `h_x` of Model B (for κ and the readout); `gamma` for the readout.
pub fn reading(
    a: &Analysis,
    calibration: Option<Calibration>,
    truth: Option<&Series>,
    gamma: Option<f64>,
    h_x: Option<f64>,
) -> Option<Reading> {
    let literal = a.rigid.s_f_ci.clone();
    let s_f = a.rigid.s_f_probe.clone().or_else(|| literal.clone())?;
    let s_u_implied = calibration.as_ref().map(|c| implied(&s_f, c));
    let truth = truth.filter(|t| !t.is_empty()).map(|t| t.bootstrap(SEED));
    let readout = truth.as_ref().zip(gamma).and_then(|(t, g)| readout(&s_f, t, g, h_x));
    let implied_over_truth =
        s_u_implied.as_ref().zip(truth.as_ref()).and_then(|(u, t)| super::calibration::ratio(u, &t.bins));
    let verdict = truth.as_ref().and_then(|t| verdict(&s_f, t, TOLERANCE));
    Some(Reading {
        calibration_text: calibration.as_ref().map(Calibration::describe),
        s_f,
        literal,
        calibration,
        s_u_implied,
        truth,
        readout,
        implied_over_truth,
        verdict,
    })
}

/// The reading as printed by `stencil analyze` (and the demo's probe section).
pub fn reading_lines(r: &Reading) -> Vec<String> {
    let ci = |i: &super::bootstrap::Interval| format!("[{:.3}, {:.3}]", i.lo, i.hi);
    let opt = |x: Option<f64>| x.map_or("–".to_string(), |x| format!("{x:.3}"));
    let b = &r.s_f;
    let mut out = vec![format!(
        "probe: Model B S_F slope {} 95 % {} over {} samples ({:.1} s apart); moving-block bootstrap: correlation time {:.1} s, blocks of {} samples ({:.1} s), {:.1} blocks, {} resamples, seed {}",
        opt(b.slope),
        b.slope_ci.as_ref().map_or("–".into(), ci),
        b.samples,
        b.dt_s,
        b.correlation_time_s,
        b.block,
        b.block_s,
        b.blocks,
        b.resamples,
        b.seed
    )];
    let truth_at = |r_: f64| r.truth.as_ref().and_then(|t| super::calibration::same_bin(r_, &t.bins));
    out.push("  r (m)   pairs   S_F (m² s⁻⁴) [95 %]            implied S_U (m² s⁻²) [95 %]   truth S_U [95 %]".into());
    for (k, bin) in b.bins.iter().enumerate() {
        let u = r.s_u_implied.as_ref().and_then(|u| u.get(k));
        let t = truth_at(bin.r);
        out.push(format!(
            "  {:6.2} {:7}  {:.3e} [{:.2e}, {:.2e}]   {}   {}",
            bin.r,
            bin.pairs,
            bin.s,
            bin.ci.lo,
            bin.ci.hi,
            u.map_or("–".into(), |u| format!("{:.3e} [{:.2e}, {:.2e}]", u.s, u.ci.lo, u.ci.hi)),
            t.map_or("–".into(), |t| format!("{:.3e} [{:.2e}, {:.2e}]", t.s, t.ci.lo, t.ci.hi)),
        ));
    }
    if let Some(l) = r.literal.as_ref().filter(|_| r.s_f.slope.is_some()) {
        out.push(format!(
            "S_F above: the forces without their breathing mode (probe::breathing: the pattern's dilation, which an incompressible flow does not drive); the literal forces' S_F slope {} 95 % {}",
            opt(l.slope),
            l.slope_ci.as_ref().map_or("–".into(), ci)
        ));
    }
    if let Some(c) = &r.calibration_text {
        out.push(format!("implied S_U: {c}"));
    }
    if let Some(t) = &r.truth {
        out.push(format!(
            "truth: Eulerian S_U slope {} 95 % {} over {} samples (block {:.1} s)",
            opt(t.slope),
            t.slope_ci.as_ref().map_or("–".into(), ci),
            t.samples,
            t.block_s
        ));
    }
    if let Some(q) = r.implied_over_truth {
        out.push(format!("implied S_U / truth S_U = {q:.3} (geometric mean over the bins)"));
    }
    if let Some(o) = &r.readout {
        out.push(format!(
            "calibration from this flight: A = S_F/(γ² S_U) = {:.4} (--a-sat), κ = A γ/|h_X| = {} s (--kappa), over {} bins",
            o.a,
            opt(o.kappa),
            o.bins
        ));
    }
    if let Some(v) = &r.verdict {
        out.push(v.to_string());
    }
    out
}

/// summary.json: the analysis, the truth's S_U and their comparison bin by bin (the bins are
/// the same: both are placed by the pattern's pair distances).
pub fn summary(a: &Analysis, truth: Option<(&Estimate, (f64, f64))>, r: Option<&Reading>) -> serde_json::Value {
    let mut v = serde_json::to_value(a).unwrap_or_default();
    if let Some(r) = r {
        v["reading"] = serde_json::to_value(r).unwrap_or_default();
    }
    if let Some((t, window)) = truth {
        let ratio: Vec<serde_json::Value> = a
            .rigid
            .s_f
            .bins
            .iter()
            .filter_map(|b| {
                let u = t.bins.iter().find(|u| (u.r / b.r - 1.0).abs() < 0.25 && u.s > 0.0)?;
                Some(serde_json::json!({ "r": b.r, "s_f": b.s, "s_u": u.s, "s_f_over_s_u": b.s / u.s }))
            })
            .collect();
        v["truth"] = serde_json::json!({
            "note": "Eulerian S_U of the simulator's true wind at the vehicles' true positions over the window (simulator time, s)",
            "window_s": [window.0, window.1],
            "s_u": t,
            "rigid_s_f_over_s_u": ratio,
            "slope_s_f_rigid": a.rigid.s_f.slope,
            "slope_s_u": t.slope,
        });
    }
    v
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::ground::Row;

    #[test]
    fn a_logged_flight_gives_x_effort_switches_and_a_structure_function() {
        let text = "[swarm]\nname = \"t\"\nmodel = \"floppy\"\n[pattern]\nshape = \"ring\"\nbots = 8\nradius = 5.0\n[floppy]\nh_x = -1.0\n[rigid]\nh_x = -1.0\n";
        let swarm = crate::config::SwarmFile::parse(text, std::path::Path::new("t.toml")).unwrap();
        let models = Models::new(&swarm).unwrap();
        let reference = models.swarm.formation(crate::formation::Model::Floppy).reference().to_vec();
        let mut lines = Vec::new();
        for k in 0..20 {
            let model = if k < 10 { "floppy" } else { "rigid" };
            // A ring with a deterministic wobble: non-affine, so forces and S_F are non-zero.
            let rows = reference
                .iter()
                .enumerate()
                .map(|(i, r)| {
                    let w = 0.2 * ((i * 7 + k * 3) as f64).sin();
                    Row {
                        sysid: models.roster[i],
                        model: Some(model.into()),
                        phase: Some("formation".into()),
                        position: Some([(r.x * (1.0 + w)) as f32, (r.y * (1.0 - w)) as f32, -10.0]),
                        position_age_s: Some(0.2),
                        force: Some(0.5),
                        ..Default::default()
                    }
                })
                .collect();
            lines.push(Line::Status { unix: 100.0 + 0.5 * k as f64, rows });
        }
        let log = Log { unix0: 100.0, roster: models.roster.clone(), swarm, lines };
        let a = analyze(&log, Some(0.5), 0.0, &[]).unwrap();
        // A floor measured apart lowers the probe's bins by its S, and leaves the literal S_F.
        let est = a.rigid.s_f_probe.as_ref().unwrap();
        let floor: Vec<(f64, f64)> = est.bins.iter().map(|b| (b.r, 0.25 * b.s)).collect();
        let v = serde_json::json!({ "rigid": { "s_f_probe": { "bins": est.bins } } });
        assert_eq!(floor_of_summary(&v), Some(est.bins.iter().map(|b| (b.r, b.s)).collect()));
        let f = analyze(&log, Some(0.5), 0.0, &floor).unwrap();
        for (x, y) in f.rigid.s_f_probe.as_ref().unwrap().bins.iter().zip(&est.bins) {
            assert!((x.s - 0.75 * y.s).abs() <= 1e-12 * y.s.abs(), "{x:?} {y:?}");
        }
        assert_eq!(f.rigid.s_f, a.rigid.s_f);
        assert_eq!((a.floppy.samples, a.rigid.samples), (10, 10));
        assert_eq!(a.switches, vec![(5.0, "rigid".to_string())]);
        assert_eq!(a.rigid.thrust_mean, Some(0.5));
        assert!(a.rigid.s_f.bins.len() >= 3 && a.rigid.s_f.slope.is_some(), "{:?}", a.rigid.s_f);
        let implied = a.rigid.s_u_implied.as_ref().unwrap();
        assert!((implied[0].s - a.rigid.s_f.bins[0].s / 0.25).abs() < 1e-12);
        assert!(a.rigid.x_rigid_mean.unwrap() > 0.0);
    }

    #[test]
    fn the_truths_structure_function_reads_state_lines_in_the_window() {
        let line = |t: f64| {
            format!(
                "{{\"kind\":\"state\",\"t\":{t},\"vehicles\":[{{\"pos\":[0,0,-10],\"wind\":[0,0]}},{{\"pos\":[2,0,-10],\"wind\":[1,0]}}]}}"
            )
        };
        let text = [line(1.0), line(2.0), line(9.0)].join("\n");
        let e = truth_structure(&text, (0.0, 5.0), (0.5, 4.0));
        assert_eq!(e.samples, 2);
        assert_eq!((e.bins.len(), e.bins[0].s), (1, 1.0));
    }
}
