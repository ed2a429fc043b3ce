//! The MLP: parameters in one flat vector, a batched forward and backward pass on faer, and a
//! single-sample forward for acting.
//!
//! Layer l maps in_l -> out_l. Its weight is stored as PyTorch stores a `Linear` weight,
//! `[out, in]` row-major, which is faer's column-major `in x out` matrix `Wt`; its bias follows.
//! Activations are feature-major: a batch is an `features x B` column-major matrix whose column b
//! is sample b, so per-sample work reads contiguous memory.
//! Forward: Z = Wt^T X + b; backward: dWt = X dZ^T, db = rowsum(dZ), dX = Wt dZ.

use faer::linalg::matmul::matmul;
use faer::{Accum, MatMut, MatRef, Par};
use rand::RngExt;

use crate::Real;
use crate::simd::multiversion;

/// Largest action size the NAF head supports (its per-sample scratch lives on the stack).
pub const MAX_ACT: usize = 16;

/// Shape of a NAF network.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Layout {
    /// State size.
    pub obs_dim: usize,
    /// Action size.
    pub act_dim: usize,
    /// Hidden ReLU layer widths.
    pub hidden: Vec<usize>,
    /// (in, out) of every layer, computed once so the hot paths allocate nothing.
    layers: Vec<(usize, usize)>,
    /// (weight, bias) offsets of every layer in the flat parameter vector.
    offsets: Vec<(usize, usize)>,
}

impl Layout {
    /// A layout; panics on an action size above [`MAX_ACT`] or an empty trunk.
    pub fn new(obs_dim: usize, act_dim: usize, hidden: &[usize]) -> Self {
        assert!((1..=MAX_ACT).contains(&act_dim), "action size must be in 1..={MAX_ACT}");
        assert!(obs_dim >= 1 && !hidden.is_empty() && hidden.iter().all(|&h| h >= 1));
        let out_dim = 1 + act_dim + act_dim * (act_dim + 1) / 2;
        let mut dims = vec![obs_dim];
        dims.extend(hidden);
        dims.push(out_dim);
        let layers: Vec<(usize, usize)> = dims.windows(2).map(|w| (w[0], w[1])).collect();
        let mut off = 0;
        let offsets = layers
            .iter()
            .map(|&(i, o)| {
                let w = off;
                off += i * o + o;
                (w, w + i * o)
            })
            .collect();
        Self { obs_dim, act_dim, hidden: hidden.to_vec(), layers, offsets }
    }

    /// Entries of L's lower triangle.
    pub fn tri(&self) -> usize {
        self.act_dim * (self.act_dim + 1) / 2
    }

    /// Width of the output layer: V, mu, L.
    pub fn out_dim(&self) -> usize {
        1 + self.act_dim + self.tri()
    }

    /// (in, out) of every layer.
    pub fn layers(&self) -> &[(usize, usize)] {
        &self.layers
    }

    /// Offsets of each layer's weight and bias in the flat parameter vector.
    pub fn offsets(&self) -> &[(usize, usize)] {
        &self.offsets
    }

    /// The widest layer, input included.
    pub fn max_width(&self) -> usize {
        self.layers.iter().map(|&(i, o)| i.max(o)).max().unwrap_or(1)
    }

    /// Total number of parameters.
    pub fn n_params(&self) -> usize {
        self.layers().iter().map(|(i, o)| i * o + o).sum()
    }

    /// Multiply-adds of one sample's forward pass.
    pub fn macs(&self) -> usize {
        self.layers().iter().map(|(i, o)| i * o).sum()
    }

    /// Initial parameters: PyTorch's `Linear` default, U(-1/sqrt(in), 1/sqrt(in)), on the trunk;
    /// U(-3e-3, 3e-3) on the output layer so that V, mu and log-diag(L) start near zero.
    pub fn init<T: Real>(&self, rng: &mut impl rand::Rng) -> Vec<T> {
        let layers = self.layers();
        let last = layers.len() - 1;
        let mut p = Vec::with_capacity(self.n_params());
        for (l, &(i, o)) in layers.iter().enumerate() {
            let bound = if l == last { 3e-3 } else { 1.0 / (i as f64).sqrt() };
            for _ in 0..i * o + o {
                p.push(T::from_f64(rng.random_range(-bound..bound)));
            }
        }
        p
    }
}

