//! Builds the agent a resolved config names. The only module that knows every algorithm.

use crate::agent::Agent;
use crate::config::{AgentConfig, AlgoConfig};
use crate::error::{AgentError, Result};
use crate::slac::SlacAgent;
use crate::spec::{ActionSpec, ObsSpec};
use crate::world_model_agent::{WorldModelAgent, WorldModelConfig};

/// Builds the agent `cfg` describes, after validating it.
pub fn build(cfg: &AgentConfig, obs: &ObsSpec, action: &ActionSpec) -> Result<Box<dyn Agent>> {
    cfg.validate()?;
    if cfg.threads > 0 {
        tch::set_num_threads(cfg.threads);
    }
    Ok(match &cfg.algorithm {
        AlgoConfig::Lvm { model, lvm: imag }
        | AlgoConfig::Dreamer {
            model,
            dreamer: imag,
        } => {
            let own = WorldModelConfig {
                model: model.clone(),
                imagination: imag.clone(),
            };
            Box::new(WorldModelAgent::new(&own, cfg, obs, action)?)
        }
        AlgoConfig::Slac { slac } => Box::new(SlacAgent::new(slac, cfg, obs, action)?),
    })
}

/// The concrete LVM or Dreamer agent (tests and benchmarks reach into its parts).
pub fn world_model_agent(
    cfg: &AgentConfig,
    obs: &ObsSpec,
    action: &ActionSpec,
) -> Result<WorldModelAgent> {
    let (model, imag) = cfg
        .algorithm
        .world_model()
        .ok_or_else(|| AgentError::Config(format!("{} has no RSSM world model", cfg.algo())))?;
    let own = WorldModelConfig {
        model: model.clone(),
        imagination: imag.clone(),
    };
    WorldModelAgent::new(&own, cfg, obs, action)
}

/// The concrete SLAC agent.
pub fn slac_agent(cfg: &AgentConfig, obs: &ObsSpec, action: &ActionSpec) -> Result<SlacAgent> {
    match &cfg.algorithm {
        AlgoConfig::Slac { slac } => SlacAgent::new(slac, cfg, obs, action),
        other => Err(AgentError::Config(format!("{} is not SLAC", other.algo()))),
    }
}
