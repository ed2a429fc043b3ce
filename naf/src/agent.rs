//! The NAF learner: online and target networks, Adam, and one TD update on a minibatch.

use crate::adam::{Adam, clip_factor_of_squares, sum_into_and_square};
use crate::head::q_and_grad;
use crate::network::{Layout, Policy, Workspace, backward, forward};
use crate::simd::multiversion;
use crate::{Hyper, Real};

/// A minibatch, feature-major: column b of each matrix is sample b.
#[derive(Debug, Clone, PartialEq)]
pub struct Batch<T> {
    /// Samples.
    pub size: usize,
    /// States, `obs_dim x B`.
    pub obs: Vec<T>,
    /// Actions taken, `act_dim x B`.
    pub act: Vec<T>,
    /// Rewards (already scaled).
    pub reward: Vec<T>,
    /// Next states, `obs_dim x B`.
    pub next_obs: Vec<T>,
    /// 0 for a true terminal, 1 otherwise (time-limit ends bootstrap).
    pub not_done: Vec<T>,
    /// 1 for a demonstrated transition (a controller's, `--init-replay`), 0 otherwise: the
    /// behaviour-cloning term (`Hyper::bc_weight`) pulls mu toward the actions of those.
    pub demo: Vec<T>,
}

impl<T: Real> Batch<T> {
    /// A zeroed batch of `size` samples for `layout`.
    pub fn new(layout: &Layout, size: usize) -> Self {
        Self {
            size,
            obs: vec![T::ZERO; layout.obs_dim * size],
            act: vec![T::ZERO; layout.act_dim * size],
            reward: vec![T::ZERO; size],
            next_obs: vec![T::ZERO; layout.obs_dim * size],
            not_done: vec![T::ONE; size],
            demo: vec![T::ZERO; size],
        }
    }
}

/// The three parameter vectors of an agent, each flat in the layout's order.
#[derive(Debug, Clone, PartialEq)]
pub struct Params<T> {
    /// Trained by Adam.
    pub online: Vec<T>,
    /// Soft-updated copy the TD target bootstraps from.
    pub target: Vec<T>,
    /// Running average of `online`.
    pub average: Vec<T>,
}

/// What one update measured.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct UpdateStats {
    /// The loss before the step: the TD loss, plus the mu penalty and the cloning term when
    /// they are on.
    pub loss: f64,
    /// Mean Q(s, a) of the batch.
    pub mean_q: f64,
    /// Gradient norm before clipping.
    pub grad_norm: f64,
}

/// One thread's contiguous share of a minibatch, with its own buffers and gradient.
#[derive(Debug, Clone)]
struct Shard<T> {
    samples: std::ops::Range<usize>,
    ws: Workspace<T>,
    ws_target: Workspace<T>,
    y: Vec<T>,
    grad: Vec<T>,
    /// The last pass's sums of loss terms and of Q values.
    sums: (f64, f64),
}

impl<T: Real> Shard<T> {
    fn new(layout: &Layout, samples: std::ops::Range<usize>) -> Self {
        let len = samples.len();
        Self {
            samples,
            ws: Workspace::new(layout, len),
            ws_target: Workspace::new(layout, len),
            y: vec![T::ZERO; len],
            grad: vec![T::ZERO; layout.n_params()],
            sums: (0.0, 0.0),
        }
    }
}

/// `batch` samples in `threads` contiguous shares, the first ones a sample longer when the
/// split is uneven (more threads than samples leaves one sample each).
fn split(batch: usize, threads: usize) -> Vec<std::ops::Range<usize>> {
    let k = threads.clamp(1, batch.max(1));
    let (per, extra) = (batch / k, batch % k);
    let mut start = 0;
    (0..k)
        .map(|i| {
            let len = per + usize::from(i < extra);
            start += len;
            start - len..start
        })
        .collect()
}

