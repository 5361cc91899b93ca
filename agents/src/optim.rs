//! Adam with global gradient-norm clipping, written on tensors so that its state (moments and
//! step count) can be saved and restored with a checkpoint; libtorch's C++ optimisers do not
//! expose their state through tch. Same update as `torch.optim.Adam` (no weight decay).

use crate::error::Result;
use std::collections::BTreeMap;
use std::path::Path;
use tch::{nn::VarStore, Tensor};

pub struct Adam {
    /// (name, parameter), sorted by name so the order is stable.
    params: Vec<(String, Tensor)>,
    m: Vec<Tensor>,
    v: Vec<Tensor>,
    pub step: i64,
    pub lr: f64,
    pub beta1: f64,
    pub beta2: f64,
    pub eps: f64,
    /// Global L2 norm limit on the gradients; `None` for no clipping.
    pub clip: Option<f64>,
    /// The component these parameters make up, for non-finite errors (`world_model`, `actor`, ...).
    pub name: String,
}

impl Adam {
    /// Over every trainable variable of `vs`.
    pub fn new(vs: &VarStore, lr: f64, eps: f64, clip: Option<f64>) -> Adam {
        let params: Vec<(String, Tensor)> = vs
            .variables()
            .into_iter()
            .filter(|(_, t)| t.requires_grad())
            .collect::<BTreeMap<_, _>>()
            .into_iter()
            .collect();
        let zeros = || params.iter().map(|(_, p)| p.zeros_like()).collect();
        Adam {
            m: zeros(),
            v: zeros(),
            params,
            step: 0,
            lr,
            beta1: 0.9,
            beta2: 0.999,
            eps,
            clip,
            name: "parameters".into(),
        }
    }

    /// Names the component (in non-finite errors).
    pub fn named(mut self, name: &str) -> Adam {
        self.name = name.to_string();
        self
    }

    pub fn zero_grad(&mut self) {
        for (_, p) in &mut self.params {
            p.zero_grad();
        }
    }

    /// The global L2 norm of the current gradients (0 for parameters without one).
    pub fn grad_norm(&self) -> f64 {
        let _guard = tch::no_grad_guard();
        let sq: Vec<Tensor> = self
            .params
            .iter()
            .map(|(_, p)| p.grad())
            .filter(|g| g.defined())
            .map(|g| g.square().sum(tch::Kind::Float))
            .collect();
        if sq.is_empty() {
            return 0.0;
        }
        Tensor::stack(&sq, 0)
            .sum(tch::Kind::Float)
            .sqrt()
            .double_value(&[])
    }

    /// Backward pass of `loss`, clipping, and one Adam step. Returns the pre-clip grad norm.
    /// A non-finite loss or gradient is an error and no step is taken.
    pub fn backward_step(&mut self, loss: &Tensor) -> Result<f64> {
        crate::guard::check_loss(&self.name, loss)?;
        self.zero_grad();
        loss.backward();
        crate::part_clock::lap("backward");
        self.step_with_grads()
    }

    /// One Adam step on the gradients already accumulated; none when a gradient is NaN or
    /// infinite (the error names the parameter's component).
    pub fn step_with_grads(&mut self) -> Result<f64> {
        let norm = self.grad_norm();
        if !norm.is_finite() {
            return Err(self.nonfinite_gradient());
        }
        let _guard = tch::no_grad_guard();
        let scale = match self.clip {
            Some(c) if norm > c => c / (norm + 1e-6),
            _ => 1.0,
        };
        self.step += 1;
        let bc1 = 1.0 - self.beta1.powi(self.step as i32);
        let bc2 = 1.0 - self.beta2.powi(self.step as i32);
        for (i, (_, p)) in self.params.iter_mut().enumerate() {
            let mut g = p.grad();
            if !g.defined() {
                continue;
            }
            if scale != 1.0 {
                g *= scale;
            }
            let _ = self.m[i].lerp_(&g, 1.0 - self.beta1);
            let _ = self.v[i]
                .g_mul_scalar_(self.beta2)
                .addcmul_(&(&g * (1.0 - self.beta2)), &g);
            let denom = (self.v[i].sqrt() / bc2.sqrt()) + self.eps;
            let _ = p.addcdiv_(&self.m[i], &(denom * (-bc1 / self.lr)));
        }
        crate::part_clock::lap("optimiser");
        Ok(norm)
    }

    /// The error for a non-finite gradient norm: the first parameter with a bad gradient.
    pub fn nonfinite_gradient(&self) -> crate::error::AgentError {
        let _guard = tch::no_grad_guard();
        let bad = self.params.iter().find(|(_, p)| {
            let g = p.grad();
            g.defined() && !bool::try_from(g.isfinite().all()).unwrap_or(false)
        });
        let param = bad.map_or("?", |(n, _)| n.as_str());
        crate::error::AgentError::NonFinite {
            component: crate::guard::component_of(&self.name, param),
            what: format!("gradient (parameter `{param}`)"),
        }
    }

    /// Moments and step count, as named tensors for a safetensors file.
    pub fn state_tensors(&self) -> Vec<(String, Tensor)> {
        let mut out = vec![("step".to_string(), Tensor::from_slice(&[self.step]))];
        for (i, (name, _)) in self.params.iter().enumerate() {
            out.push((format!("m.{name}"), self.m[i].shallow_clone()));
            out.push((format!("v.{name}"), self.v[i].shallow_clone()));
        }
        out
    }

    pub fn save(&self, path: &Path) -> Result<()> {
        Ok(Tensor::write_safetensors(&self.state_tensors(), path)?)
    }

    pub fn load(&mut self, path: &Path) -> Result<()> {
        let _guard = tch::no_grad_guard();
        let saved: BTreeMap<String, Tensor> = Tensor::read_safetensors(path)?.into_iter().collect();
        let missing = |k: &str| crate::error::AgentError::Checkpoint {
            path: path.into(),
            reason: format!("optimiser state has no `{k}`"),
        };
        self.step = saved
            .get("step")
            .ok_or_else(|| missing("step"))?
            .int64_value(&[0]);
        for (i, (name, _)) in self.params.iter().enumerate() {
            for (prefix, dst) in [("m", &mut self.m[i]), ("v", &mut self.v[i])] {
                let key = format!("{prefix}.{name}");
                dst.copy_(saved.get(&key).ok_or_else(|| missing(&key))?);
            }
        }
        Ok(())
    }
}
