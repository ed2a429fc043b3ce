//! The NAF head on one sample's output column o = [V, mu_raw (A), L_raw (A(A+1)/2)]:
//! mu = tanh(mu_raw); L lower-triangular, row-major packed (L_ij at i(i+1)/2 + j), with
//! L_ii = exp(clamp(raw, -c, c)); P = L L^T; Q = V - 1/2 |L^T (a - mu)|^2.

use crate::Real;
use crate::network::MAX_ACT;

/// Index of L_ij (i >= j) within the packed triangle.
#[inline]
pub fn tri_index(i: usize, j: usize) -> usize {
    i * (i + 1) / 2 + j
}

/// L's entries from the raw outputs, into `l` (packed).
#[inline(always)]
fn lower<T: Real>(raw: &[T], act: usize, clamp: T, l: &mut [T]) {
    for i in 0..act {
        for j in 0..=i {
            let k = tri_index(i, j);
            l[k] = if i == j {
                let r = raw[k];
                let r = if r > clamp {
                    clamp
                } else if r < -clamp {
                    -clamp
                } else {
                    r
                };
                r.exp()
            } else {
                raw[k]
            };
        }
    }
}

/// Q(s, a) from the output column `o`, and the intermediates mu, u = a - mu, w = L^T u and L.
#[inline(always)]
fn evaluate<T: Real>(o: &[T], a: &[T], act: usize, clamp: T, s: &mut Scratch<T>) -> T {
    lower(&o[1 + act..], act, clamp, &mut s.l);
    for i in 0..act {
        s.mu[i] = o[1 + i].tanh();
        s.u[i] = a[i] - s.mu[i];
    }
    let mut half_sq = T::ZERO;
    for j in 0..act {
        let mut acc = T::ZERO;
        for i in j..act {
            acc += s.l[tri_index(i, j)] * s.u[i];
        }
        s.w[j] = acc;
        half_sq += acc * acc;
    }
    o[0] - T::from_f64(0.5) * half_sq
}

/// Per-sample intermediates, on the stack.
struct Scratch<T> {
    mu: [T; MAX_ACT],
    u: [T; MAX_ACT],
    w: [T; MAX_ACT],
    l: [T; MAX_ACT * (MAX_ACT + 1) / 2],
}

impl<T: Real> Scratch<T> {
    fn new() -> Self {
        Self {
            mu: [T::ZERO; MAX_ACT],
            u: [T::ZERO; MAX_ACT],
            w: [T::ZERO; MAX_ACT],
            l: [T::ZERO; MAX_ACT * (MAX_ACT + 1) / 2],
        }
    }
}

/// Q(s, a) for one sample.
pub fn q_value<T: Real>(o: &[T], a: &[T], act: usize, log_diag_clamp: T) -> T {
    evaluate(o, a, act, log_diag_clamp, &mut Scratch::new())
}

/// Q(s, a) for one sample, and `g * dQ/do` written into `d_o` (the whole column).
#[inline(always)]
pub fn q_and_grad<T: Real>(
    o: &[T],
    a: &[T],
    act: usize,
    log_diag_clamp: T,
    g: T,
    d_o: &mut [T],
) -> T {
    let mut s = Scratch::new();
    let q = evaluate(o, a, act, log_diag_clamp, &mut s);
    d_o[0] = g;
    for i in 0..act {
        // dQ/dmu_i = (L w)_i; through tanh: (1 - mu_i^2).
        let mut lw = T::ZERO;
        for j in 0..=i {
            lw += s.l[tri_index(i, j)] * s.w[j];
        }
        d_o[1 + i] = g * lw * (T::ONE - s.mu[i] * s.mu[i]);
        // dQ/dL_ij = -w_j u_i; the diagonal through exp (zero where clamped).
        for j in 0..=i {
            let k = tri_index(i, j);
            let dl = -(s.w[j] * s.u[i]) * g;
            d_o[1 + act + k] = if i == j {
                let r = o[1 + act + k];
                if r > log_diag_clamp || r < -log_diag_clamp { T::ZERO } else { dl * s.l[k] }
            } else {
                dl
            };
        }
    }
    q
}

/// P = L L^T for one sample, as a dense row-major `act x act` matrix (for tests and reports).
pub fn precision<T: Real>(o: &[T], act: usize, log_diag_clamp: T) -> Vec<T> {
    let mut l = vec![T::ZERO; act * (act + 1) / 2];
    lower(&o[1 + act..], act, log_diag_clamp, &mut l);
    let mut p = vec![T::ZERO; act * act];
    for r in 0..act {
        for c in 0..act {
            let mut s = T::ZERO;
            for k in 0..=r.min(c) {
                s += l[tri_index(r, k)] * l[tri_index(c, k)];
            }
            p[r * act + c] = s;
        }
    }
    p
}
