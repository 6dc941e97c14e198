//! `stencil-sim demo --probe`: the flight that reads the wind's structure function
//! (docs/view.md, "A probe flight"; the measurements behind it in docs/results.md, "The swarm
//! as a probe"). The recipe: more drones on a larger ring (the chords span more of the
//! inertial range), a short floppy phase, a long rigid window (S_F's bootstrap interval
//! shrinks as 1/√T), and Model B's gain chosen from the in-process sweep. Flown in-process,
//! the probe is read from the simulator's truth: the forces the ground would compute (the same
//! `stencil::probe::snapshot::forces`) at the vehicles' true positions at the status rate, and
//! the truth's S_U on the same pairs and window, with the same bootstrap and verdict as
//! `stencil analyze`. The reading uses the probe's estimator: the forces without their breathing
//! mode (`stencil::probe::breathing`), less a calm-air flight's noise floor (`--probe-floor`);
//! the literal S_F is printed beside it.

use std::path::{Path, PathBuf};

use stencil::config::SwarmFile;
use stencil::formation::{Model, Point};
use stencil::probe::analyze::{
    floor_of_summary, pair_range, reading, reading_lines, Analysis, Calibration, Phase, BINS,
};
use stencil::probe::bootstrap::{Series, SEED};
use stencil::probe::breathing::without_breathing;
use stencil::probe::snapshot::{forces, Models};

use super::error::{DemoError, Result};
use super::flown::Flown;
use super::fly::fly;
use super::options::{Law, Options};

/// The recipe's values, used where the flag was left at the demo's default.
pub const VEHICLES: usize = 24;
pub const RADIUS_M: f64 = 12.0;
pub const H_RIGID: f64 = -0.65;
pub const FLOPPY_S: f64 = 10.0;
pub const RIGID_S: f64 = 300.0;
/// The ground's status rate: the probe samples what a real ground would hear.
pub const SAMPLE_HZ: f64 = 2.0;
/// The recipe's amplitude calibration, A_sat = S_F/(γ² S_U) of its calibration flight in wind
/// seed 1 (`--wind-seed 1 --probe-floor …`, docs/results.md, "The probe's estimator"): what the
/// probe flight beside a flight over sockets uses unless `--probe-a-sat` is given.
pub const A_SAT: f64 = 0.9121;

/// Applies the recipe to the demo's options (only where they are at the demo's defaults).
pub fn apply(a: &mut Options) {
    let d = Options::default();
    if a.vehicles == d.vehicles {
        a.vehicles = VEHICLES;
    }
    if a.radius == d.radius {
        a.radius = RADIUS_M;
    }
    if a.h_rigid == d.h_rigid {
        a.h_rigid = H_RIGID;
    }
    if a.duration == d.duration {
        a.duration = FLOPPY_S;
    }
    a.rigid_duration = a.rigid_duration.or(Some(RIGID_S));
}

/// The probe's series from a truth file, at `SAMPLE_HZ` over [from, to] (simulator seconds).
pub struct TruthSeries {
    /// S_F of Model B's forces at the true positions, as flown (the paper's literal reading).
    pub literal: Series,
    /// The probe's estimator: the same forces without their breathing mode (`probe::breathing`).
    pub probe: Series,
    /// S_U of the true wind at the same vehicles.
    pub truth: Series,
}

/// Reads the probe's three series from the truth file's `state` lines.
pub fn truth_series(truth: &str, swarm: &SwarmFile, from: f64, to: f64) -> Result<TruthSeries> {
    let models = Models::new(swarm).map_err(DemoError::lib)?;
    let (lo, hi) = pair_range(&models);
    let (mut sf, mut su) = (Series::new(lo, hi, BINS), Series::new(lo, hi, BINS));
    let mut sp = sf.clone();
    let mut next = from;
    for line in truth.lines() {
        let Ok(v) = serde_json::from_str::<serde_json::Value>(line) else { continue };
        let Some(t) = v["t"].as_f64().filter(|_| v["kind"] == "state") else { continue };
        if t < next - 1e-9 || t > to {
            continue;
        }
        next = t + 1.0 / SAMPLE_HZ;
        let Some(vs) = v["vehicles"].as_array() else { continue };
        let xy = |x: &serde_json::Value| Some(Point::<2>::new(x[0].as_f64()?, x[1].as_f64()?));
        let pos: Vec<Option<Point<2>>> = vs.iter().map(|x| xy(&x["pos"])).collect();
        let wind: Vec<Option<Point<2>>> = vs.iter().map(|x| xy(&x["wind"])).collect();
        let f = forces(&models, Model::Rigid, &pos);
        sf.add(t, &pos, &f);
        sp.add(t, &pos, &without_breathing(&pos, &f));
        su.add(t, &pos, &wind);
    }
    Ok(TruthSeries { literal: sf, probe: sp, truth: su })
}

