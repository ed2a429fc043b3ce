//! Exact distances between the arm's capsules, the obstacle sphere and the floor.

use nalgebra::Vector3;

use crate::robot::Capsule;

/// The point of segment [a, b] closest to `p`.
pub fn closest_on_segment(a: &Vector3<f64>, b: &Vector3<f64>, p: &Vector3<f64>) -> Vector3<f64> {
    let ab = b - a;
    let len2 = ab.norm_squared();
    if len2 <= f64::EPSILON {
        return *a;
    }
    let t = ((p - a).dot(&ab) / len2).clamp(0.0, 1.0);
    a + ab * t
}

/// Signed distance between a capsule's surface and a sphere's surface (negative when they
/// overlap), and the point of the capsule's axis closest to the sphere's centre.
pub fn capsule_sphere(c: &Capsule, centre: &Vector3<f64>, radius: f64) -> (f64, Vector3<f64>) {
    let p = closest_on_segment(&c.a, &c.b, centre);
    ((centre - p).norm() - c.radius - radius, p)
}

/// Distance between segments [p1, q1] and [p2, q2] (Ericson, Real-Time Collision Detection,
/// §5.1.9: the closest points' parameters, each clamped to its segment in turn).
pub fn segment_segment(
    p1: &Vector3<f64>,
    q1: &Vector3<f64>,
    p2: &Vector3<f64>,
    q2: &Vector3<f64>,
) -> f64 {
    let (d1, d2, r) = (q1 - p1, q2 - p2, p1 - p2);
    let (a, e, f) = (d1.norm_squared(), d2.norm_squared(), d2.dot(&r));
    let (s, t) = if a <= f64::EPSILON && e <= f64::EPSILON {
        (0.0, 0.0)
    } else if a <= f64::EPSILON {
        (0.0, (f / e).clamp(0.0, 1.0))
    } else {
        let c = d1.dot(&r);
        if e <= f64::EPSILON {
            ((-c / a).clamp(0.0, 1.0), 0.0)
        } else {
            let b = d1.dot(&d2);
            let denom = a * e - b * b;
            // Parallel segments (denom 0): any s will do; take the start.
            let s = if denom > 0.0 { ((b * f - c * e) / denom).clamp(0.0, 1.0) } else { 0.0 };
            let t = (b * s + f) / e;
            if t < 0.0 {
                ((-c / a).clamp(0.0, 1.0), 0.0)
            } else if t > 1.0 {
                (((b - c) / a).clamp(0.0, 1.0), 1.0)
            } else {
                (s, t)
            }
        }
    };
    ((p1 + d1 * s) - (p2 + d2 * t)).norm()
}

