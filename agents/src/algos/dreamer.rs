//! Dreamer v1 (Hafner et al. 2020): the imagination learner with one rollout per start state
//! and one critic.

use crate::actor::{ActorConfig, ActorKind};
use crate::imagination::ImaginationConfig;
use crate::nets::Activation;
use crate::rssm::RssmConfig;
use crate::world_model_agent::ImaginationAlgorithm;
use serde::{Deserialize, Serialize};

/// Dreamer's sections: the RSSM (`model`) and the imagination learner's Dreamer configuration.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Dreamer {
    pub model: RssmConfig,
    pub dreamer: ImaginationConfig,
}

impl ImaginationAlgorithm for Dreamer {
    const SECTION: &'static str = "dreamer";

    fn paper_sections() -> Dreamer {
        Dreamer {
            model: model(),
            dreamer: imagination(),
        }
    }

    fn parts(&self) -> (&RssmConfig, &ImaginationConfig) {
        (&self.model, &self.dreamer)
    }

    fn parts_mut(&mut self) -> (&mut RssmConfig, &mut ImaginationConfig) {
        (&mut self.model, &mut self.dreamer)
    }
}

/// danijar/dreamer defaults: deter 200, stoch 30, hidden 200, depth 32, ELU 400 heads,
/// free nats 3, model lr 6e-4, clip 100, pcont off (scale 10 when on); Adam ε 1e-4 is
/// this project's (v1's Keras default is 1e-7).
pub fn model() -> RssmConfig {
    RssmConfig {
        deter: 200,
        stoch: 30,
        hidden: 200,
        depth: 32,
        dense_units: 400,
        dense_act: Activation::Elu,
        reward_layers: 2,
        use_cont: false,
        cont_layers: 3,
        cont_scale: 10.0,
        min_std: 0.1,
        image_std: 1.0,
        free_nats: 3.0,
        kl_scale: 1.0,
        lr: 6e-4,
        adam_eps: 1e-4,
        grad_clip: 100.0,
    }
}

/// danijar/dreamer defaults: K = 1, one value net (3 × 400 ELU), tanh-normal actor
/// (4 × 400 ELU, init_std 5, mean_scale 5, min_std 1e-4), H 15, γ 0.99, λ 0.95,
/// lr 8e-5 both, clip 100, exploration N(0, 0.3). Adam ε 1e-4 is this project's value for
/// every world-model optimiser, not v1's: danijar/dreamer's `tools.Adam` builds
/// `tf.optimizers.Adam(lr)`, Keras's default ε = 1e-7 (DreamerV2 uses 1e-5).
pub fn imagination() -> ImaginationConfig {
    ImaginationConfig {
        traj_num: 1,
        horizon: 15,
        gamma: 0.99,
        lambda: 0.95,
        n_critics: 1,
        actor: ActorConfig {
            kind: ActorKind::TanhNormal,
            units: 400,
            layers: 4,
            act: Activation::Elu,
            init_std: 5.0,
            mean_scale: 5.0,
            min_std: 1e-4,
            preact_penalty: 0.0,
            stop_gradient_input: true,
        },
        critic_units: 400,
        critic_layers: 3,
        critic_act: Activation::Elu,
        actor_lr: 8e-5,
        critic_lr: 8e-5,
        adam_eps: 1e-4,
        grad_clip: 100.0,
        expl_noise: 0.3,
        max_rollouts: 2500,
    }
}
