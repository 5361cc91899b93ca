"""The single Gymnasium env."""

from typing import Any

import gymnasium as gym
import numpy as np

from lvmdrive import spaces as sp
from lvmdrive._core import CoreEnv, scenario_info


class DrivingEnv(gym.Env):
    """One car of a scenario, lane keeping from its 64x64 front camera.

    Args:
        scenario: a registered name (``"ring"``), a versioned id (``"ring-v1"``) or a path to a
            scenario TOML file. A bad file raises :class:`lvmdrive.ScenarioError` with its path,
            line, field and reason.
        obs_mode: ``"image"`` (64x64x3 uint8, HWC), ``"state"`` (the simulator's 8 ground-truth
            values, float32, named by ``lvmdrive.STATE_NAMES``; no camera is rendered) or
            ``"both"`` (a Dict with keys ``image`` and ``state``).
        actions: ``"physical"`` ([accel m/s², steer rad] in the scenario's bounds; values
            outside are clipped by the simulator and flagged in ``info``) or ``"normalised"``
            ([-1, 1]², the harness's mapping).
        action_repeat: env steps each ``step()`` applies its action for, rewards summed, the
            observation and ``info`` those of the last step (fewer steps if the episode ends
            on the way). ``None``: ``lvmdrive.DEFAULT_ACTION_REPEAT`` (2), the action repeat
            of ``bench run``'s default preset, so the same seed and actions give the harness's
            rewards. 1 steps the simulator once per call (``bench sim``'s 0.05 s step).
        render_mode: ``None`` or ``"rgb_array"``: ``render()`` then returns the camera image
            scaled up ``render_scale`` times by repeating pixels (256x256x3 by default).
        episode_seed_stride: ``reset()`` without a seed starts the episode seeded
            ``seed + k * episode_seed_stride`` (k-th episode after ``reset(seed=seed)``). 1 is
            ``bench sim``'s sequence; N reproduces env ``i`` of a :class:`DrivingVectorEnv`
            of N (seeded ``base + i + k·N``).

    ``step`` returns new arrays every call. ``info`` holds ``reward_terms`` (the named terms:
    ``alive`` and the seven penalties, reward = alive - sum of penalties, floored by the
    scenario), ``lateral_error_m`` and the other diagnostics, ``step``, ``seed``, and ``ended``:
    ``None`` while the episode runs, else ``"off_road"``, ``"collision"``, ``"stalled"`` or
    ``"time_limit"`` (the only truncation).

    Raises: ``TypeError`` for an action that is not a float array, ``ValueError`` for a wrong
    shape or a NaN or infinite entry, ``gymnasium.error.ResetNeeded`` for a step after the
    episode ended (or before the first reset), ``RuntimeError`` after ``close()``.
    """

    metadata = {"render_modes": sp.RENDER_MODES, "render_fps": 20}

    def __init__(
        self,
        scenario: str = "ring",
        obs_mode: str = "image",
        actions: str = "physical",
        render_mode: str | None = None,
        render_scale: int = 4,
        episode_seed_stride: int = 1,
        action_repeat: int | None = None,
    ):
        sp.check_render(render_mode, render_scale)
        if not isinstance(episode_seed_stride, int) or episode_seed_stride < 1:
            raise ValueError(f"episode_seed_stride must be a positive int, not {episode_seed_stride!r}")
        self.scenario = scenario_info(scenario)
        self.observation_space = sp.observation_space(obs_mode)
        self.action_space = sp.action_space(self.scenario, actions)
        self.obs_mode = obs_mode
        self.action_repeat = sp.check_action_repeat(action_repeat)
        self.render_mode = render_mode
        self.render_scale = render_scale
        self.metadata = {**self.metadata, "render_fps": sp.render_fps(self.scenario, self.action_repeat)}
        self._stride = episode_seed_stride
        self._episode_seed: int | None = None
        self._core: CoreEnv | None = CoreEnv(
            scenario,
            obs_mode=obs_mode,
            actions=actions,
            action_repeat=self.action_repeat,
            camera=render_mode is not None,
        )

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[Any, dict[str, Any]]:
        sp.check_options(options)
        if seed is not None:
            seed = sp.check_seed(seed)
        super().reset(seed=seed)
        if seed is not None:
            self._episode_seed = seed
        elif self._episode_seed is None:
            # Never seeded: draw one from the generator Gymnasium seeded from entropy.
            self._episode_seed = int(self.np_random.integers(sp.MAX_SEED))
        else:
            self._episode_seed = (self._episode_seed + self._stride) % 2**64
        return self._live().reset(self._episode_seed)

    def step(self, action: Any) -> tuple[Any, float, bool, bool, dict[str, Any]]:
        return self._live().step(action)

    def render(self) -> np.ndarray | None:
        if self.render_mode is None:
            gym.logger.warn("render() called without a render_mode: pass render_mode=\"rgb_array\"")
            return None
        return self._live().render(self.render_scale)

    def close(self) -> None:
        if self._core is not None:
            self._core.close()
            self._core = None

    def _live(self) -> CoreEnv:
        if self._core is None:
            raise RuntimeError("the environment is closed")
        return self._core
