//! Which of an [`Obs`]'s parts the agent sees.

use crate::env::Obs;
use serde::{Deserialize, Serialize};

/// What an agent observes of each step.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum ObsMode {
    /// The 64×64 camera image alone (the paper's setting).
    #[default]
    Image,
    /// The state vector alone ([`crate::env::STATE_NAMES`]): no camera needs to be drawn.
    State,
    /// Both. Not a harness setting (its agents learn from one of the two, and the serde
    /// names of `run.obs` stay `image` and `state`), hence skipped by serde.
    #[serde(skip)]
    Both,
}

impl ObsMode {
    /// The Python binding's `obs_mode` argument.
    pub fn parse(s: &str) -> Result<ObsMode, String> {
        match s {
            "image" => Ok(ObsMode::Image),
            "state" => Ok(ObsMode::State),
            "both" => Ok(ObsMode::Both),
            other => Err(format!(
                "obs_mode must be \"image\", \"state\" or \"both\", not {other:?}"
            )),
        }
    }

    pub fn needs_image(self) -> bool {
        self != ObsMode::State
    }

    /// `obs` with the part this mode does not observe emptied.
    pub fn select(self, obs: Obs) -> Obs {
        match self {
            ObsMode::Image => Obs {
                state: Vec::new(),
                ..obs
            },
            ObsMode::State => Obs {
                image: Vec::new(),
                ..obs
            },
            ObsMode::Both => obs,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn each_mode_keeps_its_part_and_the_first_flag() {
        let obs = Obs {
            image: vec![1, 2, 3],
            state: vec![0.5],
            is_first: true,
        };
        let image = ObsMode::Image.select(obs.clone());
        assert_eq!((image.image.len(), image.state.len()), (3, 0));
        let state = ObsMode::State.select(obs.clone());
        assert_eq!(
            (state.image.len(), state.state, state.is_first),
            (0, vec![0.5], true)
        );
        assert_eq!(ObsMode::Both.select(obs.clone()), obs);
        assert!(!ObsMode::State.needs_image() && ObsMode::Both.needs_image());
    }

    #[test]
    fn serde_knows_image_and_state_only() {
        #[derive(Deserialize)]
        struct T {
            obs: ObsMode,
        }
        let t: T = toml::from_str("obs = \"state\"").unwrap();
        assert_eq!(t.obs, ObsMode::State);
        let err = toml::from_str::<T>("obs = \"both\"")
            .err()
            .unwrap()
            .to_string();
        assert!(err.contains("expected `image` or `state`"), "{err}");
        assert_eq!(ObsMode::parse("both"), Ok(ObsMode::Both));
        assert!(ObsMode::parse("pixels").unwrap_err().contains("\"pixels\""));
    }
}
