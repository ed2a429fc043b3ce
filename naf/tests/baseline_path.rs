//! The portable build of every multiversioned kernel gives the same bits as the one this CPU
//! dispatches to (AVX2 or AVX-512), so a machine without them trains and acts identically. Its
//! own test binary: the switch is process-wide.

use colav_naf::simd::set_baseline_only;
use colav_naf::{Batch, Hyper, Layout, Naf};
use rand::{RngExt, SeedableRng};
use rand_pcg::Pcg64Mcg;

fn agent(layout: &Layout, batch: usize) -> (Naf<f32>, Vec<Batch<f32>>) {
    let mut rng = Pcg64Mcg::seed_from_u64(3);
    let hyper = Hyper::from_config(&colav_config::NafConfig::default());
    let agent = Naf::<f32>::new(layout.clone(), hyper, batch, &mut rng);
    let batches = (0..4)
        .map(|_| {
            let mut b = Batch::<f32>::new(layout, batch);
            for v in b.obs.iter_mut().chain(&mut b.next_obs).chain(&mut b.act).chain(&mut b.reward)
            {
                *v = rng.random_range(-1.0..1.0);
            }
            b
        })
        .collect();
    (agent, batches)
}

/// Twenty updates and then the policy's actions on a few states, all as bits.
fn run(layout: &Layout, batch: usize, threads: usize) -> (Vec<u32>, Vec<u32>) {
    let (mut agent, batches) = agent(layout, batch);
    agent.set_threads(threads);
    let mut losses = Vec::new();
    for k in 0..20 {
        let s = agent.update(&batches[k % batches.len()]);
        losses.push((s.loss as f32).to_bits());
    }
    let mut params: Vec<u32> = agent.online.iter().map(|x| x.to_bits()).collect();
    params.extend(agent.target.iter().chain(&agent.average).map(|x| x.to_bits()));
    params.extend(losses);
    let mut policy = agent.average_policy();
    let mut actions = Vec::new();
    let mut out = vec![0.0f32; layout.act_dim];
    for s in 0..8 {
        let obs: Vec<f32> =
            (0..layout.obs_dim).map(|i| ((s * 31 + i) as f32 * 0.7).sin()).collect();
        policy.mu(&obs, &mut out);
        actions.extend(out.iter().map(|x| x.to_bits()));
    }
    (params, actions)
}

#[test]
fn the_portable_path_gives_the_dispatched_paths_bits() {
    // The default shape, and odd widths that leave partial vectors everywhere.
    for (layout, batch, threads) in [
        (Layout::new(24, 6, &[256, 256]), 64, 1),
        (Layout::new(24, 6, &[256, 256]), 64, 2),
        (Layout::new(7, 3, &[30, 45]), 13, 1),
    ] {
        set_baseline_only(false);
        let wide = run(&layout, batch, threads);
        set_baseline_only(true);
        let portable = run(&layout, batch, threads);
        set_baseline_only(false);
        assert!(wide.0 == portable.0, "{:?}: the update's bits differ", layout.hidden);
        assert!(wide.1 == portable.1, "{:?}: the policy's actions differ", layout.hidden);
    }
}
