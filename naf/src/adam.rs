//! Adam (Kingma & Ba, 2015, in PyTorch's form), global gradient-norm clipping and the soft
//! target and average updates, on flat parameter vectors, in one pass over them.

use crate::Real;
use crate::simd::multiversion;

/// Adam's first-moment decay.
pub const BETA1: f64 = 0.9;
/// Adam's second-moment decay.
pub const BETA2: f64 = 0.999;
/// Adam's denominator epsilon.
pub const EPS: f64 = 1e-8;

/// Adam's state: both moments and the step count.
#[derive(Debug, Clone, PartialEq)]
pub struct Adam<T> {
    /// First moments.
    pub m: Vec<T>,
    /// Second moments.
    pub v: Vec<T>,
    /// Steps taken.
    pub step: u64,
}

impl<T: Real> Adam<T> {
    /// Zeroed state for `n` parameters.
    pub fn new(n: usize) -> Self {
        Self { m: vec![T::ZERO; n], v: vec![T::ZERO; n], step: 0 }
    }
}

impl<T: Real> Adam<T> {
    /// The whole parameter update in one pass over the parameters, instead of four (clip
    /// scaling, Adam, target, average): each parameter's gradient is scaled by `grad_scale`,
    /// Adam steps it, and the target and the average follow the new value, with the same
    /// operations per element as the separate passes, so the results are identical bits.
    pub fn step_and_follow(
        &mut self,
        params: &mut [T],
        grad: &[T],
        grad_scale: T,
        lr: f64,
        target: (&mut [T], f64),
        average: (&mut [T], f64),
    ) {
        self.step_and_follow_split(params, grad, grad_scale, lr, target, average, &[]);
    }

    /// [`Adam::step_and_follow`] with the parameters cut at `cuts` (ascending offsets), each
    /// piece on a thread of rayon's pool: element by element the same operations, so the same
    /// bits as one pass.
    #[allow(clippy::too_many_arguments)] // step_and_follow's, and where to cut
    pub fn step_and_follow_split(
        &mut self,
        params: &mut [T],
        grad: &[T],
        grad_scale: T,
        lr: f64,
        (target, tau): (&mut [T], f64),
        (average, rate): (&mut [T], f64),
        cuts: &[usize],
    ) {
        self.step += 1;
        let t = self.step as i32;
        let step_size = T::from_f64(lr / (1.0 - BETA1.powi(t)));
        let inv_bias2 = T::from_f64(1.0 / (1.0 - BETA2.powi(t)).sqrt());
        let follow =
            [T::from_f64(tau), T::from_f64(1.0 - tau), T::from_f64(rate), T::from_f64(1.0 - rate)];
        let (mut p, mut m, mut v) = (params, &mut self.m[..], &mut self.v[..]);
        let (mut g, mut tg, mut av) = (grad, target, average);
        if cuts.is_empty() {
            // Not even a scope: it would start rayon's pool for a one-thread run.
            fused_kernel(p, g, grad_scale, m, v, step_size, inv_bias2, tg, av, follow);
            return;
        }
        rayon::in_place_scope(|scope| {
            let mut start = 0;
            for &cut in cuts.iter().chain(std::iter::once(&usize::MAX)) {
                let len = cut.min(start + p.len()) - start;
                start += len;
                let (p0, p1) = std::mem::take(&mut p).split_at_mut(len);
                let (m0, m1) = std::mem::take(&mut m).split_at_mut(len);
                let (v0, v1) = std::mem::take(&mut v).split_at_mut(len);
                let (t0, t1) = std::mem::take(&mut tg).split_at_mut(len);
                let (a0, a1) = std::mem::take(&mut av).split_at_mut(len);
                let (g0, g1) = g.split_at(len);
                (p, m, v, tg, av, g) = (p1, m1, v1, t1, a1, g1);
                let mut piece = move || {
                    fused_kernel(p0, g0, grad_scale, m0, v0, step_size, inv_bias2, t0, a0, follow)
                };
                if p.is_empty() { piece() } else { scope.spawn(move |_| piece()) }
            }
        });
    }
}

