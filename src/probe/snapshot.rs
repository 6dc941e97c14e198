//! What the ground can say about the swarm from one set of status rows: every slot's position,
//! its reference placed by the best rigid fit, the pattern's affine fit, X of both models, and
//! the non-affine force on every bot (the same function the daemons fly, `crate::inspect`),
//! as vectors — the status stream carries only |F|. Pure: rows in, numbers out.

use serde::Serialize;

use crate::config::{AnySwarm, SwarmFile};
use crate::formation::ghosts::kabsch;
use crate::formation::{Ghosts, Model, Point, Swarm};
use crate::ground::Row;
use crate::inspect::{report, PositionsFile};

/// The swarm's two models, built once from the swarm file.
pub struct Models {
    pub floppy: AnySwarm,
    pub rigid: AnySwarm,
    /// Model A's formation (for X and the reference); 2-D only.
    pub swarm: Swarm<2>,
    pub roster: Vec<u8>,
}

/// Errors building the models.
#[derive(Debug, thiserror::Error)]
pub enum ModelsError {
    #[error(transparent)]
    Config(#[from] crate::config::ConfigError),
    #[error("the view and the probe handle 2-D patterns only")]
    NotPlanar,
}

impl Models {
    pub fn new(file: &SwarmFile) -> Result<Self, ModelsError> {
        let with = |m: Model| {
            let mut f = file.clone();
            f.swarm.model = m;
            f.build()
        };
        let (floppy, rigid) = (with(Model::Floppy)?, with(Model::Rigid)?);
        let AnySwarm::D2(swarm) = floppy.clone() else { return Err(ModelsError::NotPlanar) };
        let roster = file.roster(swarm.active().len()).system_ids;
        Ok(Self { floppy, rigid, swarm, roster })
    }

    pub fn len(&self) -> usize {
        self.roster.len()
    }

    pub fn is_empty(&self) -> bool {
        self.roster.is_empty()
    }

