//! The stencil's normal modes on a pattern, from the formation core itself (eqs. S9–S11): the
//! force is linear in the displacements u = r − R, F = h_X G u, with G = ∇²(N X) (N X = ½ uᵀGu),
//! and the daemon's non-affine damping is F_d = −c G v (`formation::damping`). G's eigenvectors
//! are the modes a bot-level model decouples into; its zero modes are what the model leaves
//! free (Model A: the global affine maps; Model B: translation and rotation, the ghosts' rigid
//! fit). Model A's affine hold acts on the four non-translation affine fields only.
//!
//! G is built by central differences of the daemon's own force (`force_on_partial`, Model B's
//! ghosts re-fitted by Kabsch to every displaced configuration, as the daemon does), so the
//! modes are those of the code that flies, not of a re-derivation. Pure.

use nalgebra::{DMatrix, DVector, SymmetricEigen};

use crate::formation::swarm::{floppy, rigid, FloppySpec, RigidSpec};
use crate::formation::{Formation, FormationError, Ghosts, Model, Pattern, Point, ReducedCache};

/// Relative eigenvalue below which a mode counts as free (a zero mode of G).
const ZERO_MODE: f64 = 1e-6;

/// What acts on a mode besides the wind and the noise.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Kind {
    /// Translation of the whole pattern: no model resists it.
    Translation,
    /// Model A: a non-translation global affine field (dilation, shear, rotation); Model B: the
    /// rotation. Free of the stencil; Model A's affine hold acts here.
    Affine,
    /// A non-affine mode with G's eigenvalue `Mode::lambda` > 0.
    NonAffine,
}

/// One normal mode: a unit vector over the 2N coordinates (x then y per vehicle).
#[derive(Clone, Debug)]
pub struct Mode {
    pub kind: Kind,
    /// Eigenvalue of G (dimensionless: G is per unit |h_X|).
    pub lambda: f64,
    pub vector: DVector<f64>,
}

/// The modes of one model on one pattern, with its asymmetry (Model B's force with re-fitted
/// ghosts is not exactly a gradient, so G is symmetrised; `asymmetry` = |G − Gᵀ|/|G|).
#[derive(Clone, Debug)]
pub struct Modes {
    pub model: Model,
    pub reference: Vec<Point<2>>,
    pub modes: Vec<Mode>,
    pub asymmetry: f64,
}

impl Modes {
    /// The modes of `model` on `pattern` with the default ring neighbourhoods and ghosts.
    pub fn of(pattern: &Pattern<2>, model: Model) -> Result<Self, FormationError> {
        let formation = match model {
            Model::Floppy => floppy(pattern, &FloppySpec { h_x: -1.0, neighbours: None })?,
            Model::Rigid => rigid(pattern, &RigidSpec::with_h_x(-1.0))?,
        };
        Ok(Self::of_formation(&formation, model))
    }

    /// The modes of a built 2-D formation (a swarm file's own neighbourhoods and ghosts).
    pub fn of_formation(formation: &Formation<2>, model: Model) -> Self {
        let g = stiffness_matrix(formation) / formation.h_x().abs().max(f64::MIN_POSITIVE);
        let asym = (&g - g.transpose()).norm() / g.norm().max(f64::MIN_POSITIVE);
        let sym = (&g + g.transpose()) * 0.5;
        let reference = formation.reference().to_vec();
        let modes = decompose(&sym, &reference, model);
        Self { model, reference, modes, asymmetry: asym }
    }

    /// The largest eigenvalue of G: the stiffest mode, which sets the stability limit.
    pub fn lambda_max(&self) -> f64 {
        self.modes.iter().map(|m| m.lambda).fold(0.0, f64::max)
    }

    pub fn len(&self) -> usize {
        self.reference.len()
    }

    pub fn is_empty(&self) -> bool {
        self.reference.is_empty()
    }
}

/// −∂F/∂u at the reference (|h_X| G: positive semi-definite), 2N × 2N.
fn stiffness_matrix(f: &Formation<2>) -> DMatrix<f64> {
    let r = f.reference();
    let n = r.len();
    let scale = r.iter().map(|p| p.norm()).fold(1e-3, f64::max);
    let eps = 1e-5 * scale;
    let mut cache = ReducedCache::new();
    let mut forces = |pos: &[Point<2>]| -> DVector<f64> {
        let ghosts = if f.ghost_reference().is_empty() {
            Vec::new()
        } else {
            Ghosts::fit(r, f.ghost_reference(), pos).positions
        };
        let bots: Vec<Option<Point<2>>> = pos.iter().copied().map(Some).collect();
        let mut out = DVector::zeros(2 * n);
        for i in 0..n {
            // Every member is present, so the full neighbourhoods are used: cannot fail.
            let fi = f.force_on_partial(i, &bots, &ghosts, &mut cache).unwrap_or_else(|_| Point::<2>::zeros());
            out[2 * i] = fi.x;
            out[2 * i + 1] = fi.y;
        }
        out
    };
    let mut g = DMatrix::zeros(2 * n, 2 * n);
    for col in 0..2 * n {
        let mut plus = r.to_vec();
        let mut minus = r.to_vec();
        plus[col / 2][col % 2] += eps;
        minus[col / 2][col % 2] -= eps;
        let d = (forces(&plus) - forces(&minus)) / (2.0 * eps);
        g.set_column(col, &(-d));
    }
    g
}