/// Adds `others` into `sum`, element by element in their order, and returns the sum of
/// squares of the result as [`clip_factor`] takes it; the pieces between `cuts` (multiples of
/// its 1024-element blocks) run on threads of rayon's pool, and their sums are added in order.
pub fn sum_into_and_square<T: Real>(
    sum: &mut [T],
    others: &[&[T]],
    cuts: &[usize],
    squares: &mut [f64],
) -> f64 {
    debug_assert!(cuts.iter().all(|c| c % 1024 == 0) && squares.len() > cuts.len());
    if cuts.is_empty() {
        add_pieces(sum, others, 0..sum.len());
        return sum_squares(sum);
    }
    let mut rest = &mut sum[..];
    rayon::in_place_scope(|scope| {
        let mut start = 0;
        let mut sq = &mut squares[..];
        for &cut in cuts.iter().chain(std::iter::once(&usize::MAX)) {
            let len = cut.min(start + rest.len()) - start;
            let (piece, tail) = std::mem::take(&mut rest).split_at_mut(len);
            let (out, sq_tail) = std::mem::take(&mut sq).split_first_mut().expect("one per piece");
            (rest, sq) = (tail, sq_tail);
            let range = start..start + len;
            start += len;
            let job = move || {
                add_pieces(piece, others, range);
                *out = sum_squares(piece);
            };
            if rest.is_empty() { job() } else { scope.spawn(move |_| job()) }
        }
    });
    squares[..=cuts.len()].iter().sum()
}

fn add_pieces<T: Real>(piece: &mut [T], others: &[&[T]], range: std::ops::Range<usize>) {
    for o in others {
        add_kernel(piece, &o[range.clone()]);
    }
}

multiversion! {
    fn add_kernel<T: Real>(sum: &mut [T], x: &[T]) {
        for (s, x) in sum.iter_mut().zip(x) {
            *s += *x;
        }
    }
}

multiversion! {
    #[allow(clippy::too_many_arguments)] // one pass over every array the update touches
    fn fused_kernel<T: Real>(params: &mut [T], grad: &[T], grad_scale: T, m: &mut [T], v: &mut [T], step_size: T, inv_bias2: T, target: &mut [T], average: &mut [T], follow: [T; 4]) {
        let (b1, b2, eps) = (T::from_f64(BETA1), T::from_f64(BETA2), T::from_f64(EPS));
        let (c1, c2) = (T::ONE - b1, T::ONE - b2);
        let tiny = T::MIN_NORMAL;
        let n = params.len();
        let (grad, m, v, target, average) = (&grad[..n], &mut m[..n], &mut v[..n], &mut target[..n], &mut average[..n]);
        for i in 0..n {
            let g = grad[i] * grad_scale;
            let m1 = b1 * m[i] + c1 * g;
            let v1 = b2 * v[i] + c2 * g * g;
            // Moments of parameters whose gradient has died decay into subnormals, on which
            // sqrt and division take microcode assists (this loop ran 10x slower in training).
            // Flushing them to zero changes the step by less than eps does.
            m[i] = if m1 > tiny || m1 < -tiny { m1 } else { T::ZERO };
            v[i] = if v1 > tiny { v1 } else { T::ZERO };
            params[i] -= step_size * m[i] / (v[i].sqrt() * inv_bias2 + eps);
            target[i] = follow[0] * params[i] + follow[1] * target[i];
            average[i] = follow[2] * params[i] + follow[3] * average[i];
        }
    }
}

/// The factor that clips `grad` to a Euclidean norm of at most `max_norm` (0 disables), and
/// the norm before clipping.
pub fn clip_factor<T: Real>(grad: &[T], max_norm: f64) -> (T, f64) {
    clip_factor_of_squares(sum_squares(grad), max_norm)
}

/// [`clip_factor`] from the gradient's sum of squares.
pub fn clip_factor_of_squares<T: Real>(squares: f64, max_norm: f64) -> (T, f64) {
    let norm = squares.sqrt();
    let s = if max_norm > 0.0 && norm > max_norm { T::from_f64(max_norm / norm) } else { T::ONE };
    (s, norm)
}

multiversion! {
    /// Sum of squares: 16 lanes within blocks of 1024, blocks added in f64.
    fn sum_squares<T: Real>(x: &[T]) -> f64 {
        let mut total = 0.0;
        for block in x.chunks(1024) {
            let mut acc = [T::ZERO; 16];
            let (lanes, rest) = block.as_chunks::<16>();
            for c in lanes {
                for k in 0..16 {
                    acc[k] += c[k] * c[k];
                }
            }
            for (k, r) in rest.iter().enumerate() {
                acc[k] += *r * *r;
            }
            total += acc.iter().map(|a| a.to_f64()).sum::<f64>();
        }
        total
    }
}

/// The update as separate passes over the parameters (clipping, Adam, each soft update): the
/// plain form of [`Adam::step_and_follow`], which the tests hold it to bit for bit.
#[cfg(test)]
mod separate {
    use super::*;

