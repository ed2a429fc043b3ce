//! A global allocator wrapper that counts the allocations one thread makes, for tests that
//! prove a hot path allocates nothing. Only the calling thread of [`count`] is counted: the
//! test harness's own threads allocate at any time and made such tests flaky when every
//! thread counted.

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;

/// The system allocator, counting inside [`count`]; install with `#[global_allocator]`.
pub struct Counting;

thread_local! {
    // Const-initialised and without a destructor, so reading it never allocates.
    static COUNT: Cell<Option<usize>> = const { Cell::new(None) };
}

// SAFETY: every call is forwarded unchanged to the system allocator.
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        let _ = COUNT.try_with(|c| {
            if let Some(n) = c.get() {
                c.set(Some(n + 1));
            }
        });
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        unsafe { System.dealloc(ptr, layout) }
    }
}

/// Runs `f` and returns how many allocations this thread made during it, with `f`'s result.
/// Counts nothing unless [`Counting`] is the global allocator.
pub fn count<R>(f: impl FnOnce() -> R) -> (usize, R) {
    COUNT.with(|c| c.set(Some(0)));
    let r = f();
    let n = COUNT.with(|c| c.replace(None)).unwrap_or(0);
    (n, r)
}

#[cfg(test)]
mod tests {
    #[global_allocator]
    static GLOBAL: super::Counting = super::Counting;

    #[test]
    fn counts_this_threads_allocations_only() {
        let (n, v) = super::count(|| vec![1u8; 100]);
        assert_eq!((n, v.len()), (1, 100));
        let other = || (0..1000).map(|i| vec![i as u8; 8]).collect::<Vec<_>>().len();
        let (n, _) = super::count(|| std::thread::spawn(other).join().unwrap());
        assert!(n < 1000, "the other thread's 1000 allocations are not counted: {n}");
        let (n, _) = super::count(|| 2 + 2);
        assert_eq!(n, 0);
    }
}
