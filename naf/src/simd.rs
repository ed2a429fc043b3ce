//! Runtime selection of wider vector instructions for the element-wise loops (Adam, clipping,
//! the soft update, the policy's dot products). The crate is built for baseline x86-64 so the
//! binary runs anywhere; these loops are compiled again with AVX2+FMA and AVX-512 and the best
//! one the CPU has is picked at run time. faer does the same for its matrix products.

/// Defines `$name(args)` that runs `$body` compiled for the widest instruction set available.
macro_rules! multiversion {
    (
        $(#[$meta:meta])*
        $vis:vis fn $name:ident<$t:ident: Real>($($arg:ident: $ty:ty),* $(,)?) $(-> $ret:ty)? $body:block
    ) => {
        $(#[$meta])*
        $vis fn $name<$t: $crate::Real>($($arg: $ty),*) $(-> $ret)? {
            #[inline(always)]
            fn kernel<$t: $crate::Real>($($arg: $ty),*) $(-> $ret)? $body

            #[cfg(target_arch = "x86_64")]
            {
                #[target_feature(enable = "avx512f,avx2,fma")]
                unsafe fn avx512<$t: $crate::Real>($($arg: $ty),*) $(-> $ret)? { kernel($($arg),*) }
                #[target_feature(enable = "avx2,fma")]
                unsafe fn avx2<$t: $crate::Real>($($arg: $ty),*) $(-> $ret)? { kernel($($arg),*) }
                if $crate::simd::baseline_only() {
                    return kernel($($arg),*);
                }
                if std::arch::is_x86_feature_detected!("avx512f") {
                    // SAFETY: the CPU supports every feature `avx512` was compiled for.
                    return unsafe { avx512($($arg),*) };
                }
                if std::arch::is_x86_feature_detected!("avx2") && std::arch::is_x86_feature_detected!("fma") {
                    // SAFETY: the CPU supports every feature `avx2` was compiled for.
                    return unsafe { avx2($($arg),*) };
                }
            }
            kernel($($arg),*)
        }
    };
}

pub(crate) use multiversion;

static BASELINE_ONLY: std::sync::atomic::AtomicBool = std::sync::atomic::AtomicBool::new(false);

/// Makes every multiversioned loop run its baseline x86-64 build (`true`) or the widest the CPU
/// has (`false`, the default), so that tests check the portable path on a machine with AVX-512.
/// The paths give the same bits: Rust never fuses a multiply and an add unasked, and the
/// explicit fused ones are exact on every path.
pub fn set_baseline_only(on: bool) {
    BASELINE_ONLY.store(on, std::sync::atomic::Ordering::Relaxed);
}

pub(crate) fn baseline_only() -> bool {
    BASELINE_ONLY.load(std::sync::atomic::Ordering::Relaxed)
}
