//! The non-affine projector of one neighbourhood, from the reference alone (eqs. S7–S10).
//!
//! With Δ stacked as (j, α) and the affine parameters e as (μ, ν), eq. S8 reads
//! M_{jα,μν} = δ_{αμ} (R_j^ν − R_i^ν), i.e. M = A ⊗ I_d with A the N_Ω × d matrix of reference
//! offsets. Then Q = (MᵀM)⁻¹Mᵀ and P = I − M Q (S10; the seed prints (MMᵀ)⁻¹, which is
//! singular — MMᵀ has rank d² < N_Ω d). Because M = A ⊗ I_d, P = p ⊗ I_d with the N_Ω × N_Ω
//! projector p = I − A (AᵀA)⁻¹ Aᵀ; we store only p, which is d² times smaller and faster.

use nalgebra::DMatrix;

use super::{FormationError, Point};

/// Eigenvalue ratio of AᵀA below which a neighbourhood counts as degenerate.
pub const DEGENERACY_RATIO: f64 = 1e-10;

/// p = I − A(AᵀA)⁻¹Aᵀ for one neighbourhood (eq. S10 in compact form), row-major N_Ω × N_Ω.
#[derive(Clone, Debug, PartialEq)]
pub struct Projection {
    n: usize,
    p: Vec<f64>,
    /// U (N_Ω × d, row-major), orthonormal columns spanning the affine directions: p = I − U Uᵀ.
    basis: Vec<f64>,
    /// Σ_j U_jμ, for Σ_j (pΔ)_j without a second pass.
    basis_colsum: Vec<f64>,
}

impl Projection {
    /// Builds p from the reference offsets R_j − R_i of the members of Ω(`bot`).
    pub fn new<const D: usize>(bot: usize, offsets: &[Point<D>]) -> Result<Self, FormationError> {
        let n = offsets.len();
        if n <= D {
            return Err(FormationError::TooFewNeighbours { bot, n, d: D });
        }
        let a = offset_matrix(offsets);
        let ata = a.transpose() * &a;
        let eig = ata.clone().symmetric_eigen().eigenvalues;
        let (lo, hi) = (eig.min(), eig.max());
        let ratio = if hi > 0.0 { lo / hi } else { 0.0 };
        if ratio.is_nan() || ratio <= DEGENERACY_RATIO {
            return Err(FormationError::Degenerate { bot, d: D, ratio });
        }
        let inv = ata.try_inverse().ok_or(FormationError::Degenerate { bot, d: D, ratio })?;
        let p = DMatrix::identity(n, n) - &a * inv * a.transpose();
        // Store the exactly symmetric part: round-off must not break P = Pᵀ.
        let p = (&p + p.transpose()) * 0.5;
        let u = a.qr().q();
        let basis = (0..n).flat_map(|j| (0..D).map(move |mu| (j, mu))).map(|(j, mu)| u[(j, mu)]).collect();
        let basis_colsum = (0..D).map(|mu| u.column(mu).sum()).collect();
        Ok(Self { n, p: p.transpose().as_slice().to_vec(), basis, basis_colsum })
    }

    /// U with p = I − U Uᵀ: row j holds U_j· (d entries).
    #[inline]
    pub fn basis(&self) -> &[f64] {
        &self.basis
    }

    #[inline]
    pub fn basis_colsum(&self) -> &[f64] {
        &self.basis_colsum
    }

    /// N_Ω, the number of members.
    pub fn len(&self) -> usize {
        self.n
    }

    pub fn is_empty(&self) -> bool {
        self.n == 0
    }

    /// Entry p_{jk}.
    #[inline]
    pub fn get(&self, j: usize, k: usize) -> f64 {
        self.p[j * self.n + k]
    }

    /// Row j of p.
    #[inline]
    pub fn row(&self, j: usize) -> &[f64] {
        &self.p[j * self.n..(j + 1) * self.n]
    }

    /// The full (N_Ω d) × (N_Ω d) operator P = p ⊗ I_d of eq. S10, indexed (jα, kβ).
    pub fn full(&self, d: usize) -> DMatrix<f64> {
        DMatrix::from_fn(self.n * d, self.n * d, |r, c| if r % d == c % d { self.get(r / d, c / d) } else { 0.0 })
    }
}

/// The literal operators of eqs. S8 and S10, built as printed (with the (MᵀM)⁻¹ correction):
/// returns (M, Q, P). Used to check the compact form and for documentation.
pub fn literal<const D: usize>(offsets: &[Point<D>]) -> Option<(DMatrix<f64>, DMatrix<f64>, DMatrix<f64>)> {
    let n = offsets.len();
    // Column index μν ↦ μ D + ν; row index jα ↦ j D + α.
    let m = DMatrix::from_fn(n * D, D * D, |r, c| {
        let (j, alpha) = (r / D, r % D);
        let (mu, nu) = (c / D, c % D);
        if alpha == mu {
            offsets[j][nu]
        } else {
            0.0
        }
    });
    let q = (m.transpose() * &m).try_inverse()? * m.transpose();
    let p = DMatrix::identity(n * D, n * D) - &m * &q;
    Some((m, q, p))
}

fn offset_matrix<const D: usize>(offsets: &[Point<D>]) -> DMatrix<f64> {
    DMatrix::from_fn(offsets.len(), D, |j, nu| offsets[j][nu])
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn compact_projector_equals_the_literal_one() {
        let off: Vec<Point<2>> = vec![
            Point::<2>::new(1.0, 0.2),
            Point::<2>::new(-0.3, 1.0),
            Point::<2>::new(-1.0, -0.1),
            Point::<2>::new(0.4, -0.9),
        ];
        let p = Projection::new(0, &off).unwrap();
        let (_, _, lit) = literal(&off).unwrap();
        assert!((p.full(2) - lit).abs().max() < 1e-12);
    }

    #[test]
    fn collinear_and_too_small_neighbourhoods_are_errors_naming_the_bot() {
        let line: Vec<Point<2>> = (1..5).map(|k| Point::<2>::new(k as f64, 2.0 * k as f64)).collect();
        assert!(matches!(Projection::new(7, &line), Err(FormationError::Degenerate { bot: 7, .. })));
        let two = vec![Point::<2>::new(1.0, 0.0), Point::<2>::new(0.0, 1.0)];
        assert_eq!(Projection::new(3, &two), Err(FormationError::TooFewNeighbours { bot: 3, n: 2, d: 2 }));
    }
}