/// Buffers of one batched forward and backward pass.
#[derive(Debug, Clone)]
pub struct Workspace<T> {
    batch: usize,
    /// Output of each layer (after ReLU for hidden layers), `out_l x B`.
    acts: Vec<Vec<T>>,
    /// Gradient of the loss with respect to each layer's pre-activation, `out_l x B`.
    grads: Vec<Vec<T>>,
}

impl<T: Real> Workspace<T> {
    /// Buffers for batches of `batch` samples.
    pub fn new(layout: &Layout, batch: usize) -> Self {
        let acts: Vec<Vec<T>> =
            layout.layers().iter().map(|&(_, o)| vec![T::ZERO; o * batch]).collect();
        Self { batch, grads: acts.clone(), acts }
    }

    /// Samples per batch.
    pub fn batch(&self) -> usize {
        self.batch
    }

    /// The network's output, `out_dim x B`, after [`forward`].
    pub fn output(&self) -> &[T] {
        self.acts.last().expect("a network has layers")
    }

    /// The output after [`forward`], and where the loss gradient with respect to it goes
    /// before [`backward`].
    pub fn output_and_grad_mut(&mut self) -> (&[T], &mut [T]) {
        let out = self.acts.last().expect("a network has layers");
        (out, self.grads.last_mut().expect("a network has layers"))
    }
}

fn wt<'a, T: Real>(params: &'a [T], w: usize, i: usize, o: usize) -> MatRef<'a, T> {
    MatRef::from_column_major_slice(&params[w..w + i * o], i, o)
}

/// Batched forward pass of `x` (`obs_dim x B`, column-major) into `ws`.
#[inline(always)]
pub fn forward<T: Real>(layout: &Layout, params: &[T], x: &[T], ws: &mut Workspace<T>) {
    let b = ws.batch;
    let layers = layout.layers();
    let offsets = layout.offsets();
    let last = layers.len() - 1;
    debug_assert_eq!(x.len(), layout.obs_dim * b);
    for l in 0..layers.len() {
        let (i, o) = layers[l];
        let (w, bias) = offsets[l];
        let (before, rest) = ws.acts.split_at_mut(l);
        let input = if l == 0 { x } else { &before[l - 1][..] };
        let out = &mut rest[0][..];
        matmul(
            MatMut::from_column_major_slice_mut(out, o, b),
            Accum::Replace,
            wt(params, w, i, o).transpose(),
            MatRef::from_column_major_slice(input, i, b),
            T::ONE,
            Par::Seq,
        );
        // The bias joins in the pass the ReLU makes anyway, not in one of its own before.
        let bias = &params[bias..bias + o];
        for col in out.chunks_exact_mut(o) {
            for (v, b) in col.iter_mut().zip(bias) {
                let z = *v + *b;
                // An unconditional store, so the loop vectorises to a max.
                *v = if l == last || z > T::ZERO { z } else { T::ZERO };
            }
        }
    }
}

/// Batched backward pass: from the output gradient in `ws` (see
/// [`Workspace::output_and_grad_mut`]) to the gradient of every parameter, written into `grad`.
#[inline(always)]
pub fn backward<T: Real>(
    layout: &Layout,
    params: &[T],
    x: &[T],
    ws: &mut Workspace<T>,
    grad: &mut [T],
) {
    let b = ws.batch;
    let layers = layout.layers();
    let offsets = layout.offsets();
    for l in (0..layers.len()).rev() {
        let (i, o) = layers[l];
        let (w, bias) = offsets[l];
        let input = if l == 0 { x } else { &ws.acts[l - 1][..] };
        let (gw, gb) = grad[w..bias + o].split_at_mut(i * o);
        let (lower, upper) = ws.grads.split_at_mut(l);
        let dz = &upper[0][..];
        matmul(
            MatMut::from_column_major_slice_mut(gw, i, o),
            Accum::Replace,
            MatRef::from_column_major_slice(input, i, b),
            MatRef::from_column_major_slice(dz, o, b).transpose(),
            T::ONE,
            Par::Seq,
        );
        gb.fill(T::ZERO);
        for col in dz.chunks_exact(o) {
            for (g, d) in gb.iter_mut().zip(col) {
                *g += *d;
            }
        }
        if l > 0 {
            let dx = &mut lower[l - 1][..];
            matmul(
                MatMut::from_column_major_slice_mut(dx, i, b),
                Accum::Replace,
                wt(params, w, i, o),
                MatRef::from_column_major_slice(dz, o, b),
                T::ONE,
                Par::Seq,
            );
            // Through the ReLU: the gradient passes where the activation was positive.
            for (g, a) in dx.iter_mut().zip(&ws.acts[l - 1]) {
                *g = if *a > T::ZERO { *g } else { T::ZERO };
            }
        }
    }
}