    impl<T: Real> Adam<T> {
        /// One step: m = b1 m + (1 - b1) g; v = b2 v + (1 - b2) g^2;
        /// theta -= lr / (1 - b1^t) * m / (sqrt(v) / sqrt(1 - b2^t) + eps).
        pub(super) fn step(&mut self, params: &mut [T], grad: &[T], lr: f64) {
            self.step += 1;
            let t = self.step as i32;
            let step_size = T::from_f64(lr / (1.0 - BETA1.powi(t)));
            let inv_bias2 = T::from_f64(1.0 / (1.0 - BETA2.powi(t)).sqrt());
            adam_kernel(params, grad, &mut self.m, &mut self.v, step_size, inv_bias2);
        }
    }

    multiversion! {
        fn adam_kernel<T: Real>(params: &mut [T], grad: &[T], m: &mut [T], v: &mut [T], step_size: T, inv_bias2: T) {
            let (b1, b2, eps) = (T::from_f64(BETA1), T::from_f64(BETA2), T::from_f64(EPS));
            let (c1, c2) = (T::ONE - b1, T::ONE - b2);
            let tiny = T::MIN_NORMAL;
            for (((p, g), m), v) in params.iter_mut().zip(grad).zip(m.iter_mut()).zip(v.iter_mut()) {
                let m1 = b1 * *m + c1 * *g;
                let v1 = b2 * *v + c2 * *g * *g;
                // As in `fused_kernel`: subnormal moments flushed to zero.
                *m = if m1 > tiny || m1 < -tiny { m1 } else { T::ZERO };
                *v = if v1 > tiny { v1 } else { T::ZERO };
                *p -= step_size * *m / (v.sqrt() * inv_bias2 + eps);
            }
        }
    }

    /// Scales `grad` so its Euclidean norm is at most `max_norm` (0 disables); returns the norm
    /// before clipping.
    pub fn clip_grad_norm<T: Real>(grad: &mut [T], max_norm: f64) -> f64 {
        let norm = sum_squares(grad).sqrt();
        if max_norm > 0.0 && norm > max_norm {
            scale(grad, T::from_f64(max_norm / norm));
        }
        norm
    }

    multiversion! {
        fn scale<T: Real>(x: &mut [T], s: T) {
            for v in x.iter_mut() {
                *v *= s;
            }
        }
    }

    multiversion! {
        /// theta_T <- tau theta + (1 - tau) theta_T.
        pub fn soft_update_kernel<T: Real>(target: &mut [T], online: &[T], a: T, b: T) {
            for (t, o) in target.iter_mut().zip(online) {
                *t = a * *o + b * *t;
            }
        }
    }

    /// theta_T <- tau theta + (1 - tau) theta_T.
    pub fn soft_update<T: Real>(target: &mut [T], online: &[T], tau: f64) {
        soft_update_kernel(target, online, T::from_f64(tau), T::from_f64(1.0 - tau));
    }
}

#[cfg(test)]
mod tests {
    use super::separate::{clip_grad_norm, soft_update};
    use super::*;

    #[test]
    fn adam_matches_a_hand_computed_step() {
        let mut p = vec![1.0f64, -2.0];
        let mut adam = Adam::new(2);
        adam.step(&mut p, &[0.5, -0.1], 0.01);
        // First step: m = 0.1 g, v = 0.001 g^2; m-hat = g, v-hat = g^2: the step is lr * sign(g)
        // up to eps.
        assert!((p[0] - (1.0 - 0.01 * 0.5 / (0.5 + 1e-8))).abs() < 1e-15, "{p:?}");
        assert!((p[1] - (-2.0 + 0.01 * 0.1 / (0.1 + 1e-8))).abs() < 1e-15, "{p:?}");
        // Second step with another gradient, written out in full.
        adam.step(&mut p, &[0.2, 0.3], 0.01);
        let m0 = 0.9 * 0.05 + 0.1 * 0.2;
        let v0 = 0.999 * 0.001 * 0.25 + 0.001 * 0.04;
        let expect0 = (1.0 - 0.01 * 0.5 / (0.5 + 1e-8))
            - 0.01 / (1.0 - 0.81) * m0 / (v0.sqrt() / (1.0 - 0.999f64 * 0.999).sqrt() + 1e-8);
        assert!((p[0] - expect0).abs() < 1e-15, "{} vs {expect0}", p[0]);
        assert_eq!(adam.step, 2);
    }

