//! Exploration noise (docs/design.md §4): Ornstein-Uhlenbeck or Brownian, per action dimension,
//! scaled by `scale * (1 - decay)^episode`.

use colav_config::{NoiseConfig, NoiseKind};
use rand::RngExt;

/// A standard normal draw (Box-Muller), from two uniforms.
pub fn standard_normal(rng: &mut impl rand::Rng) -> f64 {
    let u1 = 1.0 - rng.random::<f64>(); // in (0, 1]
    let u2: f64 = rng.random();
    (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
}

/// The noise process of one actor.
#[derive(Debug, Clone)]
pub struct Noise {
    cfg: NoiseConfig,
    state: Vec<f64>,
}

impl Noise {
    /// A process for `dim` action dimensions, at rest.
    pub fn new(cfg: &NoiseConfig, dim: usize) -> Self {
        Self { cfg: cfg.clone(), state: vec![0.0; dim] }
    }

    /// Back to rest (start of an episode).
    pub fn reset(&mut self) {
        self.state.fill(0.0);
    }

    /// The scale in episode `episode`: scale * (1 - decay)^episode, but not below min_scale
    /// (nor above scale).
    pub fn scale_at(&self, episode: u64) -> f64 {
        let decayed = self.cfg.scale * (1.0 - self.cfg.decay).powf(episode as f64);
        decayed.max(self.cfg.min_scale.min(self.cfg.scale))
    }

    /// Advances one step and returns the unscaled process value.
    /// OU: x += theta (0 - x) + sigma N(0, 1); Brownian: x += sigma N(0, 1), kept in [-1, 1]
    /// by reflection so that it stays a usable action perturbation.
    pub fn sample(&mut self, rng: &mut impl rand::Rng) -> &[f64] {
        let (theta, sigma) = (self.cfg.theta, self.cfg.sigma);
        for x in self.state.iter_mut() {
            match self.cfg.kind {
                NoiseKind::Ou => *x += -theta * *x + sigma * standard_normal(rng),
                NoiseKind::Brownian => {
                    *x += sigma * standard_normal(rng);
                    if *x > 1.0 {
                        *x = 2.0 - *x;
                    } else if *x < -1.0 {
                        *x = -2.0 - *x;
                    }
                    *x = x.clamp(-1.0, 1.0);
                }
                NoiseKind::None => *x = 0.0,
            }
        }
        &self.state
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    #[test]
    fn ou_is_mean_reverting_with_the_stationary_spread() {
        let cfg = NoiseConfig::default();
        let mut n = Noise::new(&cfg, 1);
        let mut rng = rand_pcg::Pcg64Mcg::seed_from_u64(0);
        let xs: Vec<f64> = (0..200_000).map(|_| n.sample(&mut rng)[0]).collect();
        let mean = xs.iter().sum::<f64>() / xs.len() as f64;
        let var = xs.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / xs.len() as f64;
        // x' = (1 - theta) x + sigma e: stationary variance sigma^2 / (1 - (1 - theta)^2).
        let expect = 0.2f64.powi(2) / (1.0 - 0.85f64.powi(2));
        assert!(mean.abs() < 0.02, "mean {mean}");
        assert!((var - expect).abs() < 0.05 * expect, "var {var} vs {expect}");
        // Consecutive values are correlated with coefficient 1 - theta.
        let cov = xs.windows(2).map(|w| (w[0] - mean) * (w[1] - mean)).sum::<f64>()
            / (xs.len() - 1) as f64;
        assert!((cov / var - 0.85).abs() < 0.02, "autocorrelation {}", cov / var);
    }

    #[test]
    fn brownian_wanders_within_bounds_and_scale_decays() {
        let cfg = NoiseConfig { kind: NoiseKind::Brownian, ..NoiseConfig::default() };
        let mut n = Noise::new(&cfg, 3);
        let mut rng = rand_pcg::Pcg64Mcg::seed_from_u64(1);
        let mut max: f64 = 0.0;
        for _ in 0..10_000 {
            for x in n.sample(&mut rng) {
                assert!(x.abs() <= 1.0);
                max = max.max(x.abs());
            }
        }
        assert!(max > 0.9, "a random walk reaches the bounds");
        assert_eq!(n.scale_at(0), 1.0);
        assert!((n.scale_at(100) - 0.99f64.powi(100)).abs() < 1e-12);
        let floored = Noise::new(&NoiseConfig { min_scale: 0.1, ..NoiseConfig::default() }, 2);
        assert!((floored.scale_at(100) - 0.99f64.powi(100)).abs() < 1e-12);
        assert_eq!(floored.scale_at(1000), 0.1);
        n.reset();
        let none = NoiseConfig { kind: NoiseKind::None, ..NoiseConfig::default() };
        assert!(Noise::new(&none, 2).sample(&mut rng).iter().all(|x| *x == 0.0));
    }

    #[test]
    fn standard_normal_has_unit_moments() {
        let mut rng = rand_pcg::Pcg64Mcg::seed_from_u64(2);
        let xs: Vec<f64> = (0..200_000).map(|_| standard_normal(&mut rng)).collect();
        let mean = xs.iter().sum::<f64>() / xs.len() as f64;
        let var = xs.iter().map(|x| x * x).sum::<f64>() / xs.len() as f64;
        assert!(mean.abs() < 0.01 && (var - 1.0).abs() < 0.02, "{mean} {var}");
    }
}
