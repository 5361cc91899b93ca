//! Diagonal Gaussians: the RSSM's prior and posterior, and their KL divergence.

use tch::Tensor;

/// A diagonal Gaussian; `mean` and `std` have the same shape [..., D].
#[derive(Debug)]
pub struct DiagGaussian {
    pub mean: Tensor,
    pub std: Tensor,
}

impl DiagGaussian {
    /// Splits [..., 2D] into mean and std = softplus(raw) + min_std (Dreamer v1: min_std 0.1).
    pub fn from_raw(raw: &Tensor, min_std: f64) -> DiagGaussian {
        let parts = raw.chunk(2, -1);
        DiagGaussian {
            mean: parts[0].shallow_clone(),
            std: parts[1].softplus() + min_std,
        }
    }

    /// Reparameterised sample mean + std · noise, noise ~ N(0, 1) of the same shape.
    pub fn rsample_with(&self, noise: &Tensor) -> Tensor {
        &self.mean + &self.std * noise
    }

    /// KL(self ‖ other), summed over the last dim: [..., D] -> [...].
    pub fn kl(&self, other: &DiagGaussian) -> Tensor {
        let var_ratio = (&self.std / &other.std).square();
        let t1 = ((&self.mean - &other.mean) / &other.std).square();
        ((var_ratio + t1 - 1.0 - var_ratio_log(&self.std, &other.std)) * 0.5).sum_dim_intlist(
            -1,
            false,
            tch::Kind::Float,
        )
    }

    pub fn detach(&self) -> DiagGaussian {
        DiagGaussian {
            mean: self.mean.detach(),
            std: self.std.detach(),
        }
    }

    /// Entropy summed over the last dim: [..., D] -> [...].
    pub fn entropy(&self) -> Tensor {
        (self.std.log() + 0.5 * (1.0 + (2.0 * std::f64::consts::PI).ln())).sum_dim_intlist(
            -1,
            false,
            tch::Kind::Float,
        )
    }
}

/// log(σq² / σp²).
fn var_ratio_log(std_q: &Tensor, std_p: &Tensor) -> Tensor {
    (std_q / std_p).log() * 2.0
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn kl_matches_closed_form_per_dimension() {
        // KL(N(μq,σq²) ‖ N(μp,σp²)) = ln(σp/σq) + (σq² + (μq−μp)²)/(2σp²) − ½, summed over dims.
        let (mq, sq, mp, sp) = ([0.3f32, -1.0], [0.5f32, 2.0], [1.0f32, 0.0], [1.5f32, 1.0]);
        let q = DiagGaussian {
            mean: Tensor::from_slice(&mq),
            std: Tensor::from_slice(&sq),
        };
        let p = DiagGaussian {
            mean: Tensor::from_slice(&mp),
            std: Tensor::from_slice(&sp),
        };
        let expected: f64 = (0..2)
            .map(|i| {
                let (mq, sq, mp, sp) = (mq[i] as f64, sq[i] as f64, mp[i] as f64, sp[i] as f64);
                (sp / sq).ln() + (sq * sq + (mq - mp).powi(2)) / (2.0 * sp * sp) - 0.5
            })
            .sum();
        let got = q.kl(&p).double_value(&[]);
        assert!(
            (got - expected).abs() < 1e-5,
            "kl {got} vs closed form {expected}"
        );
        assert!(
            q.kl(&q).double_value(&[]).abs() < 1e-6,
            "KL of a distribution to itself is 0"
        );
        // Entropy of N(0, σ²) per dim: ½ ln(2πe σ²).
        let e = q.entropy().double_value(&[]);
        let expected_e: f64 = sq
            .iter()
            .map(|&s| {
                0.5 * (2.0 * std::f64::consts::PI * std::f64::consts::E * (s as f64).powi(2)).ln()
            })
            .sum();
        assert!((e - expected_e).abs() < 1e-5);
    }
}
