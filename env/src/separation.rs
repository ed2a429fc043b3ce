//! ISO 10218-2's speed and separation monitoring, as the measure every evaluation reports
//! (docs/design.md §3.2): the protective separation distance S_p the arm must keep from a
//! person, for its speed now.
//!
//!   S_p = v_h (T_r + T_s) + v_r T_r + v_r T_s / 2 + Z
//!
//! with v_h the person's speed bound (`obstacle.speed`), T_r the reaction time: the sensing
//! latency (`shield.latency`) and the control step (`env.dt`) a command lasts before the next
//! decision can brake, T_s the arm's stopping time at `accel_max` from its joint speeds now,
//! v_r the speed of its fastest capsule end now, v_r T_s / 2 the distance it travels while
//! braking at a constant deceleration, and Z the sensing error (`shield.sensing_error`). The
//! intrusion distance C of the standard is the obstacle's radius, which the separation (surface
//! to surface) already leaves out.

use colav_config::Scene;
use nalgebra::Vector3;

use crate::robot::{Frames, JOINTS};

/// Seconds the arm needs to brake to rest from joint velocities `qd` at `accel_max`.
pub fn stopping_time(accel_max: &[f64; JOINTS], qd: &[f64; JOINTS]) -> f64 {
    (0..JOINTS).map(|i| qd[i].abs() / accel_max[i]).fold(0.0, f64::max)
}

/// The speed of the arm's fastest capsule end, m/s, at pose `frames` moving at `qd` (on a rigid
/// link the velocity is affine along the axis, so an end is the fastest axis point). The ends
/// are the frame origins and the elbow's corner; their velocities follow from the base out,
/// v_{j+1} = v_j + w_j x (o_{j+1} - o_j) with w_j = sum over k <= j of z_k qd_k.
pub fn fastest_point(frames: &Frames, qd: &[f64; JOINTS]) -> f64 {
    let (mut w, mut v, mut fastest) = (Vector3::zeros(), Vector3::zeros(), 0.0f64);
    for j in 0..JOINTS {
        w += frames.z[j] * qd[j];
        if j == 2 {
            let corner = v + w.cross(&(frames.elbow_corner() - frames.origin[2]));
            fastest = fastest.max(corner.norm());
        }
        v += w.cross(&(frames.origin[j + 1] - frames.origin[j]));
        fastest = fastest.max(v.norm());
    }
    fastest
}

/// The standard's formula: S_p for a person of speed bound `v_h`, a reaction time `t_r`, a
/// stopping time `t_s`, the robot's speed `v_r` and a sensing error `error` (SI units).
pub fn s_p(v_h: f64, t_r: f64, t_s: f64, v_r: f64, error: f64) -> f64 {
    v_h * (t_r + t_s) + v_r * t_r + v_r * t_s / 2.0 + error
}

/// S_p for the arm at pose `frames` moving at `qd`, with `scene`'s bounds, metres.
pub fn protective_distance(scene: &Scene, frames: &Frames, qd: &[f64; JOINTS]) -> f64 {
    let t_r = scene.shield.latency + scene.env.dt;
    let t_s = stopping_time(&scene.env.accel_max, qd);
    s_p(scene.obstacle.speed, t_r, t_s, fastest_point(frames, qd), scene.shield.sensing_error)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn at_rest_s_p_is_what_the_person_covers_in_the_latency() {
        let scene = colav_config::Config::default().scene();
        let f = Frames::at(&crate::robot::HOME);
        let sp = protective_distance(&scene, &f, &[0.0; JOINTS]);
        let t_r = scene.shield.latency + scene.env.dt;
        let expect = scene.obstacle.speed * t_r + scene.shield.sensing_error;
        assert!((sp - expect).abs() < 1e-15, "{sp} {expect}");
    }

    #[test]
    fn the_fastest_end_is_the_fastest_capsule_end_by_the_jacobians() {
        use crate::robot::{CAPSULE_JOINTS, capsules};
        use rand::{RngExt, SeedableRng};
        let mut rng = crate::SimRng::seed_from_u64(3);
        for _ in 0..200 {
            let q: [f64; JOINTS] = std::array::from_fn(|_| rng.random_range(-3.0..3.0));
            let qd: [f64; JOINTS] = std::array::from_fn(|_| rng.random_range(-1.0..1.0));
            let f = Frames::at(&q);
            let mut by_jacobian: f64 = 0.0;
            for (k, c) in capsules(&f).iter().enumerate() {
                for p in [c.a, c.b] {
                    let jac = f.point_jacobian(CAPSULE_JOINTS[k], &p);
                    let v: Vector3<f64> = (0..JOINTS).map(|j| jac[j] * qd[j]).sum();
                    by_jacobian = by_jacobian.max(v.norm());
                }
            }
            let fast = fastest_point(&f, &qd);
            assert!((fast - by_jacobian).abs() < 1e-12, "{fast} {by_jacobian}");
        }
    }

    #[test]
    fn the_fastest_end_of_a_turning_arm_is_its_tip_at_the_tip_radius() {
        // Joint 1 alone at 1 rad/s: a point moves at its distance from the vertical axis.
        let f = Frames::at(&crate::robot::HOME);
        let v = fastest_point(&f, &[1.0, 0.0, 0.0, 0.0, 0.0, 0.0]);
        let tip = f.tip();
        assert!((v - tip.x.hypot(tip.y)).abs() < 1e-12, "{v}");
        // Stopping: the slowest joint to stop decides, at 8 rad/s^2.
        let t = stopping_time(&[8.0, 8.0, 8.0, 20.0, 20.0, 20.0], &[1.0, 0.0, 0.0, 2.0, 0.0, 0.0]);
        assert_eq!(t, 0.125);
    }
}