/// A NAF agent.
#[derive(Debug, Clone)]
pub struct Naf<T> {
    layout: Layout,
    hyper: Hyper,
    /// Online parameters.
    pub online: Vec<T>,
    /// Target parameters.
    pub target: Vec<T>,
    /// Running average of the online parameters: the weights a trained agent is evaluated with.
    pub average: Vec<T>,
    /// Optimiser state.
    pub adam: Adam<T>,
    /// The batch's shares, one per thread; the first holds the summed gradient.
    shards: Vec<Shard<T>>,
    /// Where the parameters are cut into one piece per thread for the element-wise passes.
    cuts: Vec<usize>,
    /// Scratch for the pieces' sums of squares of the gradient.
    squares: Vec<f64>,
    batch: usize,
    scratch: (Vec<T>, Vec<T>),
}

impl<T: Real> Naf<T> {
    /// An agent with fresh parameters (target = average = online) for batches of `batch`
    /// samples.
    pub fn new(layout: Layout, hyper: Hyper, batch: usize, rng: &mut impl rand::Rng) -> Self {
        let online = layout.init::<T>(rng);
        let params = Params { target: online.clone(), average: online.clone(), online };
        Self::from_parts(layout, hyper, batch, params, Adam::new(0))
    }

    /// An agent from saved parts (an empty Adam state is zero-initialised).
    pub fn from_parts(
        layout: Layout,
        hyper: Hyper,
        batch: usize,
        params: Params<T>,
        adam: Adam<T>,
    ) -> Self {
        let n = layout.n_params();
        let Params { online, target, average } = params;
        assert!(
            online.len() == n && target.len() == n && average.len() == n,
            "parameter count does not match the layout"
        );
        let adam = if adam.m.is_empty() { Adam::new(n) } else { adam };
        Self {
            shards: vec![Shard::new(&layout, 0..batch)],
            cuts: Vec::new(),
            squares: vec![0.0],
            batch,
            scratch: (vec![T::ZERO; layout.max_width()], vec![T::ZERO; layout.max_width()]),
            layout,
            hyper,
            online,
            target,
            average,
            adam,
        }
    }

    /// The network shape.
    pub fn layout(&self) -> &Layout {
        &self.layout
    }

    /// The learning constants.
    pub fn hyper(&self) -> &Hyper {
        &self.hyper
    }

    /// The batch size the buffers are sized for.
    pub fn batch_size(&self) -> usize {
        self.batch
    }

    /// Splits each minibatch over `threads` threads (data parallel): each computes the loss
    /// gradient of a contiguous share, and the shares' gradients are summed in share order, so
    /// an update is bit-reproducible for a given thread count (not across counts: the sums
    /// are ordered differently). One thread is the serial update exactly.
    pub fn set_threads(&mut self, threads: usize) {
        self.shards =
            split(self.batch, threads).into_iter().map(|r| Shard::new(&self.layout, r)).collect();
        // Whole blocks of the gradient norm's sum per piece (see `sum_into_and_square`).
        let blocks = self.layout.n_params().div_ceil(1024);
        self.cuts = split(blocks, self.shards.len())
            .into_iter()
            .skip(1)
            .map(|r| r.start * 1024)
            .filter(|&c| c < self.layout.n_params())
            .collect();
        self.squares = vec![0.0; self.cuts.len() + 1];
    }

    /// Threads an update runs on.
    pub fn threads(&self) -> usize {
        self.shards.len()
    }

    /// The gradient of the last [`Naf::loss_and_grad`] call.
    pub fn grad(&self) -> &[T] {
        &self.shards[0].grad
    }

    /// The greedy action mu(s) of the online network for one state, into `out`.
    pub fn mu(&mut self, obs: &[T], out: &mut [T]) {
        let (a, b) = &mut self.scratch;
        crate::network::mu_kernel(&self.layout, &self.online, obs, a, b, out);
    }

    /// The loss of `batch` under the online parameters and its gradient (into the agent's
    /// gradient buffer); returns (loss, mean Q). Targets come from the target network, held fixed.
    pub fn loss_and_grad(&mut self, batch: &Batch<T>) -> (f64, f64) {
        let (loss, mean_q, _) = self.loss_grad_and_squares(batch);
        (loss, mean_q)
    }

