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
        if let Some((a, b)) = first_coincident(&points, 1e-12 * scale) {
            return Err(FormationError::Coincident { a, b });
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
        if let Some(r) = self.ring_radius {
            return 2.0 * r * (std::f64::consts::PI / self.points.len() as f64).sin();
        }
        let mut best = f64::INFINITY;
        for a in 0..self.points.len() {
            for b in a + 1..self.points.len() {
                best = best.min((self.points[a] - self.points[b]).norm());
            }
        }
        best
    }
}

/// The first pair (a < b) closer than `tol`, in O(N) expected time: points hashed into cells of
/// side `tol`, each compared only with the points of its own and the 3^D − 1 adjacent cells.
fn first_coincident<const D: usize>(points: &[Point<D>], tol: f64) -> Option<(usize, usize)> {
    use std::collections::HashMap;
    let cell = |p: &Point<D>| -> [i64; D] { std::array::from_fn(|k| (p[k] / tol).floor() as i64) };
    let mut grid: HashMap<[i64; D], Vec<usize>> = HashMap::with_capacity(points.len());
    let mut found: Option<(usize, usize)> = None;
    for (b, p) in points.iter().enumerate() {
        let c = cell(p);
        for offset in 0..3usize.pow(D as u32) {
            let mut q = c;
            let mut o = offset;
            for k in q.iter_mut() {
                *k += (o % 3) as i64 - 1;
                o /= 3;
            }
            for &a in grid.get(&q).into_iter().flatten() {
                if (points[a] - p).norm() <= tol && found.is_none_or(|f| (a, b) < f) {
                    found = Some((a, b));
                }
            }
        }
        grid.entry(c).or_default().push(b);
    }
    found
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

    fn brute_force(points: &[Point<2>], tol: f64) -> Option<(usize, usize)> {
        (0..points.len())
            .flat_map(|a| (a + 1..points.len()).map(move |b| (a, b)))
            .find(|&(a, b)| (points[a] - points[b]).norm() <= tol)
    }

    proptest::proptest! {
        #[test]
        fn the_grid_finds_the_same_first_coincident_pair_as_every_pair(
            raw in proptest::collection::vec((-3i32..3, -3i32..3, 0u8..3), 2..40),
        ) {
            // Points on a coarse lattice (many exact duplicates) nudged by less or more than tol.
            let tol = 0.01;
            let pts: Vec<Point<2>> = raw
                .iter()
                .map(|&(x, y, nudge)| Point::<2>::new(x as f64 + [0.0, 0.004, 0.02][nudge as usize], y as f64))
                .collect();
            proptest::prop_assert_eq!(first_coincident(&pts, tol), brute_force(&pts, tol));
        }
    }
}
