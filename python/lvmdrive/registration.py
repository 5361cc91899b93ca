"""Every shipped scenario as a Gymnasium id ``lvmdrive/<scenario id>``, e.g. ``lvmdrive/ring-v1``."""

import warnings

import gymnasium as gym

from lvmdrive._core import ScenarioError, scenario_info, scenario_names

NAMESPACE = "lvmdrive"


def env_ids() -> list[str]:
    """The registered ids of this package, sorted."""
    prefix = NAMESPACE + "/"
    return sorted(i for i in gym.registry if i.startswith(prefix))


def register_scenarios() -> None:
    """Registers each scenario of ``scenario_names()`` (idempotent).

    The single env's entry point is :class:`lvmdrive.DrivingEnv`; ``gym.make_vec`` uses the
    Rust batch, :class:`lvmdrive.DrivingVectorEnv`. A shipped file that fails to load is
    skipped with a warning naming its error, so one broken file does not break the import.
    """
    for name in scenario_names():
        try:
            info = scenario_info(name)
        except ScenarioError as e:
            warnings.warn(f"lvmdrive: scenario {name!r} not registered: {e}", stacklevel=2)
            continue
        env_id = f"{NAMESPACE}/{info['id']}"
        if env_id in gym.registry:
            continue
        gym.register(
            id=env_id,
            entry_point="lvmdrive.env:DrivingEnv",
            vector_entry_point="lvmdrive.vector:DrivingVectorEnv",
            kwargs={"scenario": name},
            nondeterministic=False,
        )
