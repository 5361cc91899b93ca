//! LVM (the paper): the imagination learner with K rollouts per start state and the min of
//! two critics as the target.

use super::dreamer;
use crate::actor::{ActorConfig, ActorKind};
use crate::imagination::ImaginationConfig;
use crate::rssm::RssmConfig;
use crate::world_model_agent::ImaginationAlgorithm;
use serde::{Deserialize, Serialize};

/// LVM's sections: the RSSM (`model`) and the imagination learner's LVM configuration.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Lvm {
    pub model: RssmConfig,
    pub lvm: ImaginationConfig,
}

impl ImaginationAlgorithm for Lvm {
    const SECTION: &'static str = "lvm";

    fn paper_sections() -> Lvm {
        Lvm {
            model: model(),
            lvm: imagination(),
        }
    }

    fn parts(&self) -> (&RssmConfig, &ImaginationConfig) {
        (&self.model, &self.lvm)
    }

    fn parts_mut(&mut self) -> (&mut RssmConfig, &mut ImaginationConfig) {
        (&mut self.model, &mut self.lvm)
    }
}

/// LVM's table: deter 256, stoch 60, model lr 1e-3; the rest is Dreamer v1's (the paper's
/// stand-in). The continuation head is set for both algorithms alike
/// (`ImaginationAlgorithm`'s `paper`).
pub fn model() -> RssmConfig {
    RssmConfig {
        deter: 256,
        stoch: 60,
        hidden: 256,
        lr: 1e-3,
        ..dreamer::model()
    }
}

/// LVM's table: actor and two critics MLPs 2 × 256, target min of the two λ-returns,
/// lr 1e-4 both, γ 0.99, deterministic actor with fixed exploration noise. The paper does
/// not give TrajNum, H, λ or σ: K = 4, H = 15, λ = 0.95, σ = 0.3 are our choices (Dreamer
/// v1's values where it has one).
pub fn imagination() -> ImaginationConfig {
    let d = dreamer::imagination();
    ImaginationConfig {
        traj_num: 4,
        n_critics: 2,
        actor: ActorConfig {
            kind: ActorKind::Deterministic,
            units: 256,
            layers: 2,
            ..d.actor
        },
        critic_units: 256,
        critic_layers: 2,
        actor_lr: 1e-4,
        critic_lr: 1e-4,
        ..d
    }
}
