//! What every bot would be told in a given configuration: the engine of `stencil forces`,
//! used by engineers to check a swarm file before flying and by tests as an oracle.

use serde::{Deserialize, Serialize};

use crate::config::AnySwarm;
use crate::formation::swarm::parse_points;
use crate::formation::{FormationError, Ghosts, Point, ReducedCache, Swarm};

/// `{"positions": [[x, y], …, null, …], "ghosts": [[x, y], …]?}` in slot order; `null` marks
/// a bot whose position is unknown (its neighbours then use the reduced Ω).
#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PositionsFile {
    pub positions: Vec<Option<Vec<f64>>>,
    #[serde(default)]
    pub ghosts: Option<Vec<Vec<f64>>>,
}

#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct BotReport {
    pub slot: usize,
    pub chi: Option<f64>,
    pub force: Option<Vec<f64>>,
    #[serde(skip_serializing_if = "Option::is_none", default)]
    pub error: Option<String>,
}

#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct Report {
    #[serde(rename = "X")]
    pub x: Option<f64>,
    pub model: String,
    pub bots: Vec<BotReport>,
    /// The ghost positions used (Model B), so the caller sees where the fit put them.
    #[serde(skip_serializing_if = "Vec::is_empty", default)]
    pub ghosts: Vec<Vec<f64>>,
}

/// The largest coordinate taken, in the swarm file's units (m for a flying swarm: 10⁹ m is
/// 2.6 × the Moon's distance). Beyond ~10¹⁵⁴ the squares in χ overflow and the answer would
/// be null; long before that the deformation's differences drown in rounding. No drone or
/// pattern is there, so such input is a mistake (a unit slip, a corrupted log) and refused.
pub const MAX_COORDINATE: f64 = 1e9;

/// Evaluates the swarm's active model at the given positions.
pub fn report(swarm: &AnySwarm, input: &PositionsFile) -> Result<Report, FormationError> {
    refuse_absurd(&input.positions.iter().flatten().collect::<Vec<_>>(), "positions")?;
    if let Some(g) = &input.ghosts {
        refuse_absurd(&g.iter().collect::<Vec<_>>(), "ghosts")?;
    }
    let report = match swarm {
        AnySwarm::D2(s) => report_d(s.clone(), input),
        AnySwarm::D3(s) => report_d(s.clone(), input),
    }?;
    let finite = report.x.is_none_or(f64::is_finite)
        && report
            .bots
            .iter()
            .all(|b| b.chi.is_none_or(f64::is_finite) && b.force.iter().flatten().all(|f| f.is_finite()));
    if !finite {
        return Err(FormationError::Parameter {
            what: "positions",
            rule: "a configuration whose forces are finite",
            got: "χ, X or a force overflowed (positions too far apart for the pattern's h_X)".into(),
        });
    }
    Ok(report)
}

fn refuse_absurd(points: &[&Vec<f64>], what: &'static str) -> Result<(), FormationError> {
    let far = points.iter().enumerate().find_map(|(i, p)| p.iter().find(|c| c.abs() > MAX_COORDINATE).map(|c| (i, c)));
    match far {
        Some((i, c)) => Err(FormationError::Parameter {
            what,
            rule: "within ±1e9 of the origin (no drone or pattern is farther)",
            got: format!("point {i} has a coordinate {c:e}"),
        }),
        None => Ok(()),
    }
}

fn report_d<const D: usize>(mut swarm: Swarm<D>, input: &PositionsFile) -> Result<Report, FormationError> {
    let n = swarm.active().len();
    if input.positions.len() != n {
        return Err(FormationError::Length { what: "positions", expected: n, got: input.positions.len() });
    }
    let bots: Vec<Option<Point<D>>> = input
        .positions
        .iter()
        .enumerate()
        .map(|(i, p)| match p {
            None => Ok(None),
            Some(c) => {
                parse_points::<D>(std::slice::from_ref(c), "positions").map(|v| Some(v[0])).map_err(|e| relabel(e, i))
            }
        })
        .collect::<Result<_, _>>()?;
    match &input.ghosts {
        Some(g) => swarm.set_ghosts(Ghosts { positions: parse_points::<D>(g, "ghosts")? })?,
        None => {
            let (reference, known): (Vec<_>, Vec<_>) =
                bots.iter().enumerate().filter_map(|(i, b)| b.map(|b| (swarm.active().reference()[i], b))).unzip();
            let ghost_ref = swarm.formation(crate::formation::Model::Rigid).ghost_reference().to_vec();
            swarm.set_ghosts(Ghosts::fit(&reference, &ghost_ref, &known))?;
        }
    }
    let eval = swarm.active().evaluate_partial(&bots, swarm.ghosts(), &mut ReducedCache::new());
    let bots = (0..n)
        .map(|i| {
            let (force, error) = match &eval.force[i] {
                Ok(f) => (Some(f.iter().copied().collect()), None),
                Err(e) => (None, Some(e.to_string())),
            };
            BotReport { slot: i, chi: eval.chi[i], force, error }
        })
        .collect();
    let ghosts = swarm.ghosts().iter().map(|g| g.iter().copied().collect()).collect();
    Ok(Report { x: eval.x, model: swarm.model().to_string(), bots, ghosts })
}

fn relabel(e: FormationError, i: usize) -> FormationError {
    match e {
        FormationError::NonFinite { .. } => FormationError::NonFinite { index: i },
        other => other,
    }
}
