"""Observation and action spaces, and the checks on constructor arguments, shared by the single
env and the vector env."""

from typing import Any

import numpy as np
from gymnasium import spaces

from lvmdrive._core import DEFAULT_ACTION_REPEAT, IMAGE_SHAPE, STATE_NAMES

OBS_MODES = ("image", "state", "both")
ACTION_UNITS = ("physical", "normalised")
RENDER_MODES = ["rgb_array"]
MAX_SEED = 2**63


def observation_space(obs_mode: str) -> spaces.Space:
    """``image``: Box(0, 255, (64, 64, 3), uint8); ``state``: Box(-inf, inf, (8,), float32)
    named by ``STATE_NAMES``; ``both``: a Dict of the two."""
    image = spaces.Box(0, 255, shape=IMAGE_SHAPE, dtype=np.uint8)
    state = spaces.Box(-np.inf, np.inf, shape=(len(STATE_NAMES),), dtype=np.float32)
    if obs_mode == "image":
        return image
    if obs_mode == "state":
        return state
    if obs_mode == "both":
        return spaces.Dict({"image": image, "state": state})
    raise ValueError(f"obs_mode must be one of {OBS_MODES}, not {obs_mode!r}")


def action_space(scenario: dict[str, Any], actions: str) -> spaces.Box:
    """``physical``: [accel m/s², steer rad] within the scenario's bounds; ``normalised``:
    [-1, 1]² mapped as the harness maps its agents' actions (0 is no throttle, no brake, no
    steering; each half of [-1, 1] spans its own side of the bounds)."""
    if actions == "physical":
        low = np.asarray(scenario["action_low"], dtype=np.float32)
        high = np.asarray(scenario["action_high"], dtype=np.float32)
        return spaces.Box(low, high, dtype=np.float32)
    if actions in ("normalised", "normalized"):
        return spaces.Box(-1.0, 1.0, shape=(2,), dtype=np.float32)
    raise ValueError(f"actions must be one of {ACTION_UNITS}, not {actions!r}")


class BoundedBox(spaces.Box):
    """A float ``Box`` bounded on both sides of every entry whose ``sample()`` draws the very
    numbers ``Box.sample`` draws from the same generator, in one call: ``Box.sample`` builds
    four masks and fills each kind of interval in turn, most of a user's per-step Python cost
    when actions come from ``envs.action_space.sample()``."""

    def __init__(self, box: spaces.Box):
        if box.dtype.kind != "f" or not box.is_bounded("both"):
            raise ValueError(f"BoundedBox needs a float Box bounded on both sides, not {box}")
        super().__init__(box.low, box.high, box.shape, box.dtype)

    def sample(self, mask: None = None, probability: None = None) -> np.ndarray:
        if mask is not None or probability is not None:
            return super().sample(mask=mask, probability=probability)
        return self.np_random.uniform(self.low, self.high, self.shape).astype(self.dtype)


def check_render(render_mode: str | None, render_scale: int) -> None:
    if render_mode is not None and render_mode not in RENDER_MODES:
        raise ValueError(f"render_mode must be None or one of {RENDER_MODES}, not {render_mode!r}")
    if not isinstance(render_scale, int) or not 1 <= render_scale <= 16:
        raise ValueError(f"render_scale must be an int from 1 to 16, not {render_scale!r}")


def check_action_repeat(action_repeat: Any) -> int:
    """``None`` is the harness's default (``DEFAULT_ACTION_REPEAT``); else an int from 1 to
    2**32 - 1."""
    if action_repeat is None:
        return DEFAULT_ACTION_REPEAT
    if isinstance(action_repeat, bool) or not isinstance(action_repeat, int | np.integer):
        raise TypeError(f"action_repeat must be an int, not {type(action_repeat).__name__}")
    if not 1 <= int(action_repeat) < 2**32:
        raise ValueError(f"action_repeat must be from 1 to 2**32 - 1, not {action_repeat}")
    return int(action_repeat)


def render_fps(scenario: dict[str, Any], action_repeat: int) -> int:
    """Frames per second of simulated time: one per ``step()``, a decision of
    ``action_repeat`` env steps of ``dt_s`` each."""
    return max(1, round(1.0 / (scenario["dt_s"] * action_repeat)))


def check_seed(seed: Any) -> int:
    """A seed is an int in [0, 2^63) (the simulator's seeds are u64; info reports int64)."""
    if isinstance(seed, bool) or not isinstance(seed, int | np.integer):
        raise TypeError(f"seed must be an int, not {type(seed).__name__}")
    seed = int(seed)
    if not 0 <= seed < MAX_SEED:
        raise ValueError(f"seed must be in [0, 2**63), not {seed}")
    return seed


def check_options(options: dict[str, Any] | None) -> None:
    if options:
        raise ValueError(f"reset() takes no options, got {sorted(options)}")