/// Reads the probe of an in-process flight from its truth and prints it as the real-time demo
/// prints `stencil analyze`: intervals, the window study, the implied S_U and the verdict.
pub fn analyze_in_process(
    out: &Path,
    f: &Flown,
    from: f64,
    calibration: Option<f64>,
    floor: Option<&Path>,
) -> Result<serde_json::Value> {
    let (lines, v) = read_in_process(out, f, from, calibration, floor)?;
    for l in lines {
        println!("{l}");
    }
    Ok(v)
}

/// The probe of an in-process flight read from its truth: the printed lines, and the summary
/// written to `out/probe/summary.json`.
fn read_in_process(
    out: &Path,
    f: &Flown,
    from: f64,
    calibration: Option<f64>,
    floor: Option<&Path>,
) -> Result<(Vec<String>, serde_json::Value)> {
    let text = std::fs::read_to_string(out.join("truth.jsonl")).map_err(|e| DemoError::at("truth.jsonl", e))?;
    let swarm = SwarmFile::load(&out.join("swarm.toml")).map_err(DemoError::lib)?;
    let TruthSeries { literal, probe: sf, truth: su } = truth_series(&text, &swarm, from, f.t_end)?;
    let floor = floor.map(read_floor).transpose()?;
    let mut lines = Vec::new();
    if let Some(fl) = &floor {
        let txt: Vec<String> = fl.iter().map(|(r, s)| format!("{r:.2} m: {s:.3e}")).collect();
        lines.push(format!("probe: S_F less the calm-air noise floor (m² s⁻⁴): {}", txt.join(", ")));
    }
    let sf = sf.with_floor(&floor.unwrap_or_default());
    let gamma = f.cfg.plant.gamma;
    let rigid = Phase {
        model: "rigid".into(),
        s_f: literal.estimate(),
        s_f_ci: Some(literal.bootstrap(SEED)),
        s_f_probe: Some(sf.bootstrap(SEED)),
        ..Default::default()
    };
    let a = Analysis {
        format: "in-process truth".into(),
        bots: f.cfg.vehicles,
        status_lines: 0,
        duration_s: f.t_end,
        switches: Vec::new(),
        gamma_per_s: Some(gamma),
        floppy: Phase::default(),
        rigid,
        series: Vec::new(),
    };
    let cal = match calibration {
        Some(a_sat) => Calibration::ASat { a_sat, gamma },
        None => Calibration::Drag { gamma },
    };
    let r = reading(&a, Some(cal), Some(&su), Some(gamma), Some(swarm.rigid.h_x))
        .ok_or_else(|| DemoError::Flight("no rigid samples".into()))?;
    lines.push(format!(
        "\n---- the swarm as a turbulence probe (in-process: forces at the true positions, {SAMPLE_HZ} Hz, rigid window [{from:.1}, {:.1}] s)",
        f.t_end
    ));
    lines.extend(reading_lines(&r).into_iter().map(|l| format!("  {l}")));
    let study = window_study(&sf, &su);
    for w in &study {
        lines.push(format!(
            "  window {:5.0} s: S_F slope {:.3} [{:.3}, {:.3}] (width {:.3}); truth {:.3}",
            w["seconds"].as_f64().unwrap_or(0.0),
            w["slope"].as_f64().unwrap_or(f64::NAN),
            w["lo"].as_f64().unwrap_or(f64::NAN),
            w["hi"].as_f64().unwrap_or(f64::NAN),
            w["width"].as_f64().unwrap_or(f64::NAN),
            w["truth_slope"].as_f64().unwrap_or(f64::NAN),
        ));
    }
    let v = serde_json::json!({ "reading": r, "window_study": study, "window_s": [from, f.t_end] });
    std::fs::create_dir_all(out.join("probe"))?;
    std::fs::write(out.join("probe").join("summary.json"), serde_json::to_string_pretty(&v)?)?;
    Ok((lines, v))
}