    /// Slot of a system id.
    pub fn slot(&self, sysid: u8) -> Option<usize> {
        self.roster.iter().position(|&id| id == sysid)
    }
}

/// One slot at one instant.
#[derive(Clone, Debug, Default, Serialize)]
pub struct Slot {
    pub slot: usize,
    pub sysid: u8,
    /// (north, east), m, swarm frame.
    pub pos: Option<[f64; 2]>,
    /// The slot's reference, placed by the best rigid fit of the pattern to the positions.
    pub reference: Option<[f64; 2]>,
    /// The slot's image under the best affine fit.
    pub affine: Option<[f64; 2]>,
    /// The non-affine force of the model flown, per unit mass (m s⁻²), computed at the ground.
    pub force: Option<[f64; 2]>,
    /// The daemon's own report: |F|/m (m s⁻²), χ_i (m²), X (m²).
    pub force_abs: Option<f64>,
    pub chi: Option<f64>,
    pub x: Option<f64>,
    pub phase: Option<String>,
    pub model: Option<String>,
    pub holding: bool,
    pub age_s: Option<f64>,
    pub stale: bool,
}

/// The swarm at one instant.
#[derive(Clone, Debug, Default, Serialize)]
pub struct Snapshot {
    pub slots: Vec<Slot>,
    /// The model most daemons report.
    pub model: Option<String>,
    /// X of Model A and of Model B at the known positions (ground-computed; None unless every
    /// slot's position is known and fresh), m² per bot.
    pub x_floppy: Option<f64>,
    pub x_rigid: Option<f64>,
    /// Mean of the daemons' own X reports, m².
    pub x_daemons: Option<f64>,
    /// The affine fit p ≈ A r + b: A row-major, b (north, east).
    pub affine: Option<([f64; 4], [f64; 2])>,
}

/// A position older than this is stale (the status rate is 2 Hz).
pub const STALE_S: f64 = 1.5;

fn p2(p: &Point<2>) -> [f64; 2] {
    [p.x, p.y]
}

/// The least-squares affine map p ≈ A r + b (None: fewer than 3 points or degenerate).
pub fn affine_fit(reference: &[Point<2>], pos: &[Point<2>]) -> Option<(nalgebra::Matrix2<f64>, Point<2>)> {
    if reference.len() < 3 || reference.len() != pos.len() {
        return None;
    }
    let mut m = nalgebra::Matrix3::<f64>::zeros();
    let mut rhs = nalgebra::Matrix3x2::<f64>::zeros();
    for (r, p) in reference.iter().zip(pos) {
        let h = nalgebra::Vector3::new(r.x, r.y, 1.0);
        m += h * h.transpose();
        rhs += h * p.transpose();
    }
    let sol = m.try_inverse()? * rhs; // 3 × 2: rows A^T (2) and b
    let a = nalgebra::Matrix2::new(sol[(0, 0)], sol[(1, 0)], sol[(0, 1)], sol[(1, 1)]);
    Some((a, Point::<2>::new(sol[(2, 0)], sol[(2, 1)])))
}

/// The forces of `model` on every bot at `pos` (None where the bot is unknown or the force
/// cannot be computed), per unit mass.
pub fn forces(models: &Models, model: Model, pos: &[Option<Point<2>>]) -> Vec<Option<Point<2>>> {
    let swarm = if model == Model::Rigid { &models.rigid } else { &models.floppy };
    let input = PositionsFile { positions: pos.iter().map(|p| p.map(|p| vec![p.x, p.y])).collect(), ghosts: None };
    match report(swarm, &input) {
        Ok(r) => r
            .bots
            .iter()
            .map(|b| b.force.as_ref().filter(|f| f.len() == 2).map(|f| Point::<2>::new(f[0], f[1])))
            .collect(),
        Err(_) => vec![None; pos.len()],
    }
}

/// X of `model` per bot at complete positions (Model B: ghosts by the best rigid fit, as the
/// daemons place them when switching).
pub fn x_of(swarm: &Swarm<2>, model: Model, pos: &[Point<2>]) -> f64 {
    let f = swarm.formation(model);
    let ghosts = match model {
        Model::Floppy => Vec::new(),
        Model::Rigid => Ghosts::fit(f.reference(), f.ghost_reference(), pos).positions,
    };
    f.total_non_affinity(pos, &ghosts) / pos.len() as f64
}

/// The model most of `rows` report.
pub fn majority_model(rows: &[Row]) -> Option<String> {
    let rigid = rows.iter().filter(|r| r.model.as_deref() == Some("rigid")).count();
    let floppy = rows.iter().filter(|r| r.model.as_deref() == Some("floppy")).count();
    match (rigid, floppy) {
        (0, 0) => None,
        (r, f) if r > f => Some("rigid".into()),
        _ => Some("floppy".into()),
    }
}

/// The swarm from status rows (ages filled in, e.g. `Ground::table`). Positions are (north,
/// east) from LOCAL_POSITION_NED, optionally moved on by `extrapolate_s` at the reported
/// velocity (the live view between 2 Hz reports).
pub fn snapshot(models: &Models, rows: &[Row], extrapolate_s: Option<f64>) -> Snapshot {
    let n = models.len();
    let mut slots: Vec<Slot> =
        (0..n).map(|i| Slot { slot: i, sysid: models.roster[i], stale: true, ..Default::default() }).collect();
    for r in rows {
        let Some(i) = models.slot(r.sysid) else { continue };
        let s = &mut slots[i];
        s.age_s = r.position_age_s;
        s.stale = r.position_age_s.is_none_or(|a| a > STALE_S);
        s.pos = r.position.map(|p| {
            let (mut pn, mut pe) = (p[0] as f64, p[1] as f64);
            if let (Some(dt), Some(v), Some(age)) = (extrapolate_s, r.velocity, r.position_age_s) {
                let k = dt.min(age).clamp(0.0, 0.5);
                pn += v[0] as f64 * k;
                pe += v[1] as f64 * k;
            }
            [pn, pe]
        });
        s.force_abs = r.force.map(f64::from).filter(|v| v.is_finite());
        s.chi = r.chi.map(f64::from).filter(|v| v.is_finite());
        s.x = r.x.map(f64::from).filter(|v| v.is_finite());
        s.phase = r.phase.clone();
        s.model = r.model.clone();
        s.holding = r.holding;
    }
    let model = majority_model(rows);
    let pos: Vec<Option<Point<2>>> =
        slots.iter().map(|s| s.pos.filter(|_| !s.stale).map(|p| Point::<2>::new(p[0], p[1]))).collect();
    let reference = models.swarm.formation(Model::Floppy).reference();
    let (known_ref, known): (Vec<Point<2>>, Vec<Point<2>>) =
        pos.iter().enumerate().filter_map(|(i, p)| p.map(|p| (reference[i], p))).unzip();
    let mut snap = Snapshot { model: model.clone(), ..Default::default() };
    if known.len() >= 3 {
        let (rot, c_ref, c_now) = kabsch(&known_ref, &known);
        for (i, s) in slots.iter_mut().enumerate() {
            s.reference = Some(p2(&(rot * (reference[i] - c_ref) + c_now)));
        }
        if let Some((a, b)) = affine_fit(&known_ref, &known) {
            for (i, s) in slots.iter_mut().enumerate() {
                s.affine = Some(p2(&(a * reference[i] + b)));
            }
            snap.affine = Some(([a[(0, 0)], a[(0, 1)], a[(1, 0)], a[(1, 1)]], [b.x, b.y]));
        }
        let m = if model.as_deref() == Some("rigid") { Model::Rigid } else { Model::Floppy };
        for (s, f) in slots.iter_mut().zip(forces(models, m, &pos)) {
            s.force = f.map(|f| p2(&f));
        }
    }
    if known.len() == n {
        snap.x_floppy = Some(x_of(&models.swarm, Model::Floppy, &known));
        snap.x_rigid = Some(x_of(&models.swarm, Model::Rigid, &known));
    }
    let xs: Vec<f64> = slots.iter().filter_map(|s| s.x).collect();
    snap.x_daemons = (!xs.is_empty()).then(|| xs.iter().sum::<f64>() / xs.len() as f64);
    snap.slots = slots;
    snap
}

#[cfg(test)]
mod tests {
    use super::*;

