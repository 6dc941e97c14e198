//! One neighbour's bounded say in a bot's force (not in the paper: a guard of the daemon). The
//! non-affine force is linear in the members' positions, so a single report far from where the
//! rest of the neighbourhood puts it — a forged report that passed the mesh's plausibility
//! checks, a neighbour whose estimator jumped — drags the bot as hard as the limits allow.
//! Each member's place is compared with the least-squares affine map of the reference onto the
//! *other* members present (leave-one-out): the affine part of any deformation (the floppy
//! ring's shear, a rotation) predicts it, and only its non-affine residual counts. The member
//! with the largest residual beyond `radius` is left out (as if missing: the reduced Ω, which
//! moves no one), the rest are compared again, until every residual is within `radius` or too
//! few members remain to fit. A member within `radius` moves the bot at most as much as a
//! genuine residual of `radius` would. Pure.

use super::affine;
use super::Point;

/// The members of `current` (aligned with `reference`) to keep: `None` for the one left out,
/// and how many were (0 or 1). Only the members in `checked` are compared, and only with one
/// another: the bot's own slot is never among them (its position comes from its autopilot, not
/// the mesh, and a bot blown far off its place must still be pulled back by every neighbour).
/// The member with the largest residual is left out only if it lies beyond `radius` and every
/// other member lies within it once that one is gone: one outlier among consistent neighbours.
/// When several are off (a re-slot into a new pattern, a tangle, two forgers), the deformation
/// is the neighbourhood's own and no one is left out. Five checked members are needed (each
/// of the other four then fitted from three).
pub fn reject(
    reference: &[Point<2>],
    current: &[Option<Point<2>>],
    checked: &[usize],
    radius: f64,
) -> (Vec<Option<Point<2>>>, usize) {
    let mut kept = current.to_vec();
    if !radius.is_finite() {
        return (kept, 0);
    }
    let mut near: Vec<Option<Point<2>>> = vec![None; current.len()];
    for &j in checked {
        near[j] = current[j];
    }
    if near.iter().flatten().count() < 5 {
        return (kept, 0);
    }
    let worst = |near: &[Option<Point<2>>]| {
        checked.iter().filter_map(|&j| residual(reference, near, j).map(|e| (e, j))).max_by(|a, b| a.0.total_cmp(&b.0))
    };
    let Some((e, j)) = worst(&near) else { return (kept, 0) };
    if e <= radius {
        return (kept, 0);
    }
    near[j] = None;
    if worst(&near).is_some_and(|(e, _)| e > radius) {
        return (kept, 0);
    }
    kept[j] = None;
    (kept, 1)
}

/// How far member `j` lies from where the affine map of the other members present puts it, m;
/// None if `j` is absent or the others cannot be fitted (fewer than three, or collinear).
pub fn residual(reference: &[Point<2>], current: &[Option<Point<2>>], j: usize) -> Option<f64> {
    let x_j = current.get(j).copied().flatten()?;
    let mut others = current.to_vec();
    others[j] = None;
    let (a, r_bar, x_bar) = affine::fit(reference, &others)?;
    Some((x_j - (x_bar + a * (reference[j] - r_bar))).norm())
}

