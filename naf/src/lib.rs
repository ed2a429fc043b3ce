//! Normalized Advantage Functions (Gu et al., 2016) as docs/design.md §4 specifies:
//! Q(s, a) = V(s) - 1/2 (a - mu(s))^T L L^T (a - mu(s)), one MLP trunk with a linear output
//! layer holding V, mu (through tanh) and the lower triangle of L (exp on its diagonal, clamped).
//!
//! Everything is generic over the float type so that the hand-written backward pass can be
//! checked against finite differences in f64; training runs in f32. Matrix products go through
//! faer; an update allocates nothing.

pub mod adam;
pub mod agent;
pub mod head;
pub mod model;
pub mod network;
pub mod simd;
pub mod tensors;

pub use agent::{Batch, Naf, Params, UpdateStats};
pub use network::{Layout, Policy};

use std::fmt::Debug;
use std::ops::{Add, AddAssign, Div, Mul, MulAssign, Neg, Sub, SubAssign};

/// The float types the network runs in (f32 for training, f64 for gradient checks).
pub trait Real:
    faer::traits::ComplexField
    + Copy
    + Default
    + Debug
    + PartialOrd
    + Send
    + Sync
    + 'static
    + Add<Output = Self>
    + Sub<Output = Self>
    + Mul<Output = Self>
    + Div<Output = Self>
    + Neg<Output = Self>
    + AddAssign
    + SubAssign
    + MulAssign
{
    /// 0.
    const ZERO: Self;
    /// 1.
    const ONE: Self;
    /// The smallest positive normal value; below it arithmetic turns slow (subnormals).
    const MIN_NORMAL: Self;
    /// Conversion from f64 (rounding for f32).
    fn from_f64(x: f64) -> Self;
    /// Conversion to f64.
    fn to_f64(self) -> f64;
    /// e^x.
    fn exp(self) -> Self;
    /// tanh x.
    fn tanh(self) -> Self;
    /// Square root.
    fn sqrt(self) -> Self;
    /// self * a + b rounded once (an FMA instruction where the CPU has one, else libm's
    /// exact software fma: the same bits on every path).
    fn mul_add(self, a: Self, b: Self) -> Self;
}

macro_rules! real {
    ($t:ty) => {
        impl Real for $t {
            const ZERO: Self = 0.0;
            const ONE: Self = 1.0;
            const MIN_NORMAL: Self = <$t>::MIN_POSITIVE;
            #[inline]
            fn from_f64(x: f64) -> Self {
                x as $t
            }
            #[inline]
            fn to_f64(self) -> f64 {
                self as f64
            }
            #[inline]
            fn exp(self) -> Self {
                <$t>::exp(self)
            }
            #[inline]
            fn tanh(self) -> Self {
                <$t>::tanh(self)
            }
            #[inline]
            fn sqrt(self) -> Self {
                <$t>::sqrt(self)
            }
            #[inline]
            fn mul_add(self, a: Self, b: Self) -> Self {
                <$t>::mul_add(self, a, b)
            }
        }
    };
}
real!(f32);
real!(f64);

/// The NAF constants of one agent, taken from [`colav_config::NafConfig`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Hyper {
    /// Discount factor.
    pub gamma: f64,
    /// Soft target update rate.
    pub tau: f64,
    /// Rate of the running average of the online weights (1: the online weights).
    pub average_rate: f64,
    /// Adam learning rate.
    pub learning_rate: f64,
    /// Global gradient-norm clip (0 disables).
    pub grad_clip: f64,
    /// Bound on the raw log-diagonal of L.
    pub log_diag_clamp: f64,
    /// Huber instead of squared TD error.
    pub huber_loss: bool,
    /// Weight of the penalty on mu's pre-tanh values beyond `mu_bound` (0: none).
    pub mu_penalty: f64,
    /// Where that penalty starts.
    pub mu_bound: f64,
    /// Weight of the behaviour-cloning term on demonstrated transitions (0: none).
    pub bc_weight: f64,
}

impl Hyper {
    /// The constants of a configuration.
    pub fn from_config(c: &colav_config::NafConfig) -> Self {
        Self {
            gamma: c.gamma,
            tau: c.tau,
            average_rate: c.average_rate,
            learning_rate: c.learning_rate,
            grad_clip: c.grad_clip,
            log_diag_clamp: c.log_diag_clamp,
            huber_loss: c.huber_loss,
            mu_penalty: c.mu_penalty,
            mu_bound: c.mu_bound,
            bc_weight: c.bc_weight,
        }
    }
}
