//! Model B's virtual "stencil": ghost rings that move only rigidly with the real swarm.
//!
//! Main text: r_g ← r_g + V_com δt + Φ δt ẑ × (r_g − R_com), with R_com, V_com the centre of
//! mass and its velocity, Φ the average angular velocity of the real bots.

use nalgebra::{DMatrix, SMatrix};
use serde::{Deserialize, Serialize};

use super::pattern::centroid;
use super::{FormationError, Pattern, Point};

/// Reference ghosts of a ring: an inner ring (ghosts 0..N) and an outer ring (N..2N) at the
/// bots' angles, radii `inner` and `outer` (the paper's figure: R_s ∓ the arc spacing).
pub fn ring_ghosts<const D: usize>(pattern: &Pattern<D>, inner: f64, outer: f64) -> Vec<Point<D>> {
    let c = pattern.centroid();
    let radial = |r: f64| pattern.points().iter().map(move |p| c + (p - c).normalize() * r);
    radial(inner).chain(radial(outer)).collect()
}

/// Ghost shells for an arbitrary pattern: each reference point pushed radially (from the
/// centroid) in and out by `offset` — ghosts 0..N inside, N..2N outside. The ring case with
/// `offset` = arc spacing reproduces [`ring_ghosts`].
pub fn shell_ghosts<const D: usize>(pattern: &Pattern<D>, offset: f64) -> Result<Vec<Point<D>>, FormationError> {
    let c = pattern.centroid();
    let mut inner = Vec::with_capacity(pattern.len());
    let mut outer = Vec::with_capacity(pattern.len());
    for (i, p) in pattern.points().iter().enumerate() {
        let r = p - c;
        let len = r.norm();
        if len <= offset {
            return Err(FormationError::Parameter {
                what: "ghost shell offset",
                rule: "smaller than every bot's distance from the centroid",
                got: format!("{offset} (bot {i} is at {len})"),
            });
        }
        inner.push(c + r * ((len - offset) / len));
        outer.push(c + r * ((len + offset) / len));
    }
    inner.extend(outer);
    Ok(inner)
}

/// How ghost positions are advanced in time.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum GhostUpdate {
    /// The main text's first-order formula, applied to positions as printed. It dilates the
    /// frame by (Φδt)²/2 per step; default for reproducing the paper.
    #[default]
    Literal,
    /// An exact rotation by Φδt about R_com plus translation: stays exactly rigid.
    Exact,
}

/// How Φ, "the average angular velocity of the actual swarm", is estimated.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum SpinEstimate {
    /// The mean over bots of each bot's angular velocity about R_com (literal reading; 2-D).
    /// In 3-D it falls back to [`SpinEstimate::RigidFit`].
    #[default]
    MeanOfBots,
    /// The rigid-body fit ω = J⁻¹ L (2-D: Φ = Σ x×v / Σ|x|²).
    RigidFit,
}

/// The swarm's rigid motion: centre of mass, its velocity, and the angular velocity as a
/// skew-symmetric matrix W (W x = Φ ẑ × x in 2-D).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RigidMotion<const D: usize> {
    pub com: Point<D>,
    pub v_com: Point<D>,
    pub spin: SMatrix<f64, D, D>,
}

impl<const D: usize> RigidMotion<D> {
    /// Measures R_com, V_com and Φ from the real bots' positions and velocities.
    pub fn of_swarm(positions: &[Point<D>], velocities: &[Point<D>], estimate: SpinEstimate) -> Self {
        let com = centroid(positions);
        let v_com = centroid(velocities);
        let rel = positions.iter().zip(velocities).map(|(r, v)| (r - com, v - v_com));
        let spin = if D == 2 {
            let phi = match estimate {
                SpinEstimate::MeanOfBots => {
                    let w: Vec<f64> = rel
                        .filter(|(x, _)| x.norm_squared() > 0.0)
                        .map(|(x, v)| cross2(&x, &v) / x.norm_squared())
                        .collect();
                    w.iter().sum::<f64>() / w.len().max(1) as f64
                }
                SpinEstimate::RigidFit => {
                    let (l, i) = rel.fold((0.0, 0.0), |(l, i), (x, v)| (l + cross2(&x, &v), i + x.norm_squared()));
                    if i > 0.0 {
                        l / i
                    } else {
                        0.0
                    }
                }
            };
            skew2(phi)
        } else {
            rigid_fit_spin(rel)
        };
        Self { com, v_com, spin }
    }
}

fn cross2<const D: usize>(x: &Point<D>, v: &Point<D>) -> f64 {
    x[0] * v[1] - x[1] * v[0]
}

fn skew2<const D: usize>(phi: f64) -> SMatrix<f64, D, D> {
    let mut w = SMatrix::<f64, D, D>::zeros();
    w[(0, 1)] = -phi;
    w[(1, 0)] = phi;
    w
}

/// Best-fit skew W minimising Σ|v − W x|²: in 3-D, ω = J⁻¹ L with J = Σ(|x|² I − x xᵀ).
fn rigid_fit_spin<const D: usize>(rel: impl Iterator<Item = (Point<D>, Point<D>)>) -> SMatrix<f64, D, D> {
    let mut w = SMatrix::<f64, D, D>::zeros();
    if D != 3 {
        return w;
    }
    let (mut l, mut j) = (nalgebra::Vector3::zeros(), nalgebra::Matrix3::zeros());
    for (x, v) in rel {
        let x3 = nalgebra::Vector3::new(x[0], x[1], x[2]);
        let v3 = nalgebra::Vector3::new(v[0], v[1], v[2]);
        l += x3.cross(&v3);
        j += nalgebra::Matrix3::identity() * x3.norm_squared() - x3 * x3.transpose();
    }
    let omega = j.try_inverse().map(|ji| ji * l).unwrap_or_default();
    let sk = omega.cross_matrix();
    for r in 0..3 {
        for c in 0..3 {
            w[(r, c)] = sk[(r, c)];
        }
    }
    w
}

