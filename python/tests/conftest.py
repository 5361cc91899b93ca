"""Shared fixtures: the repository, the `bench` binary, and short scenario files."""

import os
import re
from pathlib import Path

# One rasteriser thread per camera, as `bench` jobs render (Mesa reads this when the first
# device is made, so before any test module creates an env): otherwise lavapipe's own worker
# threads compete for the cores that the timing tests measure.
os.environ.setdefault("LP_NUM_THREADS", "1")

import pytest

REPO = Path(__file__).resolve().parents[2]
SCENARIOS = REPO / "scenarios"


def bench_path() -> Path:
    """`bench`, built by `scripts/setup` (or `cargo build --release`); LVMDRIVE_BENCH overrides."""
    path = Path(os.environ.get("LVMDRIVE_BENCH", REPO / "target" / "release" / "bench"))
    if not path.is_file():
        pytest.fail(f"{path} not found: run scripts/setup (or cargo build --release) first")
    return path


def scenario_text(name: str = "ring") -> str:
    return (SCENARIOS / f"{name}.toml").read_text()


def with_max_steps(text: str, max_steps: int) -> str:
    """The scenario with episodes truncated after `max_steps` steps."""
    out, n = re.subn(r"(?m)^max_steps\s*=\s*\d+", f"max_steps = {max_steps}", text)
    assert n == 1, "the scenario has one max_steps line"
    return out


@pytest.fixture
def short_ring(tmp_path: Path) -> str:
    """The ring with 25-step episodes, so that a few dozen steps see truncations."""
    path = tmp_path / "short-ring.toml"
    path.write_text(with_max_steps(scenario_text("ring"), 25))
    return str(path)