    #[test]
    fn clipping_bounds_the_norm_and_keeps_direction() {
        let mut g = vec![3.0f32, 4.0];
        assert_eq!(clip_grad_norm(&mut g, 1.0), 5.0);
        assert!((g[0] - 0.6).abs() < 1e-7 && (g[1] - 0.8).abs() < 1e-7);
        let mut g = vec![0.3f32, 0.4];
        clip_grad_norm(&mut g, 1.0);
        assert_eq!(g, vec![0.3, 0.4]);
        let mut g = vec![30.0f32, 40.0];
        clip_grad_norm(&mut g, 0.0);
        assert_eq!(g, vec![30.0, 40.0]);
    }

    #[test]
    fn the_fused_update_gives_the_bits_of_the_separate_passes() {
        let n = 1000;
        let f = |k: usize, a: f32| (k as f32 * a).sin() * 0.5;
        let grad: Vec<f32> = (0..n).map(|k| f(k, 1.3) * 40.0).collect();
        let (mut p1, mut t1, mut a1) =
            ((0..n).map(|k| f(k, 0.7)).collect::<Vec<_>>(), vec![0.1f32; n], vec![-0.2f32; n]);
        let (mut p2, mut t2, mut a2) = (p1.clone(), t1.clone(), a1.clone());
        let (mut adam1, mut adam2) = (Adam::<f32>::new(n), Adam::<f32>::new(n));
        for _ in 0..3 {
            let mut g = grad.clone();
            clip_grad_norm(&mut g, 1.0);
            adam1.step(&mut p1, &g, 1e-3);
            soft_update(&mut t1, &p1, 0.001);
            soft_update(&mut a1, &p1, 1e-4);
            let (s, _) = clip_factor(&grad, 1.0);
            adam2.step_and_follow(&mut p2, &grad, s, 1e-3, (&mut t2, 0.001), (&mut a2, 1e-4));
        }
        let bits = |v: &[f32]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
        assert_eq!(bits(&p1), bits(&p2));
        assert_eq!(bits(&t1), bits(&t2));
        assert_eq!(bits(&a1), bits(&a2));
        assert_eq!(adam1, adam2);
    }

    #[test]
    fn the_pieces_on_threads_give_the_bits_of_one_pass() {
        let n = 5000;
        let f = |k: usize, a: f32| (k as f32 * a).sin() * 0.5;
        let shares: Vec<Vec<f32>> =
            (0..3).map(|j| (0..n).map(|k| f(k, 1.3 + j as f32) * 40.0).collect()).collect();
        let mut serial = shares[0].clone();
        for s in &shares[1..] {
            for (g, x) in serial.iter_mut().zip(s) {
                *g += *x;
            }
        }
        let others: Vec<&[f32]> = shares[1..].iter().map(|s| &s[..]).collect();
        let mut summed = shares[0].clone();
        let mut squares = vec![0.0; 3];
        let total = sum_into_and_square(&mut summed, &others, &[1024, 3072], &mut squares);
        assert!(summed == serial);
        let one_pass = sum_squares(&serial);
        assert!((total - one_pass).abs() <= 1e-12 * one_pass, "{total} vs {one_pass}");
        assert_eq!(squares[0], sum_squares(&serial[..1024]));
        let start =
            || ((0..n).map(|k| f(k, 0.7)).collect::<Vec<_>>(), vec![0.1f32; n], vec![-0.2f32; n]);
        let ((mut p1, mut t1, mut a1), (mut p2, mut t2, mut a2)) = (start(), start());
        let (mut adam1, mut adam2) = (Adam::<f32>::new(n), Adam::<f32>::new(n));
        for _ in 0..3 {
            adam1.step_and_follow(&mut p1, &serial, 0.5, 1e-3, (&mut t1, 0.001), (&mut a1, 1e-4));
            let (t, a) = ((&mut t2[..], 0.001), (&mut a2[..], 1e-4));
            adam2.step_and_follow_split(&mut p2, &serial, 0.5, 1e-3, t, a, &[1024, 3072]);
        }
        assert!(p1 == p2 && t1 == t2 && a1 == a2 && adam1 == adam2);
    }

    #[test]
    fn soft_update_formula() {
        let mut t = vec![1.0f64, 2.0];
        soft_update(&mut t, &[3.0, -2.0], 0.001);
        assert!((t[0] - (0.001 * 3.0 + 0.999 * 1.0)).abs() < 1e-15);
        assert!((t[1] - (0.001 * -2.0 + 0.999 * 2.0)).abs() < 1e-15);
        soft_update(&mut t, &[5.0, 5.0], 1.0);
        assert_eq!(t, vec![5.0, 5.0]);
    }
}
