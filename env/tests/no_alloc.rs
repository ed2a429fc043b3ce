//! A step allocates nothing: counted by a global allocator wrapper in this test binary.

use colav_config::{Config, Setting};
use colav_env::ComauEnv;

#[global_allocator]
static GLOBAL: colav_alloc_count::Counting = colav_alloc_count::Counting;

#[test]
fn steps_and_resets_do_not_allocate() {
    for s in Setting::ALL {
        let mut cfg = Config::default();
        cfg.env.setting = s;
        let mut env = ComauEnv::new(&cfg.scene()).unwrap();
        let (allocs, sum) = colav_alloc_count::count(|| {
            let mut sum = 0.0;
            for ep in 0..3 {
                env.reset(ep);
                for k in 0..360 {
                    let a = [0.5, -0.3, (k as f64 * 0.1).sin(), 0.2, -0.1, 0.4];
                    sum += env.step(&a).reward + env.observation()[0];
                }
            }
            sum
        });
        assert!(sum.is_finite());
        assert_eq!(allocs, 0, "setting {s}: {allocs} allocations");
    }
}
