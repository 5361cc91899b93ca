//! Adam with global gradient-norm clipping, written on tensors so that its state (moments and
//! step count) can be saved and restored with a checkpoint; libtorch's C++ optimisers do not
//! expose their state through tch. Same update as `torch.optim.Adam` with `fused=True` (no
//! weight decay): the step runs in `csrc/adam.cpp`, one libtorch call over every parameter.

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
    /// infinite (the error names the parameter's component). Returns the pre-clip norm.
    pub fn step_with_grads(&mut self) -> Result<f64> {
        self.step += 1;
        let step = Tensor::from(self.step as f32);
        let ps: Vec<&Tensor> = self.params.iter().map(|(_, p)| p).collect();
        let norm = ffi::adam_step(
            &ps,
            &self.m,
            &self.v,
            &step,
            [self.lr, self.beta1, self.beta2, self.eps],
            self.clip.unwrap_or(0.0),
        );
        if !norm.is_finite() {
            self.step -= 1;
            return Err(self.nonfinite_gradient());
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

#[allow(unsafe_code)]
mod ffi {
    use std::ffi::{c_char, c_void, CStr};
    use tch::Tensor;

    extern "C" {
        fn agents_adam_step(
            params: *const *const c_void,
            m: *const *const c_void,
            v: *const *const c_void,
            n: usize,
            step: *const c_void,
            lr: f64,
            beta1: f64,
            beta2: f64,
            eps: f64,
            clip: f64,
            norm: *mut f64,
            err: *mut c_char,
            len: usize,
        ) -> bool;
    }

    /// `csrc/adam.cpp`'s step; `hyper` = [lr, beta1, beta2, eps], `clip` <= 0 for none.
    /// Returns the pre-clip gradient norm (not finite: no step was taken).
    pub fn adam_step(
        params: &[&Tensor],
        m: &[Tensor],
        v: &[Tensor],
        step: &Tensor,
        hyper: [f64; 4],
        clip: f64,
    ) -> f64 {
        assert!(
            params.len() == m.len() && m.len() == v.len(),
            "one moment pair per parameter"
        );
        let handles = |ts: &mut dyn Iterator<Item = &Tensor>| -> Vec<*const c_void> {
            ts.map(|t| t.as_ptr().cast()).collect()
        };
        let (p, m, v) = (
            handles(&mut params.iter().copied()),
            handles(&mut m.iter()),
            handles(&mut v.iter()),
        );
        let [lr, beta1, beta2, eps] = hyper;
        let mut norm = f64::NAN;
        let mut err = [0 as c_char; 512];
        // SAFETY: every pointer is a live tch handle (`at::Tensor*`) borrowed for the call, the
        // three arrays have `p.len()` entries, `norm` is a valid f64; the shim catches every
        // C++ exception and writes at most `err.len()` bytes, NUL included.
        let ok = unsafe {
            agents_adam_step(
                p.as_ptr(),
                m.as_ptr(),
                v.as_ptr(),
                p.len(),
                step.as_ptr().cast(),
                lr,
                beta1,
                beta2,
                eps,
                clip,
                &mut norm,
                err.as_mut_ptr(),
                err.len(),
            )
        };
        if !ok {
            // SAFETY: on failure the shim wrote a NUL-terminated message into `err`.
            let why = unsafe { CStr::from_ptr(err.as_ptr()) };
            // Parameters, moments and step are made here with matching shapes and dtypes, so
            // this is a broken invariant (as a failing libtorch op is in tch's methods).
            panic!("Adam step failed: {}", why.to_string_lossy());
        }
        norm
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use tch::{Device, Kind};

    fn one_param(values: &[f32], clip: Option<f64>) -> (VarStore, Tensor, Adam) {
        let vs = VarStore::new(Device::Cpu);
        let p = vs.root().var_copy("p", &Tensor::from_slice(values));
        let opt = Adam::new(&vs, 0.1, 1e-8, clip);
        (vs, p, opt)
    }

    fn values(t: &Tensor) -> Vec<f32> {
        t.to_kind(Kind::Float).view([-1]).try_into().unwrap()
    }

    /// Two steps of a constant gradient 0.5 from p = 1, lr 0.1, by hand: the bias-corrected
    /// moments are 0.5 and 0.25 at both steps, so p moves by lr · 0.5 / 0.5 each time.
    #[test]
    fn two_adam_steps_by_hand() {
        let (_vs, p, mut opt) = one_param(&[1.0], None);
        for expected in [0.9f32, 0.8] {
            let norm = opt.backward_step(&(&p * 0.5).sum(Kind::Float)).unwrap();
            assert!((norm - 0.5).abs() < 1e-7);
            assert!((values(&p)[0] - expected).abs() < 1e-6, "{:?}", values(&p));
        }
        let state = opt.state_tensors();
        assert_eq!(state[0].1.int64_value(&[0]), 2);
        // m = 0.9 · 0.05 + 0.1 · 0.5; v = 0.999 · 0.00025 + 0.001 · 0.25.
        assert!((values(&state[1].1)[0] - 0.095).abs() < 1e-7);
        assert!((values(&state[2].1)[0] - 0.000_499_75).abs() < 1e-9);
    }

    /// The gradient [3, 4] (norm 5) clipped to norm 1 enters the moments as [0.6, 0.8]; the
    /// returned norm is the one before clipping.
    #[test]
    fn clipping_scales_the_gradient_to_the_limit() {
        let (_vs, p, mut opt) = one_param(&[0.0, 0.0], Some(1.0));
        let w = Tensor::from_slice(&[3.0f32, 4.0]);
        let norm = opt.backward_step(&(&p * &w).sum(Kind::Float)).unwrap();
        assert!((norm - 5.0).abs() < 1e-6);
        let m = values(&opt.state_tensors()[1].1);
        assert!(
            (m[0] - 0.06).abs() < 1e-6 && (m[1] - 0.08).abs() < 1e-6,
            "{m:?}"
        );
    }

    /// A NaN gradient takes no step: the parameter, the moments and the step count stay.
    #[test]
    fn a_nan_gradient_takes_no_step() {
        let (_vs, p, mut opt) = one_param(&[1.0], None);
        opt.backward_step(&(&p * 0.5).sum(Kind::Float)).unwrap();
        let before = values(&p);
        opt.zero_grad();
        (&p * f64::NAN).sum(Kind::Float).backward();
        assert!(opt.step_with_grads().is_err());
        assert_eq!(values(&p), before);
        assert_eq!(opt.state_tensors()[0].1.int64_value(&[0]), 1);
    }
}