/// A copy of the online network for acting one state at a time, with its own scratch, so that
/// `mu(s)` allocates nothing.
///
/// It keeps its weights a second time, input-major (for each input, the weights to every
/// output in a row), so that a layer is a sum of weight rows scaled by the inputs: the sums
/// run in vector registers across outputs with no horizontal reduction, and an input the
/// ReLU zeroed skips its row (about half of them), which a dot product per output cannot.
/// The output layer keeps only mu's rows, all that acting needs. Rows are padded with zeros
/// to whole vectors.
#[derive(Debug, Clone)]
pub struct Policy {
    layout: Layout,
    params: Vec<f32>,
    /// Per layer: the bias of the outputs used, then `in` rows of their weights.
    by_input: Vec<f32>,
    a: Vec<f32>,
    b: Vec<f32>,
    /// The current layer's nonzero inputs: (index, value), as many as its widest layer.
    nonzero: Vec<(u32, f32)>,
}

impl Policy {
    /// A policy with the given parameters (`layout.n_params()` of them).
    pub fn new(layout: Layout, params: Vec<f32>) -> Self {
        assert_eq!(params.len(), layout.n_params(), "parameter count does not match the layout");
        let rows: Vec<PolicyLayer> = policy_layers(&layout).collect();
        let width = rows.iter().map(|r| r.inputs.max(r.stride)).max().unwrap_or(1);
        let mut p = Self {
            by_input: vec![0.0; rows.iter().map(|r| r.stride * (r.inputs + 1)).sum()],
            a: vec![0.0; width],
            b: vec![0.0; width],
            nonzero: vec![(0, 0.0); width],
            layout,
            params,
        };
        p.reorder();
        p
    }

    /// The layout.
    pub fn layout(&self) -> &Layout {
        &self.layout
    }

    /// Replaces the parameters (e.g. with newer broadcast weights).
    pub fn set_params(&mut self, params: &[f32]) {
        self.params.copy_from_slice(params);
        self.reorder();
    }

    /// The flat parameters.
    pub fn params(&self) -> &[f32] {
        &self.params
    }

    /// Writes the greedy action mu(s) = tanh(.) for state `obs` into `out` (`act_dim` values).
    pub fn mu(&mut self, obs: &[f32], out: &mut [f32]) {
        let Self { layout, by_input, a, b, nonzero, .. } = self;
        mu_by_input(layout, by_input, obs, a, b, nonzero, out);
    }

    /// Copies the parameters into `by_input`'s order.
    fn reorder(&mut self) {
        let mut k = 0;
        for (l, r) in policy_layers(&self.layout).enumerate() {
            let (w, bias) = self.layout.offsets()[l];
            let (first, n, i, stride) = (r.first, r.outputs, r.inputs, r.stride);
            let out = &mut self.by_input[k..k + stride * (i + 1)];
            out.fill(0.0);
            out[..n].copy_from_slice(&self.params[bias + first..bias + first + n]);
            for c in 0..i {
                for o in 0..n {
                    out[stride * (c + 1) + o] = self.params[w + (first + o) * i + c];
                }
            }
            k += stride * (i + 1);
        }
    }
}

/// What acting uses of one layer: every output of a hidden layer, mu's of the last.
struct PolicyLayer {
    inputs: usize,
    /// The first output used.
    first: usize,
    outputs: usize,
    /// `outputs` rounded up to whole vectors: the length of a stored row.
    stride: usize,
}

fn policy_layers(layout: &Layout) -> impl Iterator<Item = PolicyLayer> + '_ {
    let last = layout.layers().len() - 1;
    layout.layers().iter().enumerate().map(move |(l, &(inputs, o))| {
        let (first, outputs) = if l == last { (1, layout.act_dim) } else { (0, o) };
        PolicyLayer { inputs, first, outputs, stride: outputs.div_ceil(LANES) * LANES }
    })
}

/// f32 lanes of one AVX2 register; AVX-512 takes two at once.
const LANES: usize = 8;
/// Outputs per block of the policy's layer sums: 16 AVX-512 registers of accumulators.
const BLOCK: usize = 256;

