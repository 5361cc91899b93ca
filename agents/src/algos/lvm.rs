//! LVM (the paper): the imagination learner with K rollouts per start state and the min of
//! two critics as the target.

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
            model: RssmConfig::lvm_paper(),
            lvm: ImaginationConfig::lvm_paper(),
        }
    }

    fn parts(&self) -> (&RssmConfig, &ImaginationConfig) {
        (&self.model, &self.lvm)
    }

    fn parts_mut(&mut self) -> (&mut RssmConfig, &mut ImaginationConfig) {
        (&mut self.model, &mut self.lvm)
    }
}
