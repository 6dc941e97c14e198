//! The nearest-neighbour harmonic springs of eq. S15: the comparison controller the paper
//! shows tangling in turbulence (Fig. S3).

use super::{FormationError, Pattern, Point};

/// F_i^α = −K Σ_j (|r_ij| − |R_ij|) r_ij^α / |r_ij|, r_ij = r_i − r_j (eq. S15).
#[derive(Clone, Debug)]
pub struct Harmonic<const D: usize> {
    stiffness: f64,
    /// For each bot, its bonded neighbours and the rest length |R_ij|.
    bonds: Vec<Vec<(usize, f64)>>,
}

impl<const D: usize> Harmonic<D> {
    /// Springs between each bot and the listed neighbours, at their reference distances.
    pub fn new(pattern: &Pattern<D>, neighbours: &[Vec<usize>], stiffness: f64) -> Result<Self, FormationError> {
        if !stiffness.is_finite() {
            return Err(FormationError::Parameter {
                what: "spring stiffness K",
                rule: "finite",
                got: stiffness.to_string(),
            });
        }
        let r = pattern.points();
        if neighbours.len() != r.len() {
            return Err(FormationError::HoodCount { hoods: neighbours.len(), bots: r.len() });
        }
        let bonds = neighbours
            .iter()
            .enumerate()
            .map(|(i, js)| {
                js.iter()
                    .map(|&j| {
                        if j >= r.len() || j == i {
                            return Err(FormationError::BadMember {
                                bot: i,
                                member: j.to_string(),
                                n_bots: r.len(),
                                n_ghosts: 0,
                            });
                        }
                        Ok((j, (r[i] - r[j]).norm()))
                    })
                    .collect()
            })
            .collect::<Result<_, _>>()?;
        Ok(Self { stiffness, bonds })
    }

    /// A ring chain: each bot bonded to i − 1 and i + 1.
    pub fn ring(pattern: &Pattern<D>, stiffness: f64) -> Result<Self, FormationError> {
        let n = pattern.len();
        let nb: Vec<Vec<usize>> = (0..n).map(|i| vec![(i + n - 1) % n, (i + 1) % n]).collect();
        Self::new(pattern, &nb, stiffness)
    }

    /// The spring force on bot i. Coincident bots exert nothing on each other (no direction).
    pub fn force_on(&self, i: usize, bots: &[Point<D>]) -> Point<D> {
        self.bonds[i]
            .iter()
            .map(|&(j, rest)| {
                let rij = bots[i] - bots[j];
                let len = rij.norm();
                if len > 0.0 {
                    rij * (-self.stiffness * (len - rest) / len)
                } else {
                    Point::<D>::zeros()
                }
            })
            .sum()
    }

    pub fn forces(&self, bots: &[Point<D>], out: &mut Vec<Point<D>>) {
        out.clear();
        out.extend((0..self.bonds.len()).map(|i| self.force_on(i, bots)));
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn stretched_spring_pulls_bots_together() {
        let p = Pattern::ring(8, 1.0).unwrap();
        let h = Harmonic::ring(&p, 500.0).unwrap();
        let mut r = p.points().to_vec();
        r[0] *= 1.5;
        let f = h.force_on(0, &r);
        assert!(f.dot(&r[0]) < 0.0, "force points back toward the ring");
        let mut all = Vec::new();
        h.forces(p.points(), &mut all);
        assert!(all.iter().all(|f| f.norm() < 1e-9), "no force at the reference");
    }
}
