//! Numerical guards: every loss is checked before its backward pass and every gradient before
//! its optimiser step, so a NaN or ±inf is reported at the update where it appears, naming the
//! component (`world_model`, `actor`, `critic1`, ...), and never reaches the weights. Plus the
//! test-only hook that injects a NaN into a chosen component's loss.

use crate::error::{AgentError, Result};
use tch::Tensor;

/// Fails when the scalar `loss` is NaN or infinite.
pub fn check_loss(component: &str, loss: &Tensor) -> Result<()> {
    let v = loss.double_value(&[]);
    if v.is_finite() {
        Ok(())
    } else {
        Err(AgentError::NonFinite {
            component: component.to_string(),
            what: format!("loss ({v})"),
        })
    }
}

/// The component a parameter belongs to: `critic{i}` / `q{i}` groups are `critic{i+1}`
/// (the `train.csv` numbering: `loss_critic1`), everything else the optimiser's own name.
pub fn component_of(optimiser: &str, param: &str) -> String {
    let head = param.split('.').next().unwrap_or(param);
    let index = head
        .strip_prefix("critic")
        .or_else(|| head.strip_prefix('q'))
        .and_then(|d| d.parse::<usize>().ok());
    match index {
        Some(i) => format!("critic{}", i + 1),
        None => optimiser.to_string(),
    }
}

/// A pending NaN injection: the loss of `component` in the update `after` updates from now.
#[derive(Clone, Debug, Default)]
pub struct Poison {
    pending: Option<(usize, String)>,
}

impl Poison {
    /// Arms the hook; `components` are the names this agent accepts.
    pub fn arm(&mut self, after: usize, component: &str, components: &[&str]) -> Result<()> {
        if !components.contains(&component) {
            return Err(AgentError::Config(format!(
                "cannot inject a NaN into `{component}`: this agent's components are {}",
                components.join(", ")
            )));
        }
        self.pending = Some((after, component.to_string()));
        Ok(())
    }

    /// `loss`, times NaN if this update's `component` is the armed one.
    pub fn apply(&self, component: &str, loss: Tensor) -> Tensor {
        match &self.pending {
            Some((0, c)) if c == component => loss * f64::NAN,
            _ => loss,
        }
    }

    /// Call once at the end (or abort) of every update.
    pub fn tick(&mut self) {
        self.pending = match self.pending.take() {
            Some((0, _)) | None => None,
            Some((n, c)) => Some((n - 1, c)),
        };
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn critic_groups_are_numbered_from_one() {
        assert_eq!(component_of("critics", "critic0.l0.weight"), "critic1");
        assert_eq!(component_of("critics", "q1.weight"), "critic2");
        assert_eq!(
            component_of("world_model", "encoder.conv0.weight"),
            "world_model"
        );
    }

    #[test]
    fn poison_hits_only_the_armed_update_and_component() {
        let mut p = Poison::default();
        assert!(p.arm(1, "nope", &["actor"]).is_err());
        p.arm(1, "actor", &["actor", "world_model"]).unwrap();
        let one = || Tensor::from(1.0f64);
        assert!(check_loss("actor", &p.apply("actor", one())).is_ok());
        p.tick();
        assert!(check_loss("world_model", &p.apply("world_model", one())).is_ok());
        let err = check_loss("actor", &p.apply("actor", one())).unwrap_err();
        assert!(err.to_string().contains("actor"), "{err}");
        p.tick();
        assert!(check_loss("actor", &p.apply("actor", one())).is_ok());
    }
}
