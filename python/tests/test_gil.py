"""The GIL is released while the simulator runs.

Two tests. The first cannot be fooled by the machine's load: with Python's forced GIL switches
turned off, another thread can run during `step` only if `step` itself lets go of the GIL.
The second is the timing the issue asks for: two threads stepping two vector envs take clearly
less than twice as long as one thread stepping one. Held, the GIL makes the threads take turns
(a ratio of 2 or more); released, the ratio is 1 plus the share of a step spent in Python.
That needs two free cores: Linux schedules this process's threads as one group (autogroup),
so on a busy machine no code, GIL or not, runs two threads faster than one. The test
measures that too, with GIL-free hashing in turns with the stepping, and is skipped, saying
so, when it finds no free core.
"""

import hashlib
import sys
import threading
import time

import numpy as np
import pytest

import lvmdrive

STEPS = 6000
VEC_ENVS = 16
VEC_STEPS = 750
BOUND = 1.6


def test_python_runs_while_the_simulator_steps():
    envs = lvmdrive.DrivingVectorEnv(8, obs_mode="state")
    envs.reset(seed=0)
    actions = np.zeros((8, 2))
    counter, stop = [0], [False]

    def spin():
        while not stop[0]:
            counter[0] += 1
            time.sleep(0)  # lets go of the GIL, so the stepping thread can take it back

    old = sys.getswitchinterval()
    sys.setswitchinterval(1000.0)  # no forced switches: a thread runs until it lets go
    spinner = threading.Thread(target=spin)
    try:
        spinner.start()
        time.sleep(0.05)
        before = counter[0]
        for _ in range(30):
            envs.step(actions)
        during = counter[0] - before
    finally:
        stop[0] = True
        spinner.join()
        sys.setswitchinterval(old)
        envs.close()
    assert during > 0, "no Python ran while the simulator stepped: step() holds the GIL"


def drive(envs, steps: int) -> None:
    actions = np.tile(np.array([0.5, 0.02]), (envs.num_envs, 1))
    envs.reset(seed=1)
    for _ in range(steps):
        envs.step(actions)  # ended envs reset themselves


def hash_work(steps: int) -> None:
    data = bytes(1 << 16)
    for _ in range(steps // 10):
        hashlib.sha256(data).digest()  # releases the GIL for inputs over 2 KiB


def timed(work, args) -> float:
    threads = [threading.Thread(target=work, args=a) for a in args]
    start = time.perf_counter()
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    return time.perf_counter() - start


def test_two_threads_take_clearly_less_than_twice_one():
    # Each thread steps a vector env of state observations: one call is then VEC_ENVS cars'
    # physics against one call's worth of Python, so what the threads share is small. Camera
    # frames would measure something else: every renderer of a process submits to one device
    # queue (`sim::render::gpu`), which lavapipe drains on one thread, so two threads' frames
    # are drawn one after the other whether the GIL is held or not (1.5x-2.2x on a 2-vCPU VM).
    # A single env's step is mostly Python's own per-step work (1.83x on an idle 2-core VM).
    # The control and the measurement take turns, round by round, so that both see the same
    # load: measured one after the other, a busy spell that starts between them (another job's
    # update) fails the test where the control passed (1.44x hashing, then 1.99x stepping).
    envs = [lvmdrive.DrivingVectorEnv(VEC_ENVS, obs_mode="state") for _ in range(2)]
    one_env, two_envs = [(envs[0], VEC_STEPS)], [(envs[0], VEC_STEPS), (envs[1], VEC_STEPS)]
    times = {"hash 1": [], "hash 2": [], "drive 1": [], "drive 2": []}
    try:
        drive(envs[0], 20)  # warm caches and allocations
        for _ in range(5):
            times["hash 1"].append(timed(hash_work, [(STEPS,)]))
            times["hash 2"].append(timed(hash_work, [(STEPS,), (STEPS,)]))
            times["drive 1"].append(timed(drive, one_env))
            times["drive 2"].append(timed(drive, two_envs))
    finally:
        for env in envs:
            env.close()
    control = min(times["hash 2"]) / min(times["hash 1"])
    measured = min(times["drive 2"]) / min(times["drive 1"])
    if control >= BOUND:
        pytest.skip(f"no free core: two threads of GIL-free hashing took {control:.2f}x one")
    assert measured < BOUND, (
        f"two threads stepping two vector envs took {measured:.2f}x one thread "
        f"(GIL-free hashing: {control:.2f}x): step() holds the GIL, or the envs share a lock"
    )