    /// [`Naf::loss_and_grad`], and the gradient's sum of squares.
    fn loss_grad_and_squares(&mut self, batch: &Batch<T>) -> (f64, f64, f64) {
        assert_eq!(batch.size, self.batch, "batch size does not match the agent's buffers");
        let net = Nets {
            layout: &self.layout,
            hyper: &self.hyper,
            online: &self.online,
            target: &self.target,
        };
        let (first, rest) = self.shards.split_first_mut().expect("an agent has a shard");
        if rest.is_empty() {
            shard_loss_and_grad(&net, batch, first);
        } else {
            // rayon's threads live on between updates, so their buffers (faer's packing
            // space among them) stay allocated and warm; a thread spawned per update
            // started cold every time.
            rayon::in_place_scope(|scope| {
                for s in rest.iter_mut() {
                    scope.spawn(move |_| shard_loss_and_grad(&net, batch, s));
                }
                shard_loss_and_grad(&net, batch, first);
            });
        }
        let (mut loss, mut sum_q) = first.sums;
        for s in rest.iter() {
            (loss, sum_q) = (loss + s.sums.0, sum_q + s.sums.1);
        }
        // Empty (so allocating nothing) on one thread.
        let others: Vec<&[T]> = rest.iter().map(|s| &s.grad[..]).collect();
        let squares = sum_into_and_square(&mut first.grad, &others, &self.cuts, &mut self.squares);
        let n = batch.size as f64;
        (loss / n, sum_q / n, squares)
    }

    /// One update: TD loss, backward pass, gradient clipping, Adam, soft target update, and the
    /// running average.
    pub fn update(&mut self, batch: &Batch<T>) -> UpdateStats {
        let (loss, mean_q, squares) = self.loss_grad_and_squares(batch);
        let grad = &self.shards[0].grad;
        let (scale, grad_norm) = clip_factor_of_squares(squares, self.hyper.grad_clip);
        let h = &self.hyper;
        self.adam.step_and_follow_split(
            &mut self.online,
            grad,
            scale,
            h.learning_rate,
            (&mut self.target, h.tau),
            (&mut self.average, h.average_rate),
            &self.cuts,
        );
        UpdateStats { loss, mean_q, grad_norm }
    }
}

/// What every shard reads: the networks and the constants.
#[derive(Clone, Copy)]
struct Nets<'a, T> {
    layout: &'a Layout,
    hyper: &'a Hyper,
    online: &'a [T],
    target: &'a [T],
}

