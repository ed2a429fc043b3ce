//! The COMAU SMART3-S2 model: one table of Denavit-Hartenberg parameters, limits and speeds,
//! forward kinematics of every frame, point Jacobians, and the capsules of the collision model.
//!
//! Provenance (docs/design.md §1): a, alpha, d, joint limits and motor speeds come from the C3G
//! open-controller configuration for the "COMAU Smart S2" of the PRISMA lab (Naples); the Pavia
//! group's planar model (l1 = 0.65 m, l2 = sqrt(0.65^2 + 0.10^2) = 0.6576 m, l3 = 0.34 m wrist to
//! tool tip) agrees with a2, a3, d4 and gives the tool length d6. Joint-2 limits are converted
//! from COMAU's convention (upper arm vertical = 0) and are approximate; the joint-6 speed is an
//! estimate; the capsule radii are estimates (no public data).

use nalgebra::Vector3;

/// Number of joints.
pub const JOINTS: usize = 6;

/// One row of the robot table: standard DH (Siciliano: Rot_z(theta) Trans_z(d) Trans_x(a) Rot_x(alpha)).
#[derive(Debug, Clone, Copy)]
pub struct Joint {
    /// Link length a, metres.
    pub a: f64,
    /// Link twist alpha, degrees (only 0 and +-90 occur, so its sine and cosine are exact).
    pub alpha_deg: f64,
    /// Link offset d, metres.
    pub d: f64,
    /// Lower joint limit, DH angle, degrees.
    pub min_deg: f64,
    /// Upper joint limit, DH angle, degrees.
    pub max_deg: f64,
    /// Maximum joint speed, degrees per second.
    pub max_speed_deg: f64,
    /// Where the row comes from.
    pub source: &'static str,
}

const C3G: &str = "C3G open-controller config, COMAU Smart S2 (PRISMA lab, Naples)";

/// The robot table (docs/design.md §1), joint 1 first.
pub const COMAU_SMART3_S2: [Joint; JOINTS] = [
    Joint {
        a: 0.15,
        alpha_deg: 90.0,
        d: 0.90,
        min_deg: -152.5,
        max_deg: 152.5,
        max_speed_deg: 160.0,
        source: C3G,
    },
    Joint {
        a: 0.65,
        alpha_deg: 0.0,
        d: 0.0,
        min_deg: -15.0,
        max_deg: 195.0,
        max_speed_deg: 115.0,
        source: "C3G; limits converted from COMAU's convention (upper arm vertical = 0), approximate; a2 = Pavia l1",
    },
    Joint {
        a: 0.10,
        alpha_deg: 90.0,
        d: 0.147,
        min_deg: -155.0,
        max_deg: 125.0,
        max_speed_deg: 200.0,
        source: "C3G; a3 agrees with Pavia l2 = sqrt(0.65^2 + 0.10^2)",
    },
    Joint {
        a: 0.0,
        alpha_deg: -90.0,
        d: 0.65,
        min_deg: -180.0,
        max_deg: 180.0,
        max_speed_deg: 430.0,
        source: "C3G; real range +-420 deg, modelled as +-180; d4 agrees with Pavia l2",
    },
    Joint {
        a: 0.0,
        alpha_deg: 90.0,
        d: -0.037,
        min_deg: -125.0,
        max_deg: 125.0,
        max_speed_deg: 360.0,
        source: C3G,
    },
    Joint {
        a: 0.0,
        alpha_deg: 0.0,
        d: 0.34,
        min_deg: -180.0,
        max_deg: 180.0,
        max_speed_deg: 300.0,
        source: "flange 0.13 + tool 0.21 (Pavia l3 = 0.34); speed estimated",
    },
];

/// Home pose, the start of every episode, radians: q = (0, 90, 0, 0, 0, 0) deg.
pub const HOME: [f64; JOINTS] = [0.0, std::f64::consts::FRAC_PI_2, 0.0, 0.0, 0.0, 0.0];

/// Lower joint limits, radians.
pub fn min_limits() -> [f64; JOINTS] {
    COMAU_SMART3_S2.map(|j| j.min_deg.to_radians())
}

/// Upper joint limits, radians.
pub fn max_limits() -> [f64; JOINTS] {
    COMAU_SMART3_S2.map(|j| j.max_deg.to_radians())
}