/// The default radius: half the smallest distance between two reference points, m — a
/// genuine neighbour that far off the affine map is about to collide with another.
pub fn default_radius(reference: &[Point<2>]) -> f64 {
    let mut d = f64::INFINITY;
    for (i, a) in reference.iter().enumerate() {
        for b in &reference[i + 1..] {
            d = d.min((a - b).norm());
        }
    }
    0.5 * d
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Matrix2;
    use proptest::prelude::*;

    fn ring(n: usize, r: f64) -> Vec<Point<2>> {
        (0..n)
            .map(|i| {
                let a = std::f64::consts::TAU * i as f64 / n as f64;
                Point::<2>::new(r * a.cos(), r * a.sin())
            })
            .collect()
    }

    fn map(reference: &[Point<2>], a: Matrix2<f64>, b: Point<2>) -> Vec<Option<Point<2>>> {
        reference.iter().map(|r| Some(a * r + b)).collect()
    }

    #[test]
    fn a_forged_member_at_the_origin_is_left_out_and_no_other() {
        let reference = ring(8, 8.0);
        let mut cur = map(&reference, Matrix2::new(1.3, 0.4, -0.2, 0.8), Point::<2>::new(50.0, -20.0));
        cur[2] = Some(Point::<2>::new(1e-45, 1e-45));
        let checked: Vec<usize> = (1..8).collect();
        let (kept, n) = reject(&reference, &cur, &checked, default_radius(&reference));
        assert_eq!(n, 1);
        assert!(kept[2].is_none());
        assert!(kept.iter().enumerate().all(|(j, k)| j == 2 || k.is_some()));
    }

    /// Two members far off (two forgers, or a re-slot moving many members at once) are the
    /// neighbourhood's own deformation: no one is left out.
    #[test]
    fn two_members_far_off_leave_everyone_in() {
        let reference = ring(8, 8.0);
        let mut cur = map(&reference, Matrix2::identity(), Point::<2>::zeros());
        cur[1] = Some(Point::<2>::new(30.0, 0.0));
        cur[7] = Some(Point::<2>::new(0.0, 0.0));
        let (kept, n) = reject(&reference, &cur, &(1..8).collect::<Vec<_>>(), default_radius(&reference));
        assert_eq!((&kept, n), (&cur, 0));
    }

    #[test]
    fn the_own_slot_is_never_left_out_and_infinity_turns_it_off() {
        let reference = ring(8, 8.0);
        let mut cur = map(&reference, Matrix2::identity(), Point::<2>::zeros());
        cur[0] = Some(Point::<2>::new(100.0, 0.0));
        let (kept, n) = reject(&reference, &cur, &(1..8).collect::<Vec<_>>(), 1.0);
        // The others are consistent with one another: none is left out for the own slot's error.
        assert_eq!((&kept, n), (&cur, 0));
        cur[3] = Some(Point::<2>::new(0.0, 0.0));
        assert_eq!(reject(&reference, &cur, &[3], f64::INFINITY), (cur.clone(), 0));
    }

    #[test]
    fn default_radius_is_half_the_ring_spacing() {
        let r = ring(16, 8.0);
        let chord = 2.0 * 8.0 * (std::f64::consts::PI / 16.0).sin();
        assert!((default_radius(&r) - 0.5 * chord).abs() < 1e-12);
    }

    proptest! {
        /// Any affine deformation of the ring with small non-affine noise keeps every member.
        #[test]
        fn affine_deformations_keep_everyone(
            a in prop::array::uniform4(-1.5f64..1.5),
            b in prop::array::uniform2(-100.0f64..100.0),
            noise in prop::collection::vec(prop::array::uniform2(-0.2f64..0.2), 12),
        ) {
            let m = Matrix2::new(1.0 + a[0] * 0.5, a[1] * 0.5, a[2] * 0.5, 1.0 + a[3] * 0.5);
            prop_assume!(m.determinant().abs() > 0.3);
            let reference = ring(12, 8.0);
            let cur: Vec<Option<Point<2>>> = reference
                .iter()
                .zip(&noise)
                .map(|(r, e)| Some(m * r + Point::<2>::new(b[0] + e[0], b[1] + e[1])))
                .collect();
            let (kept, n) = reject(&reference, &cur, &(0..12).collect::<Vec<_>>(), 1.0);
            prop_assert_eq!(n, 0);
            prop_assert_eq!(kept, cur);
        }

        /// Whatever one member claims, at most it is left out, and every kept member is then
        /// within the radius of the affine map of the others.
        #[test]
        fn what_is_kept_is_consistent(
            j in 0usize..8,
            claim in prop::array::uniform2(-1e6f64..1e6),
            radius in 0.1f64..5.0,
        ) {
            let reference = ring(8, 8.0);
            let mut cur = map(&reference, Matrix2::identity(), Point::<2>::new(3.0, 4.0));
            cur[j] = Some(Point::<2>::new(claim[0], claim[1]));
            let checked: Vec<usize> = (0..8).collect();
            let (kept, n) = reject(&reference, &cur, &checked, radius);
            prop_assert!(n <= 1 && kept.iter().flatten().count() == 8 - n);
            for &k in &checked {
                if let Some(e) = residual(&reference, &kept, k) {
                    prop_assert!(e <= radius + 1e-9, "member {} residual {}", k, e);
                }
            }
        }
    }
}
