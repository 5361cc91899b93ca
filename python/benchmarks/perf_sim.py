"""Throughput of the Python binding beside `bench perf sim` (the Rust env), side by side.

    .venv/bin/python python/benchmarks/perf_sim.py [--steps 4000] [--rounds 3] [--json]

Each round runs `bench perf sim --json` and then the same loops from Python: one env with the
camera and a VecEnv of 16 with the camera, both driven by the lane-follow controller as
`bench perf sim` drives them (in Python its actions come from `lvmdrive.ScriptedPolicy`, so
the `info` round trip is part of the Python figure) and one simulator step per call
(`action_repeat=1`, as `bench perf sim` steps). Then a user's loop: `gym.make_vec` of 16 with
the camera, stepped with `envs.action_space.sample()` each call, in both auto-reset modes
(random actions end episodes often, so same-step's restarts within the step are part of
it). Each vector env steps a few batches before its clock starts. Rounds alternate so that both sides see the same load. Then the per-step overhead of the single env is split into its layers: the
controller's `act(info)`, the extension's `step` (action check, GIL release, arrays and the
info dict), the `DrivingEnv` method and the wrappers `gym.make` adds.
"""

import argparse
import json
import statistics
import subprocess
import time
from pathlib import Path

import gymnasium as gym
import numpy as np

import lvmdrive

REPO = Path(__file__).resolve().parents[2]
# Batches stepped before a vector env's clock starts: a new renderer's first draws compile
# lavapipe's shaders, which `bench perf sim` has done (for its single env) before it times
# its VecEnv.
WARM_UP_BATCHES = 4


def rust(bench: Path, scenario: str, steps: int, vec: int) -> dict:
    out = subprocess.run(
        [bench, "perf", "sim", "--scenario", scenario, "--steps", str(steps), "--vec", str(vec), "--json"],
        check=True, capture_output=True, text=True,
    )
    return json.loads(out.stdout.strip().splitlines()[-1])


def single(scenario: str, steps: int) -> float:
    env = lvmdrive.DrivingEnv(scenario, action_repeat=1)
    policy = lvmdrive.ScriptedPolicy("lane-follow", scenario)
    _, info = env.reset(seed=0)
    start = time.perf_counter()
    for k in range(steps):
        _, _, terminated, truncated, info = env.step(policy.act(info))
        if terminated or truncated:
            _, info = env.reset(seed=k + 1)
    rate = steps / (time.perf_counter() - start)
    env.close()
    return rate