/// Maximum joint speeds, rad/s.
pub fn max_speeds() -> [f64; JOINTS] {
    COMAU_SMART3_S2.map(|j| j.max_speed_deg.to_radians())
}

/// Sine and cosine of a twist that is a multiple of 90 degrees, exactly.
fn twist(alpha_deg: f64) -> (f64, f64) {
    match alpha_deg as i32 {
        0 => (0.0, 1.0),
        90 => (1.0, 0.0),
        -90 => (-1.0, 0.0),
        _ => {
            let r = alpha_deg.to_radians();
            (r.sin(), r.cos())
        }
    }
}

/// Origins and axes of frames 0 (base) to 6 (tool tip).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Frames {
    /// Frame origins o_0..o_6, metres.
    pub origin: [Vector3<f64>; JOINTS + 1],
    /// Frame x axes.
    pub x: [Vector3<f64>; JOINTS + 1],
    /// Frame z axes; joint i rotates about z_{i-1}.
    pub z: [Vector3<f64>; JOINTS + 1],
}

impl Frames {
    /// Forward kinematics of every frame at joint angles `q` (radians).
    pub fn at(q: &[f64; JOINTS]) -> Self {
        let mut origin = [Vector3::zeros(); JOINTS + 1];
        let mut x = [Vector3::x(); JOINTS + 1];
        let mut z = [Vector3::z(); JOINTS + 1];
        let (mut o, mut xa, mut ya, mut za) =
            (Vector3::zeros(), Vector3::x(), Vector3::y(), Vector3::z());
        for (i, joint) in COMAU_SMART3_S2.iter().enumerate() {
            // T_i = T_{i-1} Rot_z(q) Trans_z(d) Trans_x(a) Rot_x(alpha), applied to the axes directly:
            // no matrix products, so no allocation and no general gemm on the hot path.
            let (s, c) = q[i].sin_cos();
            let x1 = xa * c + ya * s;
            let y1 = ya * c - xa * s;
            o += za * joint.d + x1 * joint.a;
            let (sa, ca) = twist(joint.alpha_deg);
            ya = y1 * ca + za * sa;
            za = za * ca - y1 * sa;
            xa = x1;
            origin[i + 1] = o;
            x[i + 1] = xa;
            z[i + 1] = za;
        }
        Self { origin, x, z }
    }

    /// The tool tip p_e.
    pub fn tip(&self) -> Vector3<f64> {
        self.origin[JOINTS]
    }

    /// The wrist centre (origin of frame 5).
    pub fn wrist(&self) -> Vector3<f64> {
        self.origin[5]
    }

    /// The corner of the L-shaped elbow: d3 from o_2 along joint 3's axis (z_2); a3 from
    /// there along x_3 is o_3.
    pub fn elbow_corner(&self) -> Vector3<f64> {
        self.origin[2] + self.z[2] * COMAU_SMART3_S2[2].d
    }

    /// The elbow (origin of frame 2).
    pub fn elbow(&self) -> Vector3<f64> {
        self.origin[2]
    }

    /// Linear-velocity Jacobian (columns per joint) of a point `p` rigidly attached to the links
    /// moved by the first `joints` joints: column j is z_{j} x (p - o_{j}) for j < joints, else 0.
    pub fn point_jacobian(&self, joints: usize, p: &Vector3<f64>) -> [Vector3<f64>; JOINTS] {
        let mut jac = [Vector3::zeros(); JOINTS];
        for (j, col) in jac.iter_mut().enumerate().take(joints) {
            *col = self.z[j].cross(&(p - self.origin[j]));
        }
        jac
    }
}

/// A segment with a radius: the collision shape of one link.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Capsule {
    /// One end of the axis.
    pub a: Vector3<f64>,
    /// The other end of the axis.
    pub b: Vector3<f64>,
    /// Radius, metres.
    pub radius: f64,
}

/// Number of capsules in the collision model.
pub const CAPSULES: usize = 7;

/// Names of the capsules, in order.
pub const CAPSULE_NAMES: [&str; CAPSULES] =
    ["column", "shoulder", "upper_arm", "elbow_offset", "elbow", "forearm", "wrist_tool"];

