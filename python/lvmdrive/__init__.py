"""The LVM driving benchmark's simulator as Gymnasium environments.

Importing the package registers every shipped scenario under the ``lvmdrive`` namespace::

    import gymnasium as gym
    import lvmdrive

    env = gym.make("lvmdrive/ring-v1")                       # 64x64x3 uint8 camera
    env = gym.make("lvmdrive/ring-v1", obs_mode="state")     # the 8 ground-truth values
    env = gym.make("lvmdrive/ring-v1", scenario="my.toml")   # any scenario file
    envs = gym.make_vec("lvmdrive/ring-v1", num_envs=16)     # the Rust VecEnv (next-step reset)
    envs = gym.make_vec("lvmdrive/ring-v1", num_envs=16, autoreset_mode="SameStep")  # SB3's rule
    env = gym.make("lvmdrive/ring-v1", action_repeat=1)      # one 0.05 s sim step per step()

Each ``step()`` applies its action for ``action_repeat`` simulator steps (by default
``DEFAULT_ACTION_REPEAT``, that of ``bench run``'s default preset), so the same seed and
actions give the harness's rewards.

The simulator is Rust (``lvmdrive._core``, on the ``sim`` crate only: no libtorch); the GIL is
released while it steps, renders and resets.
"""

from lvmdrive._core import (
    DEFAULT_ACTION_REPEAT,
    IMAGE_SHAPE,
    STATE_NAMES,
    ScenarioError,
    ScriptedPolicy,
    scenario_info,
    scenario_names,
)
from lvmdrive.env import DrivingEnv
from lvmdrive.registration import NAMESPACE, env_ids, register_scenarios
from lvmdrive.vector import DrivingVectorEnv

__all__ = [
    "DEFAULT_ACTION_REPEAT",
    "IMAGE_SHAPE",
    "NAMESPACE",
    "STATE_NAMES",
    "DrivingEnv",
    "DrivingVectorEnv",
    "ScenarioError",
    "ScriptedPolicy",
    "env_ids",
    "register_scenarios",
    "scenario_info",
    "scenario_names",
]

register_scenarios()
