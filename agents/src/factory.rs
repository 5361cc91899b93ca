//! Builds the agent a resolved config names, through the registry's dispatch
//! ([`crate::algos::AlgoConfig::sections`]): no algorithm is named here but by the helpers
//! that hand tests and benchmarks a concrete agent.

use crate::agent::Agent;
use crate::algos::slac::SlacAgent;
use crate::config::{AgentConfig, AlgoConfig};
use crate::error::{AgentError, Result};
use crate::spec::{ActionSpec, ObsSpec};
use crate::world_model_agent::{WorldModelAgent, WorldModelConfig};

/// Builds the agent `cfg` describes, after validating it.
pub fn build(cfg: &AgentConfig, obs: &ObsSpec, action: &ActionSpec) -> Result<Box<dyn Agent>> {
    cfg.validate()?;
    if cfg.threads > 0 {
        tch::set_num_threads(cfg.threads);
    }
    cfg.algorithm
        .sections()
        .build(&cfg.shared(), Box::new(cfg.clone()), obs, action)
}

/// The concrete LVM or Dreamer agent (tests and benchmarks reach into its parts).
pub fn world_model_agent(
    cfg: &AgentConfig,
    obs: &ObsSpec,
    action: &ActionSpec,
) -> Result<WorldModelAgent> {
    let parts = cfg
        .algorithm
        .world_model()
        .ok_or_else(|| AgentError::Config(format!("{} has no RSSM world model", cfg.algo())))?;
    let own = WorldModelConfig::of(parts);
    WorldModelAgent::new(&own, &cfg.shared(), Box::new(cfg.clone()), obs, action)
}

/// The concrete SLAC agent.
pub fn slac_agent(cfg: &AgentConfig, obs: &ObsSpec, action: &ActionSpec) -> Result<SlacAgent> {
    match &cfg.algorithm {
        AlgoConfig::Slac(s) => {
            SlacAgent::new(&s.slac, &cfg.shared(), Box::new(cfg.clone()), obs, action)
        }
        other => Err(AgentError::Config(format!("{} is not SLAC", other.algo()))),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::{apply_to_each, Algo, Preset};
    use crate::spec::{Action, Mode, Observation, Transition};

    /// `algos/toy.rs` is added as a new algorithm is, with one registry line and nothing
    /// else: it has a name, presets whose TOML reads back, `--set` keys of its own that reach
    /// no other algorithm, and an agent that trains, checkpoints and resumes. Any list or
    /// match of the algorithms written by hand elsewhere would miss it and fail to compile
    /// or fail here.
    #[test]
    fn an_algorithm_is_one_file_and_one_registry_line() {
        assert_eq!(Algo::ALL.last(), Some(&Algo::Toy));
        assert_eq!("toy".parse::<Algo>().unwrap(), Algo::Toy);
        assert_eq!(Algo::Toy.to_string(), "toy");
        let e = "dreamerv4".parse::<Algo>().unwrap_err().to_string();
        assert!(e.ends_with("lvm, dreamer, slac, dreamerv3, toy"), "{e}");

        let cfg = AgentConfig::preset(Algo::Toy, Preset::Smoke);
        let text = cfg.to_toml().unwrap();
        assert!(
            text.starts_with("algo = \"toy\"\n") && text.contains("[toy]\nlr = "),
            "{text}"
        );
        assert_eq!(AgentConfig::from_toml(&text).unwrap(), cfg);
        let lvm_text = AgentConfig::preset(Algo::Lvm, Preset::Smoke)
            .to_toml()
            .unwrap();
        let toy_in_lvm = format!("{lvm_text}\n[toy]\nlr = 0.5\n");
        assert!(AgentConfig::from_toml(&toy_in_lvm).is_err(), "{toy_in_lvm}");
        let e = cfg.clone().with_overrides(&["toy.lr=0"]).unwrap_err();
        assert!(e.to_string().contains("`toy.lr` must be > 0"), "{e}");

        let all = Algo::ALL
            .map(|a| AgentConfig::preset(a, Preset::Smoke))
            .to_vec();
        let out = apply_to_each(all.clone(), &["toy.lr=0.5", "seed=3"]).unwrap();
        for (before, after) in all.iter().zip(&out) {
            assert_eq!(after.seed, 3, "{}", after.algo());
            let changed = before.algorithm != after.algorithm;
            assert_eq!(changed, after.algo() == Algo::Toy, "{}", after.algo());
        }

        let (obs, action) = (ObsSpec::default(), ActionSpec::default());
        let mut agent = build(&cfg, &obs, &action).unwrap();
        let frame = |t: usize| Observation {
            image: vec![(t * 9 % 256) as u8; obs.image.len()],
            state: vec![],
            is_first: t == 0,
        };
        agent.observe(&Transition::first(frame(0), 2)).unwrap();
        for t in 1..12 {
            agent
                .observe(&Transition {
                    obs: frame(t),
                    action: Action(vec![0.5, -0.5]),
                    reward: 1.0,
                    terminated: false,
                    truncated: t == 11,
                })
                .unwrap();
        }
        let before = agent.act(&frame(0), Mode::Eval).unwrap();
        let m = agent.train(3).unwrap();
        assert_eq!(m.updates, 3);
        let trained = agent.act(&frame(0), Mode::Eval).unwrap();
        assert_ne!(before, trained, "training moved nothing");

        let dir = std::env::temp_dir().join(format!("agents-toy-{}", std::process::id()));
        agent.save(&dir).unwrap();
        let mut again = build(&cfg, &obs, &action).unwrap();
        again.load(&dir).unwrap();
        assert_eq!(again.act(&frame(0), Mode::Eval).unwrap(), trained);
        let other = cfg.clone().with_overrides(&["toy.lr=0.2"]).unwrap();
        assert!(build(&other, &obs, &action).unwrap().load(&dir).is_err());
        std::fs::remove_dir_all(&dir).ok();
    }
}