/// Orthonormal columns spanning the translations and the free affine fields of `model`.
fn free_fields(reference: &[Point<2>], model: Model) -> (DMatrix<f64>, DMatrix<f64>) {
    let n = reference.len();
    let c = reference.iter().sum::<Point<2>>() / n as f64;
    let field = |f: &dyn Fn(Point<2>) -> Point<2>| {
        DVector::from_iterator(
            2 * n,
            reference.iter().flat_map(|p| {
                let v = f(p - c);
                [v.x, v.y]
            }),
        )
    };
    let t = vec![field(&|_| Point::<2>::new(1.0, 0.0)), field(&|_| Point::<2>::new(0.0, 1.0))];
    let a: Vec<DVector<f64>> = match model {
        Model::Floppy => vec![
            field(&|d| Point::<2>::new(d.x, 0.0)),
            field(&|d| Point::<2>::new(d.y, 0.0)),
            field(&|d| Point::<2>::new(0.0, d.x)),
            field(&|d| Point::<2>::new(0.0, d.y)),
        ],
        Model::Rigid => vec![field(&|d| Point::<2>::new(-d.y, d.x))],
    };
    (orthonormal(&t), orthonormal(&a))
}

fn orthonormal(cols: &[DVector<f64>]) -> DMatrix<f64> {
    let m = DMatrix::from_columns(cols);
    m.qr().q()
}

/// Splits G's spectrum into the translation, free-affine and non-affine modes.
fn decompose(g: &DMatrix<f64>, reference: &[Point<2>], model: Model) -> Vec<Mode> {
    let (t, a) = free_fields(reference, model);
    let free =
        DMatrix::from_columns(&t.column_iter().chain(a.column_iter()).map(|c| c.into_owned()).collect::<Vec<_>>());
    // Project the free fields out before the eigen-decomposition, so the non-affine modes are
    // exactly orthogonal to them even where G's zero modes are nearly degenerate.
    let proj = DMatrix::identity(g.nrows(), g.nrows()) - &free * free.transpose();
    let eig = SymmetricEigen::new(&proj * g * &proj);
    let top = eig.eigenvalues.iter().copied().fold(0.0, f64::max);
    let mut modes: Vec<Mode> =
        t.column_iter().map(|c| Mode { kind: Kind::Translation, lambda: 0.0, vector: c.into_owned() }).collect();
    modes.extend(a.column_iter().map(|c| Mode { kind: Kind::Affine, lambda: 0.0, vector: c.into_owned() }));
    for (k, &l) in eig.eigenvalues.iter().enumerate() {
        if l > ZERO_MODE * top {
            modes.push(Mode { kind: Kind::NonAffine, lambda: l, vector: eig.eigenvectors.column(k).into_owned() });
        }
    }
    modes
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn mode_counts_follow_the_models_free_motions() {
        let p = Pattern::ring(16, 8.0).unwrap();
        let a = Modes::of(&p, Model::Floppy).unwrap();
        let b = Modes::of(&p, Model::Rigid).unwrap();
        let count = |m: &Modes, k: Kind| m.modes.iter().filter(|x| x.kind == k).count();
        assert_eq!((count(&a, Kind::Translation), count(&a, Kind::Affine), count(&a, Kind::NonAffine)), (2, 4, 26));
        assert_eq!((count(&b, Kind::Translation), count(&b, Kind::Affine), count(&b, Kind::NonAffine)), (2, 1, 29));
        assert!(a.asymmetry < 1e-6, "Model A's force is a gradient: {}", a.asymmetry);
    }

    #[test]
    fn stiffness_matches_the_force_on_a_displaced_mode() {
        // F = −|h_X| G u: displacing along a non-affine mode gives F = −|h_X| λ u on that mode.
        let p = Pattern::ring(12, 8.0).unwrap();
        let modes = Modes::of(&p, Model::Floppy).unwrap();
        let f = floppy(&p, &FloppySpec { h_x: -0.5, neighbours: None }).unwrap();
        let m = modes.modes.iter().rfind(|m| m.kind == Kind::NonAffine).unwrap();
        let amp = 1e-3;
        let pos: Vec<Option<Point<2>>> = (0..12)
            .map(|i| Some(p.points()[i] + Point::<2>::new(m.vector[2 * i], m.vector[2 * i + 1]) * amp))
            .collect();
        let mut cache = ReducedCache::new();
        for i in 0..12 {
            let fi = f.force_on_partial(i, &pos, &[], &mut cache).unwrap();
            let expect = Point::<2>::new(m.vector[2 * i], m.vector[2 * i + 1]) * (-0.5 * m.lambda * amp);
            assert!((fi - expect).norm() < 1e-9, "{fi:?} vs {expect:?}");
        }
    }
}
