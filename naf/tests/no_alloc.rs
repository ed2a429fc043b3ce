//! An update and a policy call allocate nothing: counted by a global allocator wrapper.

use std::alloc::{GlobalAlloc, Layout as AllocLayout, System};
use std::sync::atomic::{AtomicUsize, Ordering};

use colav_naf::{Batch, Hyper, Layout, Naf};
use rand::SeedableRng;

struct Counting;
static ALLOCS: AtomicUsize = AtomicUsize::new(0);

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: AllocLayout) -> *mut u8 {
        ALLOCS.fetch_add(1, Ordering::Relaxed);
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: AllocLayout) {
        unsafe { System.dealloc(ptr, layout) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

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
    let before = ALLOCS.load(Ordering::Relaxed);
    for _ in 0..50 {
        agent.update(&batch);
        policy.mu(&obs, &mut out);
    }
    let after = ALLOCS.load(Ordering::Relaxed);
    assert_eq!(after - before, 0, "{} allocations in 50 updates", after - before);
}
