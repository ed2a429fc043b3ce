//! The NAF learner: online and target networks, Adam, and one TD update on a minibatch.

use crate::adam::{Adam, clip_factor};
use crate::head::q_and_grad;
use crate::network::{Layout, Policy, Workspace, backward, forward};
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
    /// The TD loss before the step.
    pub loss: f64,
    /// Mean Q(s, a) of the batch.
    pub mean_q: f64,
    /// Gradient norm before clipping.
    pub grad_norm: f64,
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
    grad: Vec<T>,
    ws: Workspace<T>,
    ws_target: Workspace<T>,
    y: Vec<T>,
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
            grad: vec![T::ZERO; n],
            ws: Workspace::new(&layout, batch),
            ws_target: Workspace::new(&layout, batch),
            y: vec![T::ZERO; batch],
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
        self.ws.batch()
    }

    /// The gradient of the last [`Naf::loss_and_grad`] call.
    pub fn grad(&self) -> &[T] {
        &self.grad
    }

    /// The greedy action mu(s) of the online network for one state, into `out`.
    pub fn mu(&mut self, obs: &[T], out: &mut [T]) {
        let (a, b) = &mut self.scratch;
        crate::network::mu_kernel(&self.layout, &self.online, obs, a, b, out);
    }

    /// TD targets y = r + gamma * not_done * V_target(s') into the agent's buffer.
    fn targets(&mut self, batch: &Batch<T>) {
        forward(&self.layout, &self.target, &batch.next_obs, &mut self.ws_target);
        let out_dim = self.layout.out_dim();
        let gamma = T::from_f64(self.hyper.gamma);
        let out = self.ws_target.output();
        for b in 0..batch.size {
            self.y[b] = batch.reward[b] + gamma * batch.not_done[b] * out[b * out_dim];
        }
    }

    /// The loss of `batch` under the online parameters and its gradient (into the agent's
    /// gradient buffer); returns (loss, mean Q). Targets come from the target network, held fixed.
    pub fn loss_and_grad(&mut self, batch: &Batch<T>) -> (f64, f64) {
        assert_eq!(batch.size, self.ws.batch(), "batch size does not match the agent's buffers");
        self.targets(batch);
        forward(&self.layout, &self.online, &batch.obs, &mut self.ws);
        let (act, out_dim) = (self.layout.act_dim, self.layout.out_dim());
        let clamp = T::from_f64(self.hyper.log_diag_clamp);
        let n = batch.size as f64;
        let (mut loss, mut sum_q) = (0.0, 0.0);
        let (out, d_out) = self.ws.output_and_grad_mut();
        for b in 0..batch.size {
            let o = &out[b * out_dim..(b + 1) * out_dim];
            let a = &batch.act[b * act..(b + 1) * act];
            let d_o = &mut d_out[b * out_dim..(b + 1) * out_dim];
            // dQ/do first; the loss's derivative dL/dQ, known once Q is, scales it after.
            let q = q_and_grad(o, a, act, clamp, T::ONE, d_o);
            let delta = (q - self.y[b]).to_f64();
            let (l, dl) = if self.hyper.huber_loss && delta.abs() > 1.0 {
                (delta.abs() - 0.5, delta.signum())
            } else if self.hyper.huber_loss {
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
        }
        backward(&self.layout, &self.online, &batch.obs, &mut self.ws, &mut self.grad);
        (loss / n, sum_q / n)
    }

    /// One update: TD loss, backward pass, gradient clipping, Adam, soft target update, and the
    /// running average.
    pub fn update(&mut self, batch: &Batch<T>) -> UpdateStats {
        let (loss, mean_q) = self.loss_and_grad(batch);
        let (scale, grad_norm) = clip_factor(&self.grad, self.hyper.grad_clip);
        let h = &self.hyper;
        self.adam.step_and_follow(
            &mut self.online,
            &self.grad,
            scale,
            h.learning_rate,
            (&mut self.target, h.tau),
            (&mut self.average, h.average_rate),
        );
        UpdateStats { loss, mean_q, grad_norm }
    }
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
