//! Re-slotting: when members of the swarm are gone for good, the survivors fly the same
//! pattern with fewer bots — a ring becomes the ring of the survivors, evenly spaced (the
//! paper's ring with N − k bots); any other pattern loses the dead points — and each survivor
//! takes the survivors' slot of its rank (slot order, hence the ring's order, is kept). The
//! reference's rotation and placement do not matter: Model A's projection is invariant under
//! an affine map of the reference, and Model B fits its ghosts rigidly to where the bots are.

use super::{FormationError, Pattern, Point};

/// The fewest survivors that still fly a ring with Model A's Ω = i±1, i±2.
pub const MIN_SURVIVORS: usize = 5;

/// The pattern flown by the survivors `alive` (slots of `full`, ascending).
pub fn survivors_pattern(full: &Pattern<2>, alive: &[usize]) -> Result<Pattern<2>, FormationError> {
    if alive.len() < MIN_SURVIVORS {
        return Err(FormationError::TooFewBots { min: MIN_SURVIVORS, got: alive.len() });
    }
    if let Some(&bad) = alive.iter().find(|&&s| s >= full.len()) {
        return Err(FormationError::Length { what: "surviving slot", expected: full.len(), got: bad });
    }
    match full.ring_radius() {
        Some(r) => Pattern::ring(alive.len(), r),
        None => {
            let points: Vec<Point<2>> = alive.iter().map(|&s| full.points()[s]).collect();
            let tags = alive.iter().map(|&s| full.tags()[s].clone()).collect();
            Pattern::from_points(points, Some(tags))
        }
    }
}

/// The survivors' slot of `slot`: its rank among `alive`.
pub fn rank(alive: &[usize], slot: usize) -> Option<usize> {
    alive.binary_search(&slot).ok()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_ring_of_eight_losing_two_is_the_ring_of_six() {
        let full = Pattern::ring(8, 5.0).unwrap();
        let alive = [0, 1, 2, 4, 5, 7];
        let p = survivors_pattern(&full, &alive).unwrap();
        assert_eq!((p.len(), p.ring_radius()), (6, Some(5.0)));
        assert!((p.min_spacing() - 5.0).abs() < 1e-9, "evenly spaced: a hexagon's side is R");
        assert_eq!((rank(&alive, 4), rank(&alive, 3)), (Some(3), None));
    }

    #[test]
    fn other_patterns_lose_their_dead_points_and_too_few_survivors_are_refused() {
        let pts: Vec<Point<2>> = (0..7).map(|i| Point::<2>::new(i as f64, (i * i) as f64)).collect();
        let full = Pattern::from_points(pts.clone(), None).unwrap();
        let p = survivors_pattern(&full, &[0, 2, 3, 5, 6]).unwrap();
        assert_eq!(p.points()[1], pts[2]);
        assert_eq!(p.tags()[1], "2");
        assert!(matches!(survivors_pattern(&full, &[0, 1, 2, 3]), Err(FormationError::TooFewBots { .. })));
    }
}
