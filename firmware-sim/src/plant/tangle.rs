//! Tangle detection: does a closed polygon (the ring, bots in order) cross itself?

use stencil::formation::Point;

fn cross(o: &Point<2>, a: &Point<2>, b: &Point<2>) -> f64 {
    (a.x - o.x) * (b.y - o.y) - (a.y - o.y) * (b.x - o.x)
}

/// Do segments pq and rs cross (proper crossing, or touching at a point)?
pub fn segments_cross(p: &Point<2>, q: &Point<2>, r: &Point<2>, s: &Point<2>) -> bool {
    if p.x.max(q.x) < r.x.min(s.x) || r.x.max(s.x) < p.x.min(q.x) {
        return false;
    }
    if p.y.max(q.y) < r.y.min(s.y) || r.y.max(s.y) < p.y.min(q.y) {
        return false;
    }
    let (d1, d2) = (cross(r, s, p), cross(r, s, q));
    let (d3, d4) = (cross(p, q, r), cross(p, q, s));
    if ((d1 > 0.0 && d2 < 0.0) || (d1 < 0.0 && d2 > 0.0)) && ((d3 > 0.0 && d4 < 0.0) || (d3 < 0.0 && d4 > 0.0)) {
        return true;
    }
    // Collinear/touching cases.
    let on = |a: &Point<2>, b: &Point<2>, c: &Point<2>| {
        c.x >= a.x.min(b.x) && c.x <= a.x.max(b.x) && c.y >= a.y.min(b.y) && c.y <= a.y.max(b.y)
    };
    (d1 == 0.0 && on(r, s, p)) || (d2 == 0.0 && on(r, s, q)) || (d3 == 0.0 && on(p, q, r)) || (d4 == 0.0 && on(p, q, s))
}

/// True when any two non-adjacent edges of the closed polygon `ring` (edge i joins bot i and
/// bot i+1 mod N) cross: the ring has intertwined with itself.
pub fn ring_self_intersects(ring: &[Point<2>]) -> bool {
    let n = ring.len();
    if n < 4 {
        return false;
    }
    for i in 0..n {
        let (p, q) = (&ring[i], &ring[(i + 1) % n]);
        for j in i + 2..n {
            if i == 0 && j == n - 1 {
                continue; // adjacent through the closing edge
            }
            if segments_cross(p, q, &ring[j], &ring[(j + 1) % n]) {
                return true;
            }
        }
    }
    false
}

#[cfg(test)]
mod tests {
    use super::*;
    use stencil::formation::Pattern;

    #[test]
    fn circle_is_untangled_and_figure_eight_is_tangled() {
        let ring = Pattern::ring(32, 1.0).unwrap().points().to_vec();
        assert!(!ring_self_intersects(&ring));
        // A figure eight: x = sin 2θ, y = sin θ crosses itself at the origin.
        let eight: Vec<Point<2>> = (0..32)
            .map(|i| {
                let t = std::f64::consts::TAU * (i as f64 + 0.5) / 32.0;
                Point::<2>::new((2.0 * t).sin(), t.sin())
            })
            .collect();
        assert!(ring_self_intersects(&eight));
        // Swapping two neighbours' positions across the ring makes a bow tie.
        let mut bow = ring.clone();
        bow.swap(3, 4);
        assert!(ring_self_intersects(&bow));
    }
}