/// The current positions of Model B's ghosts.
#[derive(Clone, Debug, PartialEq)]
pub struct Ghosts<const D: usize> {
    pub positions: Vec<Point<D>>,
}

impl<const D: usize> Ghosts<D> {
    /// Ghosts at their reference positions.
    pub fn at_reference(reference: &[Point<D>]) -> Self {
        Self { positions: reference.to_vec() }
    }

    /// Places the ghosts by the best rigid fit (Kabsch) of the bots' reference to their
    /// current positions, so that switching into Model B starts from the nearest rigid frame.
    pub fn fit(bot_reference: &[Point<D>], ghost_reference: &[Point<D>], current: &[Point<D>]) -> Self {
        let (rot, c_ref, c_now) = kabsch(bot_reference, current);
        Self { positions: ghost_reference.iter().map(|g| rot * (g - c_ref) + c_now).collect() }
    }

    /// Advances the frame by one step of the swarm's rigid motion.
    pub fn advance(&mut self, motion: &RigidMotion<D>, dt: f64, update: GhostUpdate) {
        match update {
            GhostUpdate::Literal => {
                for g in &mut self.positions {
                    *g += motion.v_com * dt + motion.spin * (*g - motion.com) * dt;
                }
            }
            GhostUpdate::Exact => {
                let rot = exp_skew(&(motion.spin * dt));
                for g in &mut self.positions {
                    *g = motion.com + motion.v_com * dt + rot * (*g - motion.com);
                }
            }
        }
    }
}

/// exp(W) for a skew-symmetric W: a rotation matrix.
fn exp_skew<const D: usize>(w: &SMatrix<f64, D, D>) -> SMatrix<f64, D, D> {
    let e = DMatrix::from_column_slice(D, D, w.as_slice()).exp();
    SMatrix::<f64, D, D>::from_column_slice(e.as_slice())
}

/// Kabsch: the rotation `rot` with current ≈ rot (reference − c_ref) + c_now.
pub fn kabsch<const D: usize>(
    reference: &[Point<D>],
    current: &[Point<D>],
) -> (SMatrix<f64, D, D>, Point<D>, Point<D>) {
    let (c_ref, c_now) = (centroid(reference), centroid(current));
    let mut h = DMatrix::<f64>::zeros(D, D);
    for (r, x) in reference.iter().zip(current) {
        let (a, b) = (r - c_ref, x - c_now);
        for i in 0..D {
            for j in 0..D {
                h[(i, j)] += a[i] * b[j];
            }
        }
    }
    let svd = h.svd(true, true);
    let (u, vt) = (svd.u.expect("u requested"), svd.v_t.expect("v_t requested"));
    let v = vt.transpose();
    let mut s = DMatrix::<f64>::identity(D, D);
    if (&v * u.transpose()).determinant() < 0.0 {
        s[(D - 1, D - 1)] = -1.0;
    }
    let rot = v * s * u.transpose();
    (SMatrix::<f64, D, D>::from_column_slice(rot.as_slice()), c_ref, c_now)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn kabsch_recovers_a_rotation_and_translation() {
        let p = Pattern::ring(12, 1.0).unwrap();
        let rot = nalgebra::Rotation2::new(0.7);
        let t = Point::<2>::new(3.0, -1.0);
        let now: Vec<_> = p.points().iter().map(|r| rot * r + t).collect();
        let g = ring_ghosts(&p, 0.8, 1.2);
        let fit = Ghosts::fit(p.points(), &g, &now);
        for (a, b) in fit.positions.iter().zip(&g) {
            assert!((a - (rot * b + t)).norm() < 1e-12);
        }
    }

    #[test]
    fn exact_update_stays_rigid_literal_dilates_at_second_order() {
        let p = Pattern::ring(8, 1.0).unwrap();
        let motion = RigidMotion { com: Point::<2>::zeros(), v_com: Point::<2>::zeros(), spin: skew2(1.0) };
        let mut exact = Ghosts::at_reference(p.points());
        let mut lit = exact.clone();
        for _ in 0..1000 {
            exact.advance(&motion, 1e-3, GhostUpdate::Exact);
            lit.advance(&motion, 1e-3, GhostUpdate::Literal);
        }
        assert!((exact.positions[0].norm() - 1.0).abs() < 1e-12);
        // (1 + (Φδt)²)^(1000/2) − 1 ≈ 5e-4
        assert!((lit.positions[0].norm() - 1.0 - 5e-4).abs() < 1e-5);
        let ang = exact.positions[0][1].atan2(exact.positions[0][0]);
        assert!((ang - 1.0).abs() < 1e-12);
    }

    #[test]
    fn spin_estimates_agree_for_a_rigidly_rotating_ring() {
        let p = Pattern::ring(16, 2.0).unwrap();
        let v: Vec<_> = p.points().iter().map(|r| Point::<2>::new(-r[1], r[0]) * 0.3).collect();
        for e in [SpinEstimate::MeanOfBots, SpinEstimate::RigidFit] {
            let m = RigidMotion::of_swarm(p.points(), &v, e);
            assert!((m.spin[(1, 0)] - 0.3).abs() < 1e-12);
        }
    }
}