multiversion! {
    /// Shard `s` of `batch`: its TD targets, its loss terms' gradient (each divided by the
    /// whole batch's size, so the shards' gradients sum to the batch's) into `s.grad`, and the
    /// sums of its loss terms and Q values into `s.sums`. Compiled whole for each instruction
    /// set: faer's products leave the vector registers' upper halves in use, and baseline (SSE)
    /// loops between them, the head's above all, then ran several times slower.
    fn shard_loss_and_grad<T: Real>(net: &Nets<'_, T>, batch: &Batch<T>, s: &mut Shard<T>) {
        let (obs_dim, act, out_dim) = (net.layout.obs_dim, net.layout.act_dim, net.layout.out_dim());
        let r = s.samples.clone();
        let states = r.start * obs_dim..r.end * obs_dim;
        let obs = &batch.obs[states.clone()];
        // Only V is read, but the whole layer: a one-row product rounds V otherwise, and every
        // later bit of a training with it (docs/results/speed.md).
        forward(net.layout, net.target, &batch.next_obs[states], &mut s.ws_target);
        let gamma = T::from_f64(net.hyper.gamma);
        let out = s.ws_target.output();
        for (k, b) in r.clone().enumerate() {
            s.y[k] = batch.reward[b] + gamma * batch.not_done[b] * out[k * out_dim];
        }
        forward(net.layout, net.online, obs, &mut s.ws);
        let (out, d_out) = s.ws.output_and_grad_mut();
        let acts = &batch.act[r.start * act..r.end * act];
        let clamp = T::from_f64(net.hyper.log_diag_clamp);
        let (huber, n) = (net.hyper.huber_loss, batch.size as f64);
        let (mut loss, mut sum_q) = (0.0, 0.0);
        for (k, &y) in s.y.iter().enumerate() {
            let o = &out[k * out_dim..(k + 1) * out_dim];
            let a = &acts[k * act..(k + 1) * act];
            let d_o = &mut d_out[k * out_dim..(k + 1) * out_dim];
            // dQ/do first; the loss's derivative dL/dQ, known once Q is, scales it after.
            let q = q_and_grad(o, a, act, clamp, T::ONE, d_o);
            let delta = (q - y).to_f64();
            let (l, dl) = if huber && delta.abs() > 1.0 {
                (delta.abs() - 0.5, delta.signum())
            } else if huber {
                (0.5 * delta * delta, delta)
            } else {
                (delta * delta, 2.0 * delta)
            };
            loss += l;
            sum_q += q.to_f64();
            let g = T::from_f64(dl / n);
            for d in d_o.iter_mut() {
                *d *= g;
            }
            if net.hyper.mu_penalty > 0.0 {
                loss += mu_penalty(net.hyper, &o[1..1 + act], n, &mut d_o[1..1 + act]);
            }
            if net.hyper.bc_weight > 0.0 && batch.demo[r.start + k] != T::ZERO {
                loss += cloning(net.hyper.bc_weight, &o[1..1 + act], a, n, &mut d_o[1..1 + act]);
            }
        }
        backward(net.layout, net.online, obs, &mut s.ws, &mut s.grad);
        s.sums = (loss, sum_q);
    }
}

/// The penalty on pre-tanh values `z` beyond the bound, lambda / 2 (|z| - b)^2 each; its
/// gradient, divided by the batch's size `n` like the TD terms', added into `d_z`.
#[inline(always)]
fn mu_penalty<T: Real>(hyper: &Hyper, z: &[T], n: f64, d_z: &mut [T]) -> f64 {
    let (lambda, bound) = (hyper.mu_penalty, hyper.mu_bound);
    let mut sum = 0.0;
    for (z, d) in z.iter().zip(d_z) {
        let z = z.to_f64();
        let excess = z.abs() - bound;
        if excess > 0.0 {
            sum += 0.5 * lambda * excess * excess;
            *d += T::from_f64(lambda * excess * z.signum() / n);
        }
    }
    sum
}

/// The behaviour-cloning term of a demonstrated transition, lambda / 2 |tanh(z) - a|^2 with
/// `z` mu's pre-tanh values and `a` the demonstrated action; its gradient, divided by the
/// batch's size `n` like the TD terms', added into `d_z`. NAF's advantage is never positive, so
/// the Q filter of Nair et al. (2018), cloning only where the demonstration beats mu, would
/// never clone: the term is unfiltered, as in DQfD's and DDPGfD's supervised losses.
#[inline(always)]
fn cloning<T: Real>(lambda: f64, z: &[T], a: &[T], n: f64, d_z: &mut [T]) -> f64 {
    let mut sum = 0.0;
    for ((z, a), d) in z.iter().zip(a).zip(d_z) {
        let mu = z.to_f64().tanh();
        let miss = mu - a.to_f64();
        sum += 0.5 * lambda * miss * miss;
        *d += T::from_f64(lambda * miss * (1.0 - mu * mu) / n);
    }
    sum
}

impl Naf<f32> {
    /// A policy holding a copy of the online parameters (what actors explore with).
    pub fn policy(&self) -> Policy {
        Policy::new(self.layout.clone(), self.online.clone())
    }

    /// A policy holding a copy of the averaged parameters (what evaluations act with).
    pub fn average_policy(&self) -> Policy {
        Policy::new(self.layout.clone(), self.average.clone())
    }
}