multiversion! {
    /// mu(s) from the input-major weights of [`Policy`], with `a`, `b` and `nonzero` as scratch.
    fn mu_by_input<T: Real>(layout: &Layout, by_input: &[T], obs: &[T], a: &mut [T], b: &mut [T], nonzero: &mut [(u32, T)], out: &mut [T]) {
        let last = layout.layers().len() - 1;
        let (mut cur, mut next) = (a, b);
        cur[..obs.len()].copy_from_slice(obs);
        let mut k = 0;
        for (l, r) in policy_layers(layout).enumerate() {
            // Branch-free compaction: ReLU zeros fall in no pattern a predictor could learn.
            let mut len = 0;
            for (c, &x) in cur[..r.inputs].iter().enumerate() {
                nonzero[len] = (c as u32, x);
                len += usize::from(x != T::ZERO);
            }
            let (bias, rows) = by_input[k..k + r.stride * (r.inputs + 1)].split_at(r.stride);
            k += r.stride * (r.inputs + 1);
            let z = &mut next[..r.stride];
            z.copy_from_slice(bias);
            let (whole, rest) = z.as_chunks_mut::<BLOCK>();
            for (j, zb) in whole.iter_mut().enumerate() {
                axpy_rows(zb, rows, r.stride, j * BLOCK, &nonzero[..len]);
            }
            let (lanes, _) = rest.as_chunks_mut::<LANES>();
            for (j, zb) in lanes.iter_mut().enumerate() {
                axpy_rows(zb, rows, r.stride, whole.len() * BLOCK + j * LANES, &nonzero[..len]);
            }
            for v in z[..r.outputs].iter_mut() {
                *v = if l == last { v.tanh() } else if *v > T::ZERO { *v } else { T::ZERO };
            }
            std::mem::swap(&mut cur, &mut next);
        }
        out.copy_from_slice(&cur[..layout.act_dim]);
    }
}

/// `z += sum over (c, x) of x * rows[c][lo..lo + N]` for rows `stride` long, the sums in a
/// fixed-size accumulator the compiler keeps in registers.
#[inline(always)]
fn axpy_rows<T: Real, const N: usize>(
    z: &mut [T; N],
    rows: &[T],
    stride: usize,
    lo: usize,
    nonzero: &[(u32, T)],
) {
    let mut acc = *z;
    for &(c, x) in nonzero {
        let row: &[T; N] = rows[c as usize * stride + lo..][..N].try_into().expect("a whole row");
        for r in 0..N {
            acc[r] = x.mul_add(row[r], acc[r]);
        }
    }
    *z = acc;
}

multiversion! {
    /// mu(s) of the network `params` for one state, using `a` and `b` (each as wide as the widest
    /// layer) as scratch.
    pub(crate) fn mu_kernel<T: Real>(layout: &Layout, params: &[T], obs: &[T], a: &mut [T], b: &mut [T], out: &mut [T]) {
        let layers = layout.layers();
        let offsets = layout.offsets();
        let last = layers.len() - 1;
        let (mut cur, mut next) = (a, b);
        cur[..obs.len()].copy_from_slice(obs);
        for l in 0..layers.len() {
            let (i, o) = layers[l];
            let (w, bias) = offsets[l];
            // Only the mu rows of the output layer are needed to act.
            let (rows, first) = if l == last { (layout.act_dim, 1) } else { (o, 0) };
            for r in 0..rows {
                let row = &params[w + (first + r) * i..w + (first + r + 1) * i];
                let z = params[bias + first + r] + dot(row, &cur[..i]);
                next[r] = if l == last { z.tanh() } else if z > T::ZERO { z } else { T::ZERO };
            }
            std::mem::swap(&mut cur, &mut next);
        }
        out.copy_from_slice(&cur[..layout.act_dim]);
    }
}

/// A dot product in 16 independent lanes, which the compiler keeps in vector registers.
#[inline(always)]
fn dot<T: Real>(a: &[T], b: &[T]) -> T {
    const W: usize = 16;
    let mut acc = [T::ZERO; W];
    let (ca, ra) = a.as_chunks::<W>();
    let (cb, rb) = b.as_chunks::<W>();
    for (x, y) in ca.iter().zip(cb) {
        for k in 0..W {
            acc[k] += x[k] * y[k];
        }
    }
    let mut s = T::ZERO;
    for v in acc {
        s += v;
    }
    for (x, y) in ra.iter().zip(rb) {
        s += *x * *y;
    }
    s
}
