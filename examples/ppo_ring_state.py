"""Stable-Baselines3 PPO on the ring's state observation, through lvmdrive's vector env.

Not part of CI (SB3 needs the full torch). In a venv of its own, with the wheel that
scripts/setup builds:

    python3 -m venv /tmp/sb3
    /tmp/sb3/bin/pip install stable-baselines3==2.9.2 torch==2.13.0 target/wheels/lvmdrive-*.whl
    /tmp/sb3/bin/python examples/ppo_ring_state.py --steps 300000

It trains on the 8 ground-truth state values (no camera: the vector env then renders
nothing) with normalised actions, then drives the scenario's 20 evaluation episodes
deterministically and prints their mean return, mean absolute lateral error and how many ran
to the time limit, beside the lane-follow controller on the same seeds.
"""

import argparse
import time

import numpy as np
import torch
from gymnasium.vector import AutoresetMode
from stable_baselines3 import PPO
from stable_baselines3.common.vec_env import VecEnv, VecMonitor, VecNormalize

import lvmdrive


class SameStepVecEnv(VecEnv):
    """SB3's VecEnv interface on lvmdrive's vector env in Gymnasium's same-step auto-reset mode.

    That mode is SB3's own rule: the step that ends an episode returns its true reward and
    the first observation of the next episode, and the last observation rides along in the
    info (Gymnasium's `info["final_obs"]`, SB3's `infos[i]["terminal_observation"]`), so every
    transition SB3 sees is one the simulator took. `TimeLimit.truncated` marks the time limit,
    so that PPO bootstraps it; VecMonitor counts the episode statistics.
    """

    def __init__(self, venv, seed: int):
        if venv.metadata["autoreset_mode"] is not AutoresetMode.SAME_STEP:
            raise ValueError("SB3 needs the vector env's autoreset_mode=AutoresetMode.SAME_STEP")
        super().__init__(venv.num_envs, venv.single_observation_space, venv.single_action_space)
        self.venv, self._first_seed, self._actions = venv, seed, None

    def reset(self):
        obs, info = self.venv.reset(seed=self._first_seed)
        self._first_seed = None  # later resets continue from np_random
        self.reset_infos = [{"seed": int(s)} for s in info["seed"]]
        return obs

    def step_async(self, actions):
        self._actions = actions

    def step_wait(self):
        obs, rewards, terminated, truncated, info = self.venv.step(self._actions)
        dones = terminated | truncated
        infos = [{} for _ in range(self.num_envs)]
        for i in np.flatnonzero(dones):
            infos[i] = {
                "terminal_observation": info["final_obs"][i],
                "TimeLimit.truncated": bool(truncated[i] and not terminated[i]),
                "ended": info["final_info"]["ended"][i],
            }
        return obs, rewards.astype(np.float32), dones, infos

    def close(self):
        self.venv.close()

    def get_attr(self, attr_name, indices=None):
        return [getattr(self.venv, attr_name) for _ in self._get_indices(indices)]

    def set_attr(self, attr_name, value, indices=None):
        raise AttributeError("the envs run in Rust: their attributes cannot be set from here")

    def env_method(self, method_name, *method_args, indices=None, **method_kwargs):
        raise AttributeError("the envs run in Rust: call the vector env's own methods")

    def env_is_wrapped(self, wrapper_class, indices=None):
        return [False for _ in self._get_indices(indices)]


def evaluate(act, scenario: str, normalise=None) -> dict:
    """The scenario's 20 evaluation episodes (its fixed eval seeds), state observations."""
    env = lvmdrive.DrivingEnv(scenario, obs_mode="state", actions="normalised")
    returns, lateral, completed = [], [], 0
    for seed in range(1_000_000_000, 1_000_000_020):
        obs, info = env.reset(seed=seed)
        ret, errs = 0.0, []
        while True:
            x = normalise(obs) if normalise else obs
            obs, reward, terminated, truncated, info = env.step(act(x, info))
            ret += reward
            errs.append(abs(info["lateral_error_m"]))
            if terminated or truncated:
                completed += info["ended"] == "time_limit"
                break
        returns.append(ret)
        lateral.append(np.mean(errs))
    env.close()
    return {"return": float(np.mean(returns)), "lateral_m": float(np.mean(lateral)), "completed": completed}


def main():
    p = argparse.ArgumentParser(description="SB3 PPO on the ring's state observation")
    p.add_argument("--steps", type=int, default=300_000)
    p.add_argument("--envs", type=int, default=16)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--scenario", default="ring")
    args = p.parse_args()
    torch.set_num_threads(1)

    # One 0.05 s simulator step per call, so that --steps and the rate below count env steps.
    venv = lvmdrive.DrivingVectorEnv(
        args.envs, scenario=args.scenario, obs_mode="state", actions="normalised", action_repeat=1,
        autoreset_mode=AutoresetMode.SAME_STEP,
    )
    env = VecNormalize(
        VecMonitor(SameStepVecEnv(venv, seed=args.seed)), norm_obs=True, norm_reward=True, gamma=0.99
    )
    model = PPO(
        "MlpPolicy", env, n_steps=256, batch_size=512, n_epochs=10, gamma=0.99, gae_lambda=0.95,
        learning_rate=3e-4, ent_coef=0.0, seed=args.seed, verbose=1, device="cpu",
    )
    start = time.time()
    model.learn(total_timesteps=args.steps)
    train_s = time.time() - start
    env.training = False

    def ppo(obs, _info):
        return model.predict(obs, deterministic=True)[0]

    lane_follow = lvmdrive.ScriptedPolicy("lane-follow", args.scenario, actions="normalised")
    learned = evaluate(ppo, args.scenario, normalise=env.normalize_obs)
    reference = evaluate(lambda _obs, info: lane_follow.act(info), args.scenario)
    print(f"trained {args.steps} env steps in {train_s:.0f} s ({args.steps / train_s:.0f} env steps/s with PPO updates)")
    for name, r in [("PPO (state)", learned), ("lane-follow", reference)]:
        print(f"{name:<12} 20 eval episodes: return {r['return']:.1f}, |lateral| {r['lateral_m']:.3f} m, "
              f"{r['completed']}/20 completed")
    env.close()


if __name__ == "__main__":
    main()