/// Estimated capsule radii (docs/design.md §1; no public data): column 0.18, shoulder offset 0.14,
/// upper arm 0.12, the elbow's two legs and the forearm 0.09, wrist and tool 0.06.
pub const CAPSULE_RADII: [f64; CAPSULES] = [0.18, 0.14, 0.12, 0.09, 0.09, 0.09, 0.06];

/// How many joints move each capsule (for its Jacobian); the column turns about its own axis.
pub const CAPSULE_JOINTS: [usize; CAPSULES] = [0, 1, 2, 2, 3, 3, 6];

/// First capsule that counts for floor contact: every link beyond the column.
pub const FIRST_FLOOR_CAPSULE: usize = 1;

/// The capsules of the arm in the pose `f`: column floor->shoulder base, shoulder offset
/// (o_0 at d1 -> o_1), upper arm (o_1 -> o_2), the L-shaped elbow as its two legs (d3 along
/// joint 3's axis from o_2 to the corner, then a3 to o_3: the chord o_2 -> o_3 passes 8.3 cm
/// from the corner), forearm (o_3 -> o_4) and wrist + tool (o_5 -> o_6; the 37 mm o_4 -> o_5
/// offset lies inside the forearm's end).
pub fn capsules(f: &Frames) -> [Capsule; CAPSULES] {
    let shoulder_base = Vector3::new(0.0, 0.0, COMAU_SMART3_S2[0].d);
    let ends = [
        (Vector3::zeros(), shoulder_base),
        (shoulder_base, f.origin[1]),
        (f.origin[1], f.origin[2]),
        (f.origin[2], f.elbow_corner()),
        (f.elbow_corner(), f.origin[3]),
        (f.origin[3], f.origin[4]),
        (f.origin[5], f.origin[6]),
    ];
    let mut out = [Capsule { a: Vector3::zeros(), b: Vector3::zeros(), radius: 0.0 }; CAPSULES];
    for (k, (a, b)) in ends.into_iter().enumerate() {
        out[k] = Capsule { a, b, radius: CAPSULE_RADII[k] };
    }
    out
}

