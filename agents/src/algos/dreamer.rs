//! Dreamer v1 (Hafner et al. 2020): the imagination learner with one rollout per start state
//! and one critic.

use crate::imagination::ImaginationConfig;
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
            model: RssmConfig::dreamer_v1(),
            dreamer: ImaginationConfig::dreamer_v1(),
        }
    }

    fn parts(&self) -> (&RssmConfig, &ImaginationConfig) {
        (&self.model, &self.dreamer)
    }

    fn parts_mut(&mut self) -> (&mut RssmConfig, &mut ImaginationConfig) {
        (&mut self.model, &mut self.dreamer)
    }
}