    fn ring_file(n: usize) -> SwarmFile {
        let text = format!(
            "[swarm]\nname = \"t\"\nmodel = \"floppy\"\n[pattern]\nshape = \"ring\"\nbots = {n}\nradius = 5.0\n[floppy]\nh_x = -1.0\n[rigid]\nh_x = -1.0\n"
        );
        SwarmFile::parse(&text, std::path::Path::new("ring.toml")).unwrap()
    }

    #[test]
    fn the_affine_fit_recovers_a_shear_and_the_forces_vanish_on_the_reference() {
        let file = ring_file(8);
        let models = Models::new(&file).unwrap();
        let reference = models.swarm.formation(Model::Floppy).reference().to_vec();
        let a = nalgebra::Matrix2::new(1.2, 0.3, -0.1, 0.9);
        let b = Point::<2>::new(4.0, -2.0);
        let sheared: Vec<Point<2>> = reference.iter().map(|r| a * r + b).collect();
        let (fa, fb) = affine_fit(&reference, &sheared).unwrap();
        assert!((fa - a).norm() < 1e-9 && (fb - b).norm() < 1e-9);
        // Rows at the reference shifted: both models' X and every force vanish.
        let rows: Vec<Row> = reference
            .iter()
            .enumerate()
            .map(|(i, r)| Row {
                sysid: models.roster[i],
                model: Some("rigid".into()),
                position: Some([(r.x + 10.0) as f32, (r.y - 3.0) as f32, -10.0]),
                position_age_s: Some(0.1),
                ..Default::default()
            })
            .collect();
        let s = snapshot(&models, &rows, None);
        assert_eq!(s.model.as_deref(), Some("rigid"));
        assert!(s.x_floppy.unwrap() < 1e-9 && s.x_rigid.unwrap() < 1e-9, "{s:?}");
        for sl in &s.slots {
            let f = sl.force.unwrap();
            assert!(f[0].hypot(f[1]) < 1e-4, "{f:?}");
            assert!(!sl.stale);
        }
        // The sheared ring: Model A does not mind, Model B does, and its forces do not vanish.
        let rows: Vec<Row> = rows
            .iter()
            .zip(&sheared)
            .map(|(r, p)| Row { position: Some([p.x as f32, p.y as f32, -10.0]), ..r.clone() })
            .collect();
        let s = snapshot(&models, &rows, None);
        assert!(s.x_floppy.unwrap() < 1e-6 && s.x_rigid.unwrap() > 0.01, "{s:?}");
        assert!(s.slots.iter().any(|sl| sl.force.is_some_and(|f| f[0].hypot(f[1]) > 1e-3)));
    }

    #[test]
    fn a_silent_or_old_slot_is_stale() {
        let models = Models::new(&ring_file(6)).unwrap();
        let rows =
            vec![Row { sysid: 1, position: Some([0.0, 0.0, 0.0]), position_age_s: Some(3.0), ..Default::default() }];
        let s = snapshot(&models, &rows, None);
        assert!(s.slots.iter().all(|sl| sl.stale));
        assert!(s.x_floppy.is_none());
    }
}