/// An upper bound on how far from the shoulder (o_1) the tip can reach: the sum of the
/// lengths of the DH steps beyond it (triangle inequality).
pub fn reach_from_shoulder() -> f64 {
    COMAU_SMART3_S2[1..].iter().map(|j| j.a.hypot(j.d)).sum()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn deg(q: [f64; 6]) -> [f64; 6] {
        q.map(f64::to_radians)
    }

    fn assert_close(v: Vector3<f64>, expect: [f64; 3], what: &str) {
        let e = Vector3::from(expect);
        assert!((v - e).norm() < 1e-9, "{what}: got {v:?}, expected {e:?}");
    }

    #[test]
    fn zero_pose_matches_design() {
        let f = Frames::at(&[0.0; 6]);
        assert_close(f.wrist(), [0.90, -0.11, 0.25], "wrist at q=0");
        assert_close(f.tip(), [0.90, -0.11, -0.09], "tip at q=0");
    }

    #[test]
    fn home_pose_matches_design() {
        let f = Frames::at(&HOME);
        assert_close(f.elbow(), [0.15, 0.0, 1.55], "elbow at home");
        assert_close(f.wrist(), [0.80, -0.11, 1.65], "wrist at home");
        assert_close(f.tip(), [1.14, -0.11, 1.65], "tip at home");
        assert_eq!(Frames::at(&deg([0.0, 90.0, 0.0, 0.0, 0.0, 0.0])), f);
    }

    /// Independent check: the product of the 4x4 DH matrices, written out in full.
    fn dh_product(q: &[f64; 6]) -> nalgebra::Matrix4<f64> {
        let mut t = nalgebra::Matrix4::identity();
        for (i, j) in COMAU_SMART3_S2.iter().enumerate() {
            let (st, ct) = q[i].sin_cos();
            let (sa, ca) = j.alpha_deg.to_radians().sin_cos();
            #[rustfmt::skip]
            let a = nalgebra::Matrix4::new(
                ct, -st * ca,  st * sa, j.a * ct,
                st,  ct * ca, -ct * sa, j.a * st,
                0.0,      sa,       ca,      j.d,
                0.0,     0.0,      0.0,      1.0,
            );
            t *= a;
        }
        t
    }

    #[test]
    fn random_poses_match_dh_product() {
        use rand::{RngExt, SeedableRng};
        let mut rng = crate::SimRng::seed_from_u64(7);
        let (lo, hi) = (min_limits(), max_limits());
        for _ in 0..500 {
            let q: [f64; 6] = std::array::from_fn(|i| rng.random_range(lo[i]..hi[i]));
            let f = Frames::at(&q);
            let t = dh_product(&q);
            let tip = Vector3::new(t[(0, 3)], t[(1, 3)], t[(2, 3)]);
            let z = Vector3::new(t[(0, 2)], t[(1, 2)], t[(2, 2)]);
            let x = Vector3::new(t[(0, 0)], t[(1, 0)], t[(2, 0)]);
            assert!((f.tip() - tip).norm() < 1e-12, "{q:?}");
            assert!((f.z[6] - z).norm() < 1e-12 && (f.x[6] - x).norm() < 1e-12, "{q:?}");
        }
    }

    /// Checks `point_jacobian(joints, point(f))` against central differences of `point`.
    fn check_point_jacobian(
        q: [f64; 6],
        joints: usize,
        what: &str,
        point: impl Fn(&Frames) -> Vector3<f64>,
    ) {
        let f = Frames::at(&q);
        let jac = f.point_jacobian(joints, &point(&f));
        let h = 1e-6;
        for j in 0..6 {
            let (mut qp, mut qm) = (q, q);
            qp[j] += h;
            qm[j] -= h;
            let fd = (point(&Frames::at(&qp)) - point(&Frames::at(&qm))) / (2.0 * h);
            assert!((fd - jac[j]).norm() < 1e-8, "{what}, joint {j}: {fd:?} vs {:?}", jac[j]);
        }
    }

    #[test]
    fn point_jacobian_matches_finite_differences() {
        let q = [0.3, 1.2, -0.4, 0.7, 0.5, -0.2];
        check_point_jacobian(q, 6, "tip", Frames::tip);
        // A point on the elbow capsule moves with joints 1..3 only.
        check_point_jacobian(q, 3, "elbow", |f| (f.origin[2] + f.origin[3]) * 0.5);
        // The L's corner moves with joints 1 and 2 only: it lies on joint 3's axis.
        check_point_jacobian(q, CAPSULE_JOINTS[3], "elbow corner", Frames::elbow_corner);
    }

    #[test]
    fn the_elbow_is_an_l_of_two_capsules_around_its_corner() {
        let q = [0.3, 1.2, -0.4, 0.7, 0.5, -0.2];
        let f = Frames::at(&q);
        let c = f.elbow_corner();
        let (o2, o3) = (f.origin[2], f.origin[3]);
        assert!(((c - o2).norm() - 0.147).abs() < 1e-12 && ((o3 - c).norm() - 0.10).abs() < 1e-12);
        assert!((c - o2).dot(&(o3 - c)).abs() < 1e-12, "the legs are square");
        let caps = capsules(&f);
        assert_eq!((caps[3].a, caps[3].b, caps[4].a, caps[4].b), (o2, c, c, o3));
        // The old chord o2 -> o3 passes 8.3 cm from the corner, which the legs now cover.
        let chord = Capsule { a: o2, b: o3, radius: 0.0 };
        let (gap, _) = crate::geometry::capsule_sphere(&chord, &c, 0.0);
        assert!((gap - 0.147 * 0.10 / 0.147f64.hypot(0.10)).abs() < 1e-12 && gap > 0.082, "{gap}");
    }

    #[test]
    fn table_is_consistent() {
        for j in &COMAU_SMART3_S2 {
            assert!(j.min_deg < j.max_deg && j.max_speed_deg > 0.0 && !j.source.is_empty());
        }
        assert!(
            HOME.iter()
                .zip(min_limits().iter().zip(max_limits()))
                .all(|(q, (l, h))| *l <= *q && *q <= h)
        );
        let expected = 0.65 + 0.10f64.hypot(0.147) + 0.65 + 0.037 + 0.34;
        assert!((reach_from_shoulder() - expected).abs() < 1e-12);
    }
}
