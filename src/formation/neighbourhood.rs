//! Coarse-graining neighbourhoods Ω(i) (main text, Fig. S1): who bot i compares itself with.

use super::{FormationError, Pattern, Point};

/// A member of Ω(i): a real bot (by slot) or a virtual ghost (by index in the ghost frame).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Member {
    Bot(usize),
    Ghost(usize),
}

/// Ω(i) for one bot: the centre and its members, in the order Δ is stacked (S8).
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Neighbourhood {
    pub centre: usize,
    pub members: Vec<Member>,
}

/// Model A on a ring: Ω(i) = {i+2, i+1, i−1, i−2} (Fig. S1a), in the order of S8.
pub fn ring_floppy(n: usize) -> Result<Vec<Neighbourhood>, FormationError> {
    if n < 5 {
        // i±2 must be four distinct bots other than i.
        return Err(FormationError::TooFewBots { min: 5, got: n });
    }
    Ok((0..n)
        .map(|i| Neighbourhood {
            centre: i,
            members: [2, 1, n - 1, n - 2].iter().map(|o| Member::Bot((i + o) % n)).collect(),
        })
        .collect())
}

/// Model B on a ring: Ω(i) = {i−1, i+1} plus the inner and outer ghosts at the angles of
/// i−1, i, i+1 (8 members, Fig. S1b). Ghost `j` is inner ring slot j, ghost `n + j` outer.
pub fn ring_rigid(n: usize) -> Result<Vec<Neighbourhood>, FormationError> {
    if n < 3 {
        return Err(FormationError::TooFewBots { min: 3, got: n });
    }
    Ok((0..n)
        .map(|i| {
            let (prev, next) = ((i + n - 1) % n, (i + 1) % n);
            let mut members = vec![Member::Bot(prev), Member::Bot(next)];
            for ring in [0, n] {
                members.extend([prev, i, next].iter().map(|&j| Member::Ghost(ring + j)));
            }
            Neighbourhood { centre: i, members }
        })
        .collect())
}

/// Model A for an arbitrary pattern: the `k` nearest reference neighbours of each bot
/// (ties broken by slot number, so the choice is deterministic).
pub fn k_nearest<const D: usize>(pattern: &Pattern<D>, k: usize) -> Result<Vec<Neighbourhood>, FormationError> {
    let n = pattern.len();
    if k == 0 || k >= n {
        return Err(FormationError::Parameter {
            what: "floppy neighbours k",
            rule: "between 1 and N − 1",
            got: k.to_string(),
        });
    }
    let pts = pattern.points();
    Ok((0..n)
        .map(|i| {
            let others = (0..n).filter(|&j| j != i).map(|j| (j, pts[j]));
            Neighbourhood { centre: i, members: nearest(pts[i], others, k).into_iter().map(Member::Bot).collect() }
        })
        .collect())
}

/// Model B for an arbitrary pattern: the `k_bots` nearest bots and `k_ghosts` nearest ghosts.
pub fn k_nearest_with_ghosts<const D: usize>(
    pattern: &Pattern<D>,
    ghosts: &[Point<D>],
    k_bots: usize,
    k_ghosts: usize,
) -> Result<Vec<Neighbourhood>, FormationError> {
    let n = pattern.len();
    if k_bots >= n || k_ghosts > ghosts.len() || k_bots + k_ghosts == 0 {
        return Err(FormationError::Parameter {
            what: "rigid neighbours (k_bots, k_ghosts)",
            rule: "k_bots < N, k_ghosts ≤ number of ghosts, not both zero",
            got: format!("({k_bots}, {k_ghosts}) with N = {n}, {} ghosts", ghosts.len()),
        });
    }
    let pts = pattern.points();
    Ok((0..n)
        .map(|i| {
            let bots = (0..n).filter(|&j| j != i).map(|j| (j, pts[j]));
            let mut members: Vec<Member> = nearest(pts[i], bots, k_bots).into_iter().map(Member::Bot).collect();
            let gs = ghosts.iter().copied().enumerate();
            members.extend(nearest(pts[i], gs, k_ghosts).into_iter().map(Member::Ghost));
            Neighbourhood { centre: i, members }
        })
        .collect())
}

fn nearest<const D: usize>(at: Point<D>, candidates: impl Iterator<Item = (usize, Point<D>)>, k: usize) -> Vec<usize> {
    let mut c: Vec<(f64, usize)> = candidates.map(|(j, p)| ((p - at).norm(), j)).collect();
    // Distances equal to round-off are ties: order them by index.
    let scale = c.iter().map(|x| x.0).fold(0.0, f64::max).max(1e-300);
    c.sort_by(|a, b| if (a.0 - b.0).abs() <= 1e-9 * scale { a.1.cmp(&b.1) } else { a.0.total_cmp(&b.0) });
    c.into_iter().take(k).map(|x| x.1).collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::formation::ghosts::ring_ghosts;

    fn sorted(mut v: Vec<Member>) -> Vec<Member> {
        v.sort();
        v
    }

    #[test]
    fn ring_floppy_is_two_left_two_right() {
        let h = ring_floppy(32).unwrap();
        assert_eq!(h[0].members, vec![Member::Bot(2), Member::Bot(1), Member::Bot(31), Member::Bot(30)]);
        assert!(ring_floppy(4).is_err());
    }

    #[test]
    fn ring_rigid_has_eight_members_with_six_ghosts() {
        let h = ring_rigid(32).unwrap();
        assert_eq!(h[5].members.len(), 8);
        let ghosts: Vec<_> = h[5].members.iter().filter(|m| matches!(m, Member::Ghost(_))).collect();
        assert_eq!(ghosts.len(), 6);
        assert!(h[5].members.contains(&Member::Ghost(32 + 6)));
    }

    #[test]
    fn k_nearest_on_a_ring_reproduces_the_explicit_neighbourhoods() {
        let p = Pattern::ring(32, 1.0).unwrap();
        let a = k_nearest(&p, 4).unwrap();
        for (x, y) in a.iter().zip(ring_floppy(32).unwrap()) {
            assert_eq!(sorted(x.members.clone()), sorted(y.members));
        }
        let arc = std::f64::consts::TAU / 32.0;
        let g = ring_ghosts(&p, 1.0 - arc, 1.0 + arc);
        let b = k_nearest_with_ghosts(&p, &g, 2, 6).unwrap();
        for (x, y) in b.iter().zip(ring_rigid(32).unwrap()) {
            assert_eq!(sorted(x.members.clone()), sorted(y.members));
        }
    }
}
