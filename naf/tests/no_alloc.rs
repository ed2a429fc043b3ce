//! An update and a policy call allocate nothing: counted by a global allocator wrapper.

use colav_naf::{Batch, Hyper, Layout, Naf};
use rand::SeedableRng;

#[global_allocator]
static GLOBAL: colav_alloc_count::Counting = colav_alloc_count::Counting;

#[test]
fn updates_and_policy_calls_do_not_allocate() {
    let mut rng = rand_pcg::Pcg64Mcg::seed_from_u64(0);
    let layout = Layout::new(24, 6, &[64, 64]);
    let hyper = Hyper::from_config(&colav_config::NafConfig::default());
    let mut agent = Naf::<f32>::new(layout.clone(), hyper, 16, &mut rng);
    let batch = Batch::<f32>::new(&layout, 16);
    let mut policy = agent.policy();
    let obs = [0.1f32; 24];
    let mut out = [0.0f32; 6];
    agent.update(&batch);
    policy.mu(&obs, &mut out);
    let (allocs, ()) = colav_alloc_count::count(|| {
        for _ in 0..50 {
            agent.update(&batch);
            policy.mu(&obs, &mut out);
        }
    });
    assert_eq!(allocs, 0, "{allocs} allocations in 50 updates");
}
