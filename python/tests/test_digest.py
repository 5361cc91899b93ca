"""Python observations are the bytes `bench sim` sees: the same SHA-256 over every camera
image and reward (`obs_digest`, src/sim_cmd.rs) for the same scenario, seed and policy."""

import hashlib
import json
import struct
import subprocess

import pytest

import lvmdrive
from conftest import bench_path


def python_digest(scenario: str, seed: int, steps: int, policy: str) -> tuple[str, int]:
    """`bench sim --steps`'s loop: reset(seed), then reset() (seed + 1, + 2, ...) after each
    episode while steps remain; hash each image and its reward (0 for a reset) as f64 LE.
    `bench sim` draws every 0.05 s step: action repeat 1."""
    env = lvmdrive.DrivingEnv(scenario, action_repeat=1)
    actor = lvmdrive.ScriptedPolicy(policy, scenario, seed=seed)
    h = hashlib.sha256()

    def add(image, reward):
        h.update(image.tobytes())
        h.update(struct.pack("<d", reward))

    obs, info = env.reset(seed=seed)
    add(obs, 0.0)
    done, episodes = 0, 0
    while True:
        obs, reward, terminated, truncated, info = env.step(actor.act(info))
        done += 1
        add(obs, reward)
        if terminated or truncated:
            episodes += 1
            if done >= steps:
                break
            obs, info = env.reset()
            add(obs, 0.0)
        elif done >= steps:
            break
    env.close()
    return h.hexdigest(), episodes


def bench_digest(scenario: str, seed: int, steps: int, policy: str) -> dict:
    out = subprocess.run(
        [bench_path(), "sim", "--scenario", scenario, "--seed", str(seed), "--steps", str(steps),
         "--policy", policy, "--json"],
        check=True, capture_output=True, text=True,
    )
    return json.loads(out.stdout.strip().splitlines()[-1])


@pytest.mark.parametrize(
    "scenario,policy,seed,steps",
    [
        # Lane-follow completes the 1000-step episode, then starts the next one (seed 4).
        ("ring", "lane-follow", 3, 1100),
        # The random policy leaves the road or stalls: several terminations and resets.
        ("ring", "random", 9, 400),
        ("s-bends", "lane-follow", 1, 150),
    ],
)
def test_python_observations_match_bench_sim_digest(scenario, policy, seed, steps):
    ours, episodes = python_digest(scenario, seed, steps, policy)
    rust = bench_digest(scenario, seed, steps, policy)
    assert rust["steps"] == steps
    assert rust["episodes"] == episodes
    assert ours == rust["obs_digest"]