def vector(scenario: str, steps: int, n: int) -> float:
    envs = lvmdrive.DrivingVectorEnv(n, scenario=scenario, action_repeat=1)
    policy = lvmdrive.ScriptedPolicy("lane-follow", scenario, num_envs=n)
    _, info = envs.reset(seed=0)
    for _ in range(WARM_UP_BATCHES):
        _, _, _, _, info = envs.step(policy.act(info))
    batches = -(-steps // n)
    start = time.perf_counter()
    for _ in range(batches):
        _, _, _, _, info = envs.step(policy.act(info))
    rate = batches * n / (time.perf_counter() - start)
    envs.close()
    return rate


def user_loop(scenario: str, steps: int, n: int, autoreset_mode: str) -> float:
    """Env-steps/s of `gym.make_vec` stepped with actions sampled in Python, as a user writes it."""
    envs = gym.make_vec(
        f"lvmdrive/{lvmdrive.scenario_info(scenario)['id']}", num_envs=n, scenario=scenario,
        action_repeat=1, autoreset_mode=autoreset_mode,
    )
    envs.action_space.seed(0)
    envs.reset(seed=0)
    for _ in range(WARM_UP_BATCHES):
        envs.step(envs.action_space.sample())
    batches = -(-steps // n)
    start = time.perf_counter()
    for _ in range(batches):
        envs.step(envs.action_space.sample())
    rate = batches * n / (time.perf_counter() - start)
    envs.close()
    return rate


def per_step_us(step, reset, steps: int) -> float:
    """Mean µs of `step()` over `steps` calls of a constant action, resets excluded."""
    reset()
    total, done = 0.0, 0
    while done < steps:
        t = time.perf_counter()
        ended = step()
        total += time.perf_counter() - t
        done += 1
        if ended:
            reset()
    return total / steps * 1e6


def layers(scenario: str, steps: int) -> dict:
    """µs per step of each layer, with the camera, for a constant action."""
    action = np.array([0.3, 0.0], dtype=np.float32)
    raw = lvmdrive.DrivingEnv(scenario, action_repeat=1)
    made = gym.make(f"lvmdrive/{raw.scenario['id']}", scenario=scenario, action_repeat=1)
    core = raw._core
    core_us = per_step_us(lambda: any(core.step(action)[2:4]), lambda: core.reset(0), steps)
    env_us = per_step_us(lambda: any(raw.step(action)[2:4]), lambda: raw.reset(seed=0), steps)
    made_us = per_step_us(lambda: any(made.step(action)[2:4]), lambda: made.reset(seed=0), steps)
    state = lvmdrive.DrivingEnv(scenario, obs_mode="state", action_repeat=1)._core
    state_us = per_step_us(lambda: any(state.step(action)[2:4]), lambda: state.reset(0), steps * 5)
    _, _, _, _, info = raw.step(action)
    policy = lvmdrive.ScriptedPolicy("lane-follow", scenario)
    t = time.perf_counter()
    for _ in range(steps):
        policy.act(info)
    act_us = (time.perf_counter() - t) / steps * 1e6
    raw.close()
    made.close()
    return {
        "core_step_us": core_us,
        "env_step_us": env_us,
        "gym_make_step_us": made_us,
        "state_core_step_us": state_us,
        "policy_act_us": act_us,
    }


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--scenario", default="ring")
    p.add_argument("--steps", type=int, default=4000)
    p.add_argument("--vec", type=int, default=16)
    p.add_argument("--rounds", type=int, default=3)
    p.add_argument("--bench", type=Path, default=REPO / "target" / "release" / "bench")
    p.add_argument("--json", action="store_true")
    args = p.parse_args()

    rows = []
    for _ in range(args.rounds):
        r = rust(args.bench, args.scenario, args.steps, args.vec)
        rows.append({
            "rust_1": r["env_steps_per_s_1"],
            "rust_vec": r["env_steps_per_s_vec16"],
            "rust_physics": r["physics_steps_per_s"],
            "python_1": single(args.scenario, args.steps),
            "python_vec": vector(args.scenario, args.steps, args.vec),
            "user_vec_next_step": user_loop(args.scenario, args.steps, args.vec, "NextStep"),
            "user_vec_same_step": user_loop(args.scenario, args.steps, args.vec, "SameStep"),
        })
    med = {k: statistics.median(row[k] for row in rows) for k in rows[0]}
    ratio_1 = [row["python_1"] / row["rust_1"] for row in rows]
    ratio_vec = [row["python_vec"] / row["rust_vec"] for row in rows]
    ratio_user = {
        mode: [row[f"user_vec_{mode}"] / row["rust_vec"] for row in rows]
        for mode in ("next_step", "same_step")
    }
    lay = layers(args.scenario, args.steps)
    summary = {
        "scenario": args.scenario,
        "rounds": rows,
        "median": med,
        "ratio_1": ratio_1,
        "ratio_vec": ratio_vec,
        "ratio_user_vec": ratio_user,
        "overhead_us_per_step": 1e6 / med["python_1"] - 1e6 / med["rust_1"],
        "layers": lay,
    }
    if args.json:
        print(json.dumps(summary))
        return
    print(f"scenario {args.scenario}, {args.steps} env steps per measurement, {args.rounds} rounds")
    print(f"{'env-steps/s (median)':<34} {'Rust':>10} {'Python':>10} {'Python/Rust per round':>24}")
    print(f"{'1 env, camera':<34} {med['rust_1']:>10.0f} {med['python_1']:>10.0f} "
          f"{' '.join(f'{x:.2f}' for x in ratio_1):>24}")
    print(f"{f'VecEnv of {args.vec}, camera':<34} {med['rust_vec']:>10.0f} {med['python_vec']:>10.0f} "
          f"{' '.join(f'{x:.2f}' for x in ratio_vec):>24}")
    for mode, ratios in ratio_user.items():
        label = f"user loop, {args.vec}, {mode.replace('_', '-')}"
        print(f"{label:<34} {'':>10} {med[f'user_vec_{mode}']:>10.0f} "
              f"{' '.join(f'{x:.2f}' for x in ratios):>24}")
    print("  (the user loop samples its actions with envs.action_space.sample(); Rust drives lane-follow)")
    print(f"overhead of the single env: {summary['overhead_us_per_step']:.1f} µs per step (medians)")
    print("per-step µs, constant action, camera on:")
    print(f"  extension step (core)            {lay['core_step_us']:8.1f}")
    print(f"  + DrivingEnv.step                {lay['env_step_us'] - lay['core_step_us']:8.1f}")
    print(f"  + gym.make wrappers              {lay['gym_make_step_us'] - lay['env_step_us']:8.1f}")
    print(f"  lane-follow act(info)            {lay['policy_act_us']:8.1f}")
    print(f"  extension step, state only       {lay['state_core_step_us']:8.1f}"
          f"   (Rust physics alone: {1e6 / med['rust_physics']:.1f})")


if __name__ == "__main__":
    main()