/// The probe recipe flown in-process beside a flight over sockets whose rigid window is no probe
/// flight (the README demo's ≈ 23 s): the same daemon cores on the simulator's
/// clock, in the flight's wind seed and speed (the demo's wind, its box scaled to the probe's
/// ring). First a calm-air flight for the noise floor (unless `--probe-floor` names one), then
/// the wind flight, both into `out/probe-flight/`, read with the recipe's calibration
/// [`A_SAT`] (or `--probe-a-sat`) and printed as `--probe --in-process` prints it.
pub fn fly_beside(a: &Options, out: &Path) -> Result<serde_json::Value> {
    let p = recipe_of(a, out.join("probe-flight"));
    println!(
        "\n==== the probe flight: the probe recipe ({} drones, R_s = {} m, {} s floppy, {} s rigid, h_X rigid {} s⁻²) flown in-process in wind seed {} at {} m/s, the flight above's rigid window being no probe flight (--no-probe-flight to skip; files in {})",
        p.vehicles,
        p.radius,
        p.duration,
        p.rigid_s(),
        p.h_rigid,
        p.wind_seed,
        p.speed,
        p.out.display()
    );
    let floor = match &a.probe_floor {
        Some(file) => file.clone(),
        None => calm_floor(&p)?,
    };
    let f = quietly(&p.out, || fly(&p, Law::Stencil, &p.out, None))??;
    analyze_in_process(&p.out, &f, f.settled_from(), p.probe_a_sat, Some(&floor))
}

/// Runs `f` with this thread's log lines in `dir/daemons.log` rather than on the terminal (as
/// the flight over sockets keeps its daemons' logs in daemon-*.log; the in-process flight runs
/// on this thread).
fn quietly<T>(dir: &Path, f: impl FnOnce() -> T) -> Result<T> {
    std::fs::create_dir_all(dir)?;
    let file = std::fs::File::create(dir.join("daemons.log"))?;
    let log = tracing_subscriber::fmt()
        .with_writer(std::sync::Mutex::new(file))
        .with_ansi(false)
        .with_max_level(tracing::Level::INFO)
        .finish();
    Ok(tracing::subscriber::with_default(log, f))
}

/// The probe recipe's options for the probe flight beside the flight `a`.
fn recipe_of(a: &Options, out: PathBuf) -> Options {
    let mut p = Options {
        wind_seed: a.wind_seed,
        speed: a.speed,
        autopilot: a.autopilot,
        unsigned: a.unsigned,
        out,
        in_process: true,
        probe: true,
        probe_a_sat: Some(a.probe_a_sat.unwrap_or(A_SAT)),
        probe_flight: false,
        ..Options::default()
    };
    apply(&mut p);
    p
}

/// Flies the recipe `p` in calm air into `p.out/calm/` and returns its probe summary, the
/// noise floor (the breathing-free S_F of the instrument alone).
fn calm_floor(p: &Options) -> Result<PathBuf> {
    let calm = Options { speed: 0.0, out: p.out.join("calm"), ..p.clone() };
    println!("probe flight 1 of 2: calm air (the instrument's noise floor)");
    let f = quietly(&calm.out, || fly(&calm, Law::Stencil, &calm.out, None))??;
    read_in_process(&calm.out, &f, f.settled_from(), None, None)?;
    println!("probe flight 2 of 2: wind");
    Ok(calm.out.join("probe").join("summary.json"))
}

/// The noise floor: the probe's S_F bins of a calm-air flight's `probe/summary.json`, the
/// instrument's own structure function (position-estimate noise driven through the loop; the
/// calm flight's S_F with the breathing mode removed, docs/results.md).
fn read_floor(path: &Path) -> Result<Vec<(f64, f64)>> {
    let text = std::fs::read_to_string(path).map_err(|e| DemoError::at(path.display().to_string(), e))?;
    let v: serde_json::Value = serde_json::from_str(&text)?;
    floor_of_summary(&v).ok_or_else(|| DemoError::Flight("no reading.s_f.bins in the floor file".into()))
}

/// S_F's slope interval against the window's length: the first 30, 60, 120, … s of it.
fn window_study(sf: &Series, su: &Series) -> Vec<serde_json::Value> {
    let mut out = Vec::new();
    for secs in [30.0, 60.0, 120.0, 180.0, 240.0, 300.0, 600.0] {
        let n = (secs * SAMPLE_HZ) as usize;
        if n > sf.len() {
            break;
        }
        let (b, t) = (sf.prefix(n).bootstrap(SEED), su.prefix(n).estimate());
        let Some(ci) = b.slope_ci else { continue };
        out.push(serde_json::json!({
            "seconds": secs, "slope": b.slope, "lo": ci.lo, "hi": ci.hi, "width": ci.hi - ci.lo,
            "block_s": b.block_s, "truth_slope": t.slope,
        }));
    }
    out
}