/// Signed distance from a capsule's surface to the floor plane z = 0 (negative below it).
pub fn capsule_floor(c: &Capsule) -> f64 {
    c.a.z.min(c.b.z) - c.radius
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn v3() -> impl Strategy<Value = Vector3<f64>> {
        (-1.0..1.0f64, -1.0..1.0f64, 0.0..2.0f64).prop_map(|(x, y, z)| Vector3::new(x, y, z))
    }

    /// Points of the solid capsule that include its whole surface: a sphere of the capsule's
    /// radius, sampled on a grid of directions, at each of many points of the axis.
    fn capsule_samples(c: &Capsule, n_axis: usize, n_dir: usize) -> Vec<Vector3<f64>> {
        let mut out = Vec::new();
        for i in 0..=n_axis {
            let centre = c.a + (c.b - c.a) * (i as f64 / n_axis as f64);
            for j in 0..=n_dir {
                let theta = std::f64::consts::PI * j as f64 / n_dir as f64;
                for k in 0..2 * n_dir {
                    let phi = std::f64::consts::PI * k as f64 / n_dir as f64;
                    let dir =
                        Vector3::new(theta.sin() * phi.cos(), theta.sin() * phi.sin(), theta.cos());
                    out.push(centre + dir * c.radius);
                }
            }
        }
        out
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(64))]

        #[test]
        fn capsule_sphere_matches_sampling(a in v3(), b in v3(), cr in 0.02..0.3f64, centre in v3(), sr in 0.02..0.3f64) {
            let cap = Capsule { a, b, radius: cr };
            let (d, p) = capsule_sphere(&cap, &centre, sr);
            let axis_dist = (centre - closest_on_segment(&a, &b, &centre)).norm();
            prop_assert!((axis_dist - (centre - p).norm()).abs() < 1e-12);
            // The closest axis point is no farther than any sampled axis point.
            for i in 0..=50 {
                let q = a + (b - a) * (i as f64 / 50.0);
                prop_assert!((centre - q).norm() >= axis_dist - 1e-12);
            }
            if axis_dist > cr {
                let samples = capsule_samples(&cap, 60, 48);
                let brute = samples.iter().map(|s| (s - centre).norm()).fold(f64::INFINITY, f64::min) - sr;
                // Samples lie in the solid capsule, so none is closer than the exact distance;
                // the grid is fine enough that the closest is within a few millimetres of it.
                let resolution = (b - a).norm() / 60.0 + cr * std::f64::consts::PI / 48.0;
                prop_assert!(brute >= d - 1e-9, "brute {brute} < exact {d}");
                prop_assert!(brute - d <= resolution, "brute {brute} exact {d} resolution {resolution}");
            } else {
                prop_assert!(d < 0.0);
            }
        }

        #[test]
        fn capsule_floor_matches_sampling(a in v3(), b in v3(), cr in 0.02..0.3f64) {
            let cap = Capsule { a, b, radius: cr };
            let brute = capsule_samples(&cap, 40, 40).iter().map(|s| s.z).fold(f64::INFINITY, f64::min);
            let d = capsule_floor(&cap);
            prop_assert!(brute >= d - 1e-12);
            prop_assert!(brute - d < 1e-9, "the lowest point of a capsule is at an end, straight down");
        }
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(200))]

        #[test]
        fn segment_segment_matches_sampling(p1 in v3(), q1 in v3(), p2 in v3(), q2 in v3()) {
            let d = segment_segment(&p1, &q1, &p2, &q2);
            prop_assert!((d - segment_segment(&p2, &q2, &p1, &q1)).abs() < 1e-9, "symmetric");
            // No pair of points of the two segments is closer, and, the distance from a point
            // of one to the other being exact, the finest sampling of the first comes close.
            let n = 400;
            let brute = (0..=n)
                .map(|i| {
                    let x = p1 + (q1 - p1) * (i as f64 / n as f64);
                    (x - closest_on_segment(&p2, &q2, &x)).norm()
                })
                .fold(f64::INFINITY, f64::min);
            prop_assert!(brute >= d - 1e-9, "brute {brute} < exact {d}");
            prop_assert!(brute - d <= (q1 - p1).norm() / n as f64 + 1e-9, "brute {brute} exact {d}");
        }
    }

    #[test]
    fn segment_segment_of_crossing_parallel_and_degenerate_segments() {
        let v = Vector3::new;
        let (o, x) = (v(0.0, 0.0, 0.0), v(1.0, 0.0, 0.0));
        // Crossing lines 0.3 apart, parallel ones side by side and end to end, points.
        assert!(
            (segment_segment(&o, &x, &v(0.5, -1.0, 0.3), &v(0.5, 1.0, 0.3)) - 0.3).abs() < 1e-12
        );
        assert!(
            (segment_segment(&o, &x, &v(0.2, 0.4, 0.0), &v(2.0, 0.4, 0.0)) - 0.4).abs() < 1e-12
        );
        assert!(
            (segment_segment(&o, &x, &v(1.5, 0.0, 0.0), &v(3.0, 0.0, 0.0)) - 0.5).abs() < 1e-12
        );
        assert!((segment_segment(&o, &o, &x, &x) - 1.0).abs() < 1e-12);
        assert!(
            (segment_segment(&v(0.5, 0.2, 0.0), &v(0.5, 0.2, 0.0), &o, &x) - 0.2).abs() < 1e-12
        );
    }

    #[test]
    fn degenerate_segment_is_a_sphere() {
        let cap =
            Capsule { a: Vector3::new(0.0, 0.0, 1.0), b: Vector3::new(0.0, 0.0, 1.0), radius: 0.1 };
        let (d, _) = capsule_sphere(&cap, &Vector3::new(1.0, 0.0, 1.0), 0.2);
        assert!((d - 0.7).abs() < 1e-12);
    }
}
