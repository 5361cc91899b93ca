//! A throwaway algorithm that exists only in this crate's unit tests: it is added the way a
//! new algorithm is, one file and one registry line, so that the tests in `config.rs` fail
//! if the crate needs more than that (a hand-written list or match of the algorithms). Its
//! policy is a learned constant action, trained towards zero from replayed batches.

use crate::agent::{Agent, Metrics};
use crate::algorithm::Algorithm;
use crate::checkpoint::SavedConfig;
use crate::error::Result;
use crate::optim::Adam;
use crate::rng::TorchRng;
use crate::shared::{Shared, TrainConfig};
use crate::shell::{ActInput, AgentShell, Ctx, Init, Learner, Steps};
use crate::spec::{ActionSpec, ObsSpec};
use serde::{Deserialize, Serialize};
use tch::{nn, Tensor};

/// The toy's sections: one table, `[toy]`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Toy {
    pub toy: ToyConfig,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ToyConfig {
    pub lr: f64,
}

impl Algorithm for Toy {
    fn paper() -> Toy {
        Toy {
            toy: ToyConfig { lr: 0.1 },
        }
    }

    fn paper_schedule(&self) -> TrainConfig {
        TrainConfig {
            batch: 2,
            seq_len: 2,
            replay_capacity: 1000,
            prefill_steps: 10,
            pretrain_updates: 0,
            train_every: 1,
            updates_per_train: 1,
        }
    }

    fn shrink_cpu(&mut self, _train: &mut TrainConfig) {}

    fn shrink_smoke(&mut self, _train: &mut TrainConfig) {}

    fn ranges(&self) -> Vec<crate::ranges::Section> {
        const RANGES: &[crate::ranges::Setting] = &[crate::ranges::above("lr", 0.0)];
        vec![("toy", RANGES)]
    }

    fn validate(&self, _train: &TrainConfig) -> Result<()> {
        Ok(())
    }

    fn build(
        &self,
        shared: &Shared,
        record: Box<dyn SavedConfig>,
        obs: &ObsSpec,
        action: &ActionSpec,
    ) -> Result<Box<dyn Agent>> {
        let agent: AgentShell<ToyLearner> = AgentShell::new(&self.toy, shared, record, obs, action)?;
        Ok(Box::new(agent))
    }
}

pub struct ToyLearner {
    vs: nn::VarStore,
    action: Tensor,
    opt: Adam,
    batch: (usize, usize),
}

impl Learner for ToyLearner {
    type Config = ToyConfig;
    const INIT_SALT: u64 = 0x70e;

    fn new(cfg: &ToyConfig, init: Init) -> Result<Self> {
        let vs = nn::VarStore::new(init.inputs.device);
        let a = init.inputs.action_dim();
        let action = init
            .rng
            .with_seeded(|| vs.root().randn("action", &[1, a], 0.0, 1.0));
        let opt = Adam::new(&vs, cfg.lr, 1e-8, None).named("toy");
        let batch = (init.shared.train.batch, init.shared.train.seq_len);
        Ok(ToyLearner {
            vs,
            action,
            opt,
            batch,
        })
    }

    fn components(&self) -> Vec<&'static str> {
        vec!["toy"]
    }

    fn stores(&mut self) -> Vec<(&'static str, &mut nn::VarStore)> {
        vec![("toy", &mut self.vs)]
    }

    fn optimisers(&mut self) -> Vec<(&'static str, &mut Adam)> {
        vec![("toy", &mut self.opt)]
    }

    fn act(&mut self, obs: ActInput, _rng: &mut TorchRng) -> Result<Tensor> {
        Ok(self.action.tanh().expand([obs.rows(), -1], false))
    }

    fn reset_acting(&mut self) {}

    fn acting_state(&self) -> Vec<Tensor> {
        Vec::new()
    }

    fn set_acting_state(&mut self, _parts: Vec<Tensor>) -> Result<()> {
        Ok(())
    }

    fn update(&mut self, ctx: &mut Ctx) -> Result<Metrics> {
        self.model_update(ctx)
    }

    fn model_update(&mut self, ctx: &mut Ctx) -> Result<Metrics> {
        let batch = ctx.stream_batch(self.batch.0, self.batch.1)?;
        let target = batch.actions.mean(None);
        let loss = ctx
            .poison
            .apply("toy", (self.action.tanh() - target).square().sum(None));
        self.opt.backward_step(&loss)?;
        Ok(Metrics {
            updates: 1,
            loss_actor: Some(loss.double_value(&[])),
            ..Default::default()
        })
    }

    fn reconstruct(&self, _steps: &Steps) -> Option<(Tensor, Tensor)> {
        None
    }
}
