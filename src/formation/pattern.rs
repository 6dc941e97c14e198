//! The reference pattern {R_i}: tagged positions in `D` dimensions.

use super::{FormationError, Point};

/// Tagged reference positions. Slot `i` is bot `i`; its tag is a human name for the slot.
#[derive(Clone, Debug, PartialEq)]
pub struct Pattern<const D: usize> {
    points: Vec<Point<D>>,
    tags: Vec<String>,
    ring_radius: Option<f64>,
}

impl Pattern<2> {
    /// A ring of `n` bots of radius `radius`: bot i at angle 2πi/n from the x axis, counter-clockwise.
    pub fn ring(n: usize, radius: f64) -> Result<Self, FormationError> {
        if !(radius.is_finite() && radius > 0.0) {
            return Err(FormationError::BadRadius { radius });
        }
        if n < 3 {
            return Err(FormationError::TooFewBots { min: 3, got: n });
        }
        let points = (0..n)
            .map(|i| {
                let a = std::f64::consts::TAU * i as f64 / n as f64;
                Point::<2>::new(radius * a.cos(), radius * a.sin())
            })
            .collect();
        let mut p = Self::from_points(points, None)?;
        p.ring_radius = Some(radius);
        Ok(p)
    }
}

impl<const D: usize> Pattern<D> {
    /// An arbitrary pattern. Tags default to the slot number.
    pub fn from_points(points: Vec<Point<D>>, tags: Option<Vec<String>>) -> Result<Self, FormationError> {
        if points.len() < 2 {
            return Err(FormationError::TooFewBots { min: 2, got: points.len() });
        }
        if let Some(index) = points.iter().position(|p| !p.iter().all(|c| c.is_finite())) {
            return Err(FormationError::NonFinite { index });
        }
        let scale = points.iter().map(|p| p.norm()).fold(1e-300, f64::max);
        for a in 0..points.len() {
            for b in a + 1..points.len() {
                if (points[a] - points[b]).norm() <= 1e-12 * scale {
                    return Err(FormationError::Coincident { a, b });
                }
            }
        }
        let tags = match tags {
            Some(t) if t.len() == points.len() => t,
            Some(t) => {
                return Err(FormationError::Length { what: "pattern tags", expected: points.len(), got: t.len() })
            }
            None => (0..points.len()).map(|i| i.to_string()).collect(),
        };
        Ok(Self { points, tags, ring_radius: None })
    }

    pub fn len(&self) -> usize {
        self.points.len()
    }

    pub fn is_empty(&self) -> bool {
        self.points.is_empty()
    }

    pub fn points(&self) -> &[Point<D>] {
        &self.points
    }

    pub fn tags(&self) -> &[String] {
        &self.tags
    }

    /// `Some(R_s)` when the pattern was built by [`Pattern::ring`].
    pub fn ring_radius(&self) -> Option<f64> {
        self.ring_radius
    }

    pub fn centroid(&self) -> Point<D> {
        centroid(&self.points)
    }

    /// Smallest distance between two reference points (the lattice/arc spacing scale).
    pub fn min_spacing(&self) -> f64 {
        let mut best = f64::INFINITY;
        for a in 0..self.points.len() {
            for b in a + 1..self.points.len() {
                best = best.min((self.points[a] - self.points[b]).norm());
            }
        }
        best
    }
}

pub(crate) fn centroid<const D: usize>(points: &[Point<D>]) -> Point<D> {
    points.iter().sum::<Point<D>>() / points.len().max(1) as f64
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ring_places_bot_i_at_angle_two_pi_i_over_n() {
        let p = Pattern::ring(8, 2.0).unwrap();
        let q = p.points()[2];
        assert!((q - Point::<2>::new(0.0, 2.0)).norm() < 1e-12);
        assert!(p.centroid().norm() < 1e-12);
    }

    #[test]
    fn coincident_and_non_finite_points_are_named() {
        let e = Pattern::<2>::from_points(vec![Point::<2>::zeros(), Point::<2>::zeros()], None).unwrap_err();
        assert_eq!(e, FormationError::Coincident { a: 0, b: 1 });
        let e = Pattern::<2>::from_points(vec![Point::<2>::zeros(), Point::<2>::new(f64::NAN, 0.0)], None).unwrap_err();
        assert_eq!(e, FormationError::NonFinite { index: 1 });
        assert!(matches!(Pattern::ring(8, 0.0), Err(FormationError::BadRadius { .. })));
    }
}
