//! A pattern with both models' reference data, switchable at run time. The seed: "the
//! difference is only in the reference configurations" — switching changes which projectors
//! are used and, into Model B, places the ghosts by the best rigid fit to where the bots are.

use serde::{Deserialize, Serialize};

use super::ghosts::{ring_ghosts, shell_ghosts};
use super::neighbourhood::{k_nearest, k_nearest_with_ghosts, ring_floppy, ring_rigid};
use super::{Evaluation, Formation, FormationError, GhostUpdate, Ghosts, Pattern, Point, RigidMotion, SpinEstimate};

/// Model A ("floppy") or Model B ("rigid").
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Model {
    Floppy,
    Rigid,
}

impl std::fmt::Display for Model {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            Model::Floppy => "floppy",
            Model::Rigid => "rigid",
        })
    }
}

impl std::str::FromStr for Model {
    type Err = UnknownModel;
    fn from_str(s: &str) -> Result<Self, UnknownModel> {
        match s {
            "floppy" | "a" | "A" => Ok(Model::Floppy),
            "rigid" | "b" | "B" => Ok(Model::Rigid),
            _ => Err(UnknownModel(s.to_string())),
        }
    }
}

/// A name that is no model.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
#[error("unknown model {0:?}: expected floppy or rigid")]
pub struct UnknownModel(pub String);

/// Model A parameters.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FloppySpec {
    /// h_X (kg s⁻², per unit mass s⁻²); negative suppresses non-affinity.
    pub h_x: f64,
    /// k nearest neighbours for a non-ring pattern (default 2d; a ring uses i±1, i±2).
    #[serde(default)]
    pub neighbours: Option<usize>,
}

/// Model B parameters.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RigidSpec {
    pub h_x: f64,
    /// Ring only: inner ghost ring radius (default R_s − a, a = 2πR_s/N the arc spacing, or
    /// R_s/2 for N ≤ 6: [`ghost_offset`]).
    #[serde(default)]
    pub inner_radius: Option<f64>,
    /// Ring only: outer ghost ring radius (default R_s + a, as the inner).
    #[serde(default)]
    pub outer_radius: Option<f64>,
    /// Non-ring patterns: radial offset of the ghost shells (default: the smallest spacing).
    #[serde(default)]
    pub ghost_offset: Option<f64>,
    /// Non-ring patterns: explicit ghost reference points instead of shells.
    #[serde(default)]
    pub ghosts: Option<Vec<Vec<f64>>>,
    /// Non-ring patterns: nearest bots in Ω (default 2 in 2-D, 4 in 3-D).
    #[serde(default)]
    pub neighbour_bots: Option<usize>,
    /// Non-ring patterns: nearest ghosts in Ω (default 6 in 2-D, 12 in 3-D).
    #[serde(default)]
    pub neighbour_ghosts: Option<usize>,
    #[serde(default)]
    pub ghost_update: GhostUpdate,
    #[serde(default)]
    pub spin: SpinEstimate,
}

impl RigidSpec {
    pub fn with_h_x(h_x: f64) -> Self {
        Self {
            h_x,
            inner_radius: None,
            outer_radius: None,
            ghost_offset: None,
            ghosts: None,
            neighbour_bots: None,
            neighbour_ghosts: None,
            ghost_update: GhostUpdate::default(),
            spin: SpinEstimate::default(),
        }
    }
}

/// Model A's reference data for a pattern.
pub fn floppy<const D: usize>(pattern: &Pattern<D>, spec: &FloppySpec) -> Result<Formation<D>, FormationError> {
    let hoods = match (pattern.ring_radius(), spec.neighbours) {
        (Some(_), None) => ring_floppy(pattern.len())?,
        (_, k) => k_nearest(pattern, k.unwrap_or(2 * D))?,
    };
    Formation::new(pattern.points().to_vec(), Vec::new(), hoods, spec.h_x)
}

/// The default radial offset of a ring's ghost rings: the arc spacing a = 2πR_s/N (the
/// paper's construction), or R_s/2 when a ≥ R_s (N ≤ 6), where R_s − a would put the inner
/// ghost ring at or through the centre.
pub fn ghost_offset(r: f64, n: usize) -> f64 {
    let a = std::f64::consts::TAU * r / n as f64;
    if a < r {
        a
    } else {
        r / 2.0
    }
}

/// Model B's reference data (ghosts and Ω) for a pattern.
pub fn rigid<const D: usize>(pattern: &Pattern<D>, spec: &RigidSpec) -> Result<Formation<D>, FormationError> {
    let ring = pattern.ring_radius().filter(|_| spec.ghosts.is_none() && spec.ghost_offset.is_none());
    let (ghosts, hoods) = if let Some(r) = ring {
        let (inner, outer) = (
            spec.inner_radius.unwrap_or(r - ghost_offset(r, pattern.len())),
            spec.outer_radius.unwrap_or(r + ghost_offset(r, pattern.len())),
        );
        if !(inner > 0.0 && inner < r && outer > r && outer.is_finite()) {
            return Err(FormationError::Parameter {
                what: "ghost ring radii",
                rule: "0 < inner < R_s < outer",
                got: format!("inner {inner}, outer {outer}, R_s {r}"),
            });
        }
        (ring_ghosts(pattern, inner, outer), ring_rigid(pattern.len())?)
    } else {
        let ghosts = match &spec.ghosts {
            Some(list) => parse_points::<D>(list, "rigid.ghosts")?,
            None => shell_ghosts(pattern, spec.ghost_offset.unwrap_or_else(|| pattern.min_spacing()))?,
        };
        let kb = spec.neighbour_bots.unwrap_or(if D == 2 { 2 } else { 4 });
        let kg = spec.neighbour_ghosts.unwrap_or(if D == 2 { 6 } else { 12 }).min(ghosts.len());
        let hoods = k_nearest_with_ghosts(pattern, &ghosts, kb, kg)?;
        (ghosts, hoods)
    };
    Formation::new(pattern.points().to_vec(), ghosts, hoods, spec.h_x)
}

