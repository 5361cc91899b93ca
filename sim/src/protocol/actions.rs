//! Actions in the units a caller chose, mapped to the simulator's physical ones.

use crate::action_scale::ActionScale;
use crate::env::{Action, EnvSpec};

/// How actions are given: in the scenario's physical units, or normalised to [-1, 1].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ActionUnits {
    Physical,
    Normalised,
}

impl ActionUnits {
    /// The Python binding's `actions` argument.
    pub fn parse(s: &str) -> Result<ActionUnits, String> {
        match s {
            "physical" => Ok(ActionUnits::Physical),
            "normalised" | "normalized" => Ok(ActionUnits::Normalised),
            other => Err(format!(
                "actions must be \"physical\" or \"normalised\", not {other:?}"
            )),
        }
    }
}

/// Actions in the chosen units; normalised ones go through the scenario's [`ActionScale`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ActionMap {
    pub units: ActionUnits,
    scale: ActionScale,
}

impl ActionMap {
    pub fn new(units: ActionUnits, spec: &EnvSpec) -> ActionMap {
        ActionMap {
            units,
            scale: ActionScale::new(spec),
        }
    }

    /// `[accel, steer]` in this map's units -> physical. Normalised inputs are clipped to
    /// [-1, 1] first; physical ones are left for the simulator to clip (and flag in `Info`).
    pub fn to_physical(&self, a: [f64; 2]) -> Action {
        match self.units {
            ActionUnits::Physical => Action {
                accel: a[0],
                steer: a[1],
            },
            ActionUnits::Normalised => self.scale.to_physical(a),
        }
    }

    /// Physical -> this map's units.
    pub fn express(&self, a: &Action) -> [f64; 2] {
        match self.units {
            ActionUnits::Physical => [a.accel, a.steer],
            ActionUnits::Normalised => self.scale.to_normalised(a),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn normalised_actions_go_through_the_scale_physical_ones_pass_unclipped() {
        let spec = EnvSpec {
            image_shape: [64, 64, 3],
            state_dim: 8,
            action_low: [-4.0, -0.4],
            action_high: [2.0, 0.4],
        };
        let n = ActionMap::new(ActionUnits::Normalised, &spec);
        assert_eq!(
            n.to_physical([-0.25, 2.0]),
            Action {
                accel: -1.0,
                steer: 0.4
            }
        );
        assert_eq!(
            n.express(&Action {
                accel: 1.0,
                steer: -0.2
            }),
            [0.5, -0.5]
        );
        let p = ActionMap::new(ActionUnits::Physical, &spec);
        assert_eq!(
            p.to_physical([9.0, -1.0]),
            Action {
                accel: 9.0,
                steer: -1.0
            }
        );
        assert_eq!(
            p.express(&Action {
                accel: 1.0,
                steer: -0.2
            }),
            [1.0, -0.2]
        );
        assert_eq!(
            ActionUnits::parse("normalized"),
            Ok(ActionUnits::Normalised)
        );
        assert!(ActionUnits::parse("raw").is_err());
    }
}
