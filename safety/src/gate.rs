//! The backup's gate (docs/design.md §3.1), a runtime monitor after the filter in the manner of
//! the simplex architecture: near the obstacle, the filtered command goes through only where,
//! after it, a filtered backup keeps the arm clear of an obstacle that chases it.

use colav_env::{ACT_DIM, ComauEnv};

/// The backup's gate (`safety.backup_steps`): `cmd` where the arm is further than
/// `safety.backup_distance` from the obstacle, or where after it the backup keeps the arm
/// clear of an obstacle that chases it; otherwise the backup's command where, taken now, it
/// keeps the arm clear longer than `cmd` does (a backup that cannot save the arm either is no
/// reason to overrule it).
pub fn gated(env: &ComauEnv, cmd: [f64; ACT_DIM]) -> [f64; ACT_DIM] {
    let s = &env.scene().safety;
    if s.backup_steps == 0 || env.clearance() > s.backup_distance {
        return cmd;
    }
    let kept = clear_for(env, &cmd);
    if kept > s.backup_steps {
        return cmd;
    }
    let b = backup(env);
    if clear_for(env, &b) > kept { b } else { cmd }
}

/// The backup: each joint toward the backup's pose at `safety.backup_gain` times its distance
/// from it (within its bound), filtered. The pose is the home pose with joint 1 turned
/// `safety.backup_turn` to the side the arm is on: away from the limits that corner an arm that
/// only flees, and out of the front of the workspace where the obstacle's box lies (the home
/// pose itself points into it, where a pursuer waits).
pub fn backup(env: &ComauEnv) -> [f64; ACT_DIM] {
    let (q, scene) = (env.q(), env.scene());
    let (mut pose, gain) = (colav_env::robot::HOME, scene.safety.backup_gain);
    let turn = scene.safety.backup_turn;
    pose[0] = if q[0] >= 0.0 { turn } else { -turn };
    let bound = &scene.env.velocity_bound;
    let nominal = std::array::from_fn(|i| (gain * (pose[i] - q[i]) / bound[i]).clamp(-1.0, 1.0));
    crate::filter::filter(env, &scene.safety, &nominal)
}

/// For how many steps `first`, then the backup for `safety.backup_steps` steps, keeps the arm
/// clear of an obstacle that chases it (setting v's adversary) from where it is now: 0 when
/// `first` collides, `backup_steps + 1` when the arm stays clear throughout.
fn clear_for(env: &ComauEnv, first: &[f64; ACT_DIM]) -> u32 {
    let scene = env.scene();
    let shielded = scene.shield.enabled
        && scene.obstacle.enabled
        && scene.shield.mode == colav_config::ShieldMode::Verified;
    let shield = shielded.then(|| crate::Actuators::of(scene));
    let mut sim = env.clone();
    sim.set_drive(colav_env::Drive::Behaviour(colav_config::Behaviour::Adversary));
    if lost(&mut sim, first, shield.as_ref()) {
        return 0;
    }
    let n = scene.safety.backup_steps;
    (1..=n)
        .find(|_| {
            let b = backup(&sim);
            lost(&mut sim, &b, shield.as_ref())
        })
        .unwrap_or(n + 1)
}

/// Steps `sim` by `cmd`: whether the arm then collides or, behind the verified shield (its
/// actuators `shield`), has no verified way left to brake ([`crate::shield::braking_verified`]):
/// the shield would have braked it before it got there, and a pursuer that does not stop then
/// reaches a stopped arm. Behind plain separation monitoring, the baseline the shield is
/// measured against, the gate stays as it was without either (`shield` is `None`).
fn lost(sim: &mut ComauEnv, cmd: &[f64; ACT_DIM], shield: Option<&crate::Actuators>) -> bool {
    if sim.step(cmd).collided {
        return true;
    }
    shield.is_some_and(|act| {
        !crate::shield::braking_verified(act, &crate::sensed(sim), sim.q(), sim.qd())
    })
}