/// Points given as lists of D coordinates.
pub fn parse_points<const D: usize>(list: &[Vec<f64>], what: &'static str) -> Result<Vec<Point<D>>, FormationError> {
    list.iter()
        .enumerate()
        .map(|(i, c)| {
            if c.len() != D {
                return Err(FormationError::Parameter {
                    what,
                    rule: "points with as many coordinates as the pattern's dimension",
                    got: format!("point {i} has {} coordinates, dimension is {D}", c.len()),
                });
            }
            if !c.iter().all(|x| x.is_finite()) {
                return Err(FormationError::NonFinite { index: i });
            }
            Ok(Point::<D>::from_column_slice(c))
        })
        .collect()
}

/// A swarm's formation controller: both models precomputed, one active, Model B's ghosts.
#[derive(Clone, Debug)]
pub struct Swarm<const D: usize> {
    floppy: Formation<D>,
    rigid: Formation<D>,
    model: Model,
    ghosts: Ghosts<D>,
    update: GhostUpdate,
    spin: SpinEstimate,
}

impl<const D: usize> Swarm<D> {
    pub fn new(pattern: &Pattern<D>, f: &FloppySpec, r: &RigidSpec, model: Model) -> Result<Self, FormationError> {
        Ok(Self::from_formations(floppy(pattern, f)?, rigid(pattern, r)?, model, r))
    }

    /// From already-built reference data (`r` supplies Model B's ghost-motion options).
    pub fn from_formations(floppy: Formation<D>, rigid: Formation<D>, model: Model, r: &RigidSpec) -> Self {
        let ghosts = Ghosts::at_reference(rigid.ghost_reference());
        Self { floppy, rigid, model, ghosts, update: r.ghost_update, spin: r.spin }
    }

    pub fn model(&self) -> Model {
        self.model
    }

    pub fn formation(&self, model: Model) -> &Formation<D> {
        match model {
            Model::Floppy => &self.floppy,
            Model::Rigid => &self.rigid,
        }
    }

    /// The active model's reference data.
    pub fn active(&self) -> &Formation<D> {
        self.formation(self.model)
    }

    /// Current ghost positions (empty in Model A).
    pub fn ghosts(&self) -> &[Point<D>] {
        match self.model {
            Model::Floppy => &[],
            Model::Rigid => &self.ghosts.positions,
        }
    }

    pub fn set_ghosts(&mut self, ghosts: Ghosts<D>) -> Result<(), FormationError> {
        let expected = self.rigid.ghost_reference().len();
        if ghosts.positions.len() != expected {
            return Err(FormationError::Length { what: "ghosts", expected, got: ghosts.positions.len() });
        }
        self.ghosts = ghosts;
        Ok(())
    }

    /// Places the ghosts by the best rigid fit of the reference to `positions`.
    pub fn fit_ghosts(&mut self, positions: &[Point<D>]) {
        self.ghosts = Ghosts::fit(self.rigid.reference(), self.rigid.ghost_reference(), positions);
    }

    /// Switches model; into rigid, the ghosts are fitted to the current positions first.
    pub fn switch(&mut self, model: Model, positions: &[Point<D>]) {
        if model == Model::Rigid && self.model != Model::Rigid {
            self.fit_ghosts(positions);
        }
        self.model = model;
    }

    /// Moves the ghosts rigidly with the swarm for one step (Model B; no-op in Model A).
    pub fn advance_ghosts(&mut self, positions: &[Point<D>], velocities: &[Point<D>], dt: f64) {
        if self.model == Model::Rigid {
            let motion = RigidMotion::of_swarm(positions, velocities, self.spin);
            self.ghosts.advance(&motion, dt, self.update);
        }
    }

    pub fn evaluate(&self, bots: &[Point<D>], out: &mut Evaluation<D>) {
        self.active().evaluate(bots, self.ghosts(), out);
    }

    pub fn force_on(&self, i: usize, bots: &[Point<D>]) -> Point<D> {
        self.active().force_on(i, bots, self.ghosts())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn small_rings_get_valid_default_ghost_rings_and_larger_ones_the_papers() {
        for n in 5..=6 {
            let p = Pattern::<2>::ring(n, 5.0).unwrap();
            assert!(rigid(&p, &RigidSpec::with_h_x(-1.0)).is_ok(), "N = {n}");
            assert_eq!(ghost_offset(5.0, n), 2.5);
        }
        for n in [7, 16, 32] {
            assert_eq!(ghost_offset(5.0, n), std::f64::consts::TAU * 5.0 / n as f64);
        }
    }
}
