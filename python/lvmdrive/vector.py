"""The Gymnasium vector env on the Rust ``sim::VecEnv``."""

from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from lvmdrive import spaces as sp
from lvmdrive._core import CoreVecEnv, scenario_info


_CORE_AUTORESET = {AutoresetMode.NEXT_STEP: "next_step", AutoresetMode.SAME_STEP: "same_step"}


def _autoreset_mode(mode: str | AutoresetMode) -> AutoresetMode:
    """``autoreset_mode`` as Gymnasium's enum, from the enum or its value (``"SameStep"``)."""
    try:
        parsed = AutoresetMode(mode)
    except ValueError:
        parsed = None
    if parsed not in _CORE_AUTORESET:
        names = " or ".join(f"AutoresetMode.{m.name} ({m.value!r})" for m in _CORE_AUTORESET)
        raise ValueError(f"autoreset_mode must be {names}, not {mode!r}")
    return parsed


class DrivingVectorEnv(VectorEnv):
    """``num_envs`` cars of one scenario stepped together in Rust, every camera rendered in one
    submission and read back once.

    Arguments as :class:`lvmdrive.DrivingEnv` (``action_repeat`` included: each ``step()`` is
    one decision per env, each env stopping early where its episode ends), and
    ``autoreset_mode``, one of Gymnasium's modes (``metadata["autoreset_mode"]`` says which):

    - ``AutoresetMode.NEXT_STEP`` (the default, the Rust VecEnv's own): the step that ends an
      episode returns its last observation; the next ``step`` of that env ignores its action
      and returns the first observation of a new episode with reward 0.
    - ``AutoresetMode.SAME_STEP``: the step that ends an episode returns its reward,
      ``terminated`` and ``truncated`` with the next episode's first observation and reset
      ``info``; the last observation is in ``info["final_obs"]`` (an object array, None for
      the envs that did not end) and the last info in ``info["final_info"]``, with masks
      ``_final_obs`` and ``_final_info``. Both keys appear only on steps where an episode
      ended. This is the mode Stable-Baselines3's ``VecEnv`` wants.

    ``reset(seed=s)`` seeds env ``i`` with ``s + i`` and its k-th later episode
    with ``s + i + k·num_envs``; a list of seeds must be ``[s, s + 1, ...]``. ``reset()``
    without a seed draws a new base seed from ``np_random``.

    ``info`` holds the single env's keys, each as an array over the envs with its ``_key``
    mask, as ``SyncVectorEnv`` builds it. ``render()`` returns a tuple of frames, one per env.
    """

    metadata = {
        "autoreset_mode": AutoresetMode.NEXT_STEP,
        "render_modes": sp.RENDER_MODES,
        "render_fps": 20,
    }

    def __init__(
        self,
        num_envs: int = 1,
        scenario: str = "ring",
        obs_mode: str = "image",
        actions: str = "physical",
        render_mode: str | None = None,
        render_scale: int = 4,
        action_repeat: int | None = None,
        autoreset_mode: str | AutoresetMode = AutoresetMode.NEXT_STEP,
    ):
        sp.check_render(render_mode, render_scale)
        autoreset_mode = _autoreset_mode(autoreset_mode)
        if isinstance(num_envs, bool) or not isinstance(num_envs, int) or num_envs < 1:
            raise ValueError(f"num_envs must be a positive int, not {num_envs!r}")
        self.scenario = scenario_info(scenario)
        self.num_envs = num_envs
        self.obs_mode = obs_mode
        self.action_repeat = sp.check_action_repeat(action_repeat)
        self.single_observation_space = sp.observation_space(obs_mode)
        self.single_action_space = sp.action_space(self.scenario, actions)
        self.observation_space = batch_space(self.single_observation_space, num_envs)
        self.action_space = sp.BoundedBox(batch_space(self.single_action_space, num_envs))
        self.render_mode = render_mode
        self.render_scale = render_scale
        self.metadata = {
            **self.metadata,
            "autoreset_mode": autoreset_mode,
            "render_fps": sp.render_fps(self.scenario, self.action_repeat),
        }
        self._core: CoreVecEnv | None = CoreVecEnv(
            scenario,
            num_envs,
            obs_mode=obs_mode,
            actions=actions,
            action_repeat=self.action_repeat,
            keep_frames=render_mode is not None,
            autoreset=_CORE_AUTORESET[autoreset_mode],
        )

    def reset(
        self,
        *,
        seed: int | list[int] | None = None,
        options: dict[str, Any] | None = None,
    ) -> tuple[Any, dict[str, Any]]:
        sp.check_options(options)
        if isinstance(seed, list | tuple):
            seeds = [sp.check_seed(s) for s in seed]
            if len(seeds) != self.num_envs or seeds != list(range(seeds[0], seeds[0] + self.num_envs)):
                raise ValueError(
                    "the Rust VecEnv seeds env i with base + i: pass one int, or "
                    f"[s, s + 1, ..., s + {self.num_envs - 1}], not {seed}"
                )
            seed = seeds[0]
        elif seed is not None:
            seed = sp.check_seed(seed)
        super().reset(seed=seed)
        base = seed if seed is not None else int(self.np_random.integers(sp.MAX_SEED - self.num_envs))
        return self._live().reset(base)

    def step(
        self, actions: Any
    ) -> tuple[Any, np.ndarray, np.ndarray, np.ndarray, dict[str, Any]]:
        return self._live().step(actions)

    def render(self) -> tuple[np.ndarray, ...] | None:
        if self.render_mode is None:
            gym.logger.warn("render() called without a render_mode: pass render_mode=\"rgb_array\"")
            return None
        return tuple(self._live().render(self.render_scale))

    def close_extras(self, **kwargs: Any) -> None:
        if self._core is not None:
            self._core.close()
            self._core = None

    def _live(self) -> CoreVecEnv:
        if self._core is None:
            raise RuntimeError("the vector environment is closed")
        return self._core
