//! The swarm's affine mode and a weak hold on it (an option of the daemon for Model A, not in
//! the paper). Model A resists only non-affine deformation, so the ring's dilation, shear and
//! rotation are free: on a real autopilot, which turns acceleration commands into a tracked
//! velocity, any affine velocity left over (the form-up hand-over, a gust) persists and the
//! ring grows or shrinks without bound (real ArduCopter SITL: R 5.3 → 13.8 m in 40 s).
//!
//! The least-squares affine map of the reference onto the members present, x ≈ A R + b (and of
//! their velocities, v ≈ L R + u), gives each bot the acceleration
//! a_i = −k (A − I)(R_i − R̄) − c L (R_i − R̄):
//! a spring of stiffness k on the affine deformation (size, shear, orientation) and a damper c on
//! the affine velocity field, relative to the centroid (translation stays free). With
//! k ≪ |h_X| the ring still shears with the wind (the affine part of the wind's strain is
//! resisted by k (A − I) R only: a stiffness |h_X|/k times weaker than the non-affine one).

use nalgebra::Matrix2;

use super::Point;

/// The least-squares affine map of `reference` onto the known `current` points: (A, the two
/// centroids), or None with fewer than 3 points or a degenerate (collinear) reference.
pub fn fit(reference: &[Point<2>], current: &[Option<Point<2>>]) -> Option<(Matrix2<f64>, Point<2>, Point<2>)> {
    let pairs: Vec<(Point<2>, Point<2>)> =
        reference.iter().zip(current).filter_map(|(r, c)| c.map(|c| (*r, c))).collect();
    if pairs.len() < 3 {
        return None;
    }
    let n = pairs.len() as f64;
    let r_bar: Point<2> = pairs.iter().map(|p| p.0).sum::<Point<2>>() / n;
    let x_bar: Point<2> = pairs.iter().map(|p| p.1).sum::<Point<2>>() / n;
    let mut srr = Matrix2::zeros();
    let mut sxr = Matrix2::zeros();
    for (r, x) in &pairs {
        let (dr, dx) = (r - r_bar, x - x_bar);
        srr += dr * dr.transpose();
        sxr += dx * dr.transpose();
    }
    let scale = srr.trace().max(1e-300);
    if srr.determinant().abs() <= 1e-9 * scale * scale {
        return None;
    }
    Some((sxr * srr.try_inverse()?, r_bar, x_bar))
}

/// The hold's acceleration on the bot with reference `r_i` (s⁻² stiffness `k`, s⁻¹ damping
/// `c`) from the members' positions and velocities; zero if either fit is impossible.
pub fn hold(
    reference: &[Point<2>],
    positions: &[Option<Point<2>>],
    velocities: &[Option<Point<2>>],
    r_i: Point<2>,
    k: f64,
    c: f64,
) -> Point<2> {
    let mut a = Point::<2>::zeros();
    if k > 0.0 {
        if let Some((m, r_bar, _)) = fit(reference, positions) {
            a -= (m - Matrix2::identity()) * (r_i - r_bar) * k;
        }
    }
    if c > 0.0 {
        let v: Vec<Option<Point<2>>> = velocities.iter().zip(positions).map(|(v, p)| p.and(*v)).collect();
        if let Some((l, r_bar, _)) = fit(reference, &v) {
            a -= l * (r_i - r_bar) * c;
        }
    }
    a
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::formation::Pattern;
    use proptest::prelude::*;

    fn ring() -> Vec<Point<2>> {
        Pattern::ring(8, 5.0).unwrap().points().to_vec()
    }

    #[test]
    fn a_dilated_ring_is_pulled_in_and_a_translated_one_is_left_alone() {
        let r = ring();
        let moved: Vec<Option<Point<2>>> = r.iter().map(|p| Some(p + Point::<2>::new(30.0, -7.0))).collect();
        let still = vec![Some(Point::<2>::zeros()); 8];
        let a = hold(&r, &moved, &still, r[0], 0.1, 0.5);
        assert!(a.norm() < 1e-12, "a translation is free: {a:?}");
        let big: Vec<Option<Point<2>>> = r.iter().map(|p| Some(p * 1.2)).collect();
        let a = hold(&r, &big, &still, r[0], 0.1, 0.5);
        assert!((a - r[0] * (-0.1 * 0.2)).norm() < 1e-12, "−k (A − I) R: {a:?}");
        // A dilating velocity field (v = 0.3 R) is damped: −c L R = −0.5 · 0.3 R.
        let at_rest: Vec<Option<Point<2>>> = r.iter().map(|p| Some(*p)).collect();
        let dilating: Vec<Option<Point<2>>> = r.iter().map(|p| Some(p * 0.3)).collect();
        let a = hold(&r, &at_rest, &dilating, r[2], 0.1, 0.5);
        assert!((a - r[2] * (-0.15)).norm() < 1e-12, "{a:?}");
    }

    #[test]
    fn too_few_or_collinear_members_give_no_fit() {
        let r = ring();
        let mut p: Vec<Option<Point<2>>> = vec![None; 8];
        p[0] = Some(r[0]);
        p[4] = Some(r[4]);
        assert!(fit(&r, &p).is_none(), "two points");
        let line: Vec<Point<2>> = (0..5).map(|i| Point::<2>::new(i as f64, 0.0)).collect();
        assert!(fit(&line, &line.iter().map(|q| Some(*q)).collect::<Vec<_>>()).is_none());
    }

    proptest! {
        /// The fit recovers any affine map exactly, whichever members are missing (≥ 3 kept).
        #[test]
        fn the_fit_recovers_any_affine_map(
            a in proptest::array::uniform4(-2.0f64..2.0), b in proptest::array::uniform2(-50.0f64..50.0),
            missing in proptest::collection::vec(0usize..8, 0..5),
        ) {
            let m = Matrix2::new(a[0], a[1], a[2], a[3]);
            let r = ring();
            let x: Vec<Option<Point<2>>> = r
                .iter()
                .enumerate()
                .map(|(i, p)| (!missing.contains(&i)).then(|| m * p + Point::<2>::new(b[0], b[1])))
                .collect();
            let (got, _, _) = fit(&r, &x).expect("at least 3 of 8 ring points are kept");
            prop_assert!((got - m).norm() < 1e-9, "{got} vs {m}");
        }
    }
}
