//! A step allocates nothing: counted by a global allocator wrapper in this test binary.

use std::alloc::{GlobalAlloc, Layout, System};
use std::sync::atomic::{AtomicUsize, Ordering};

use colav_config::{Config, Setting};
use colav_env::ComauEnv;

struct Counting;
static ALLOCS: AtomicUsize = AtomicUsize::new(0);

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        ALLOCS.fetch_add(1, Ordering::Relaxed);
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        unsafe { System.dealloc(ptr, layout) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

#[test]
fn steps_and_resets_do_not_allocate() {
    for s in Setting::ALL {
        let mut cfg = Config::default();
        cfg.env.setting = s;
        let mut env = ComauEnv::new(&cfg).unwrap();
        let before = ALLOCS.load(Ordering::Relaxed);
        let mut sum = 0.0;
        for ep in 0..3 {
            env.reset(ep);
            for k in 0..360 {
                let a = [0.5, -0.3, (k as f64 * 0.1).sin(), 0.2, -0.1, 0.4];
                sum += env.step(&a).reward + env.observation()[0];
            }
        }
        let after = ALLOCS.load(Ordering::Relaxed);
        assert!(sum.is_finite());
        assert_eq!(after - before, 0, "setting {s}: {} allocations", after - before);
    }
}
