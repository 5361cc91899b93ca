"""The GIL is released while the simulator runs.

Two tests. The first cannot be fooled by the machine's load: with Python's forced GIL switches
turned off, another thread can run during `step` only if `step` itself lets go of the GIL.
The second is the timing the issue asks for: two threads stepping two envs take clearly less
than twice as long as one thread stepping one. Held, the GIL makes the threads take turns
(a ratio of 2 or more); released, the ratio is 1 plus the share of a step spent in Python.
That needs two free cores: Linux schedules this process's threads as one group (autogroup),
so on a busy machine no code, GIL or not, runs two threads faster than one. The test
measures that first with GIL-free hashing and is skipped, saying so, when it finds no free core.
"""

import hashlib
import sys
import threading
import time

import numpy as np
import pytest

import lvmdrive

STEPS = 6000
CAMERA_STEPS = 1500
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


def drive(env, steps: int) -> None:
    action = np.array([0.5, 0.02])
    env.reset(seed=1)
    for _ in range(steps):
        _, _, terminated, truncated, _ = env.step(action)
        if terminated or truncated:
            env.reset()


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


def ratio(work, one, two) -> float:
    return min(timed(work, two) for _ in range(5)) / min(timed(work, one) for _ in range(5))


def test_two_threads_take_clearly_less_than_twice_one():
    # With the camera, as the binding is used: a state-only step is a few microseconds of
    # physics beside Python's own per-step work, which holds the GIL by definition.
    envs = [lvmdrive.DrivingEnv("ring") for _ in range(2)]
    drive(envs[0], 100)  # warm caches and allocations
    control = ratio(hash_work, [(STEPS,)], [(STEPS,), (STEPS,)])
    if control >= BOUND:
        pytest.skip(f"no free core: two threads of GIL-free hashing took {control:.2f}x one")
    steps = CAMERA_STEPS
    # Up to three tries, the best one counts. The envs of one process share one render
    # device and queue (`sim::render::gpu`), so their frames are drawn one after the other
    # even with the GIL released; on a 2-vCPU VM that put a released GIL anywhere from 1.5x
    # to 2.2x, steady within a process (the test above shows the release itself). A held GIL
    # makes the threads take turns in every try, so no try can come in under the bound.
    tries = []
    for _ in range(3):
        tries.append(ratio(drive, [(envs[0], steps)], [(envs[0], steps), (envs[1], steps)]))
        if tries[-1] < BOUND:
            break
        for env in envs:
            env.close()
        envs = [lvmdrive.DrivingEnv("ring") for _ in range(2)]  # new renderers too
        drive(envs[0], 100)
    assert min(tries) < BOUND, (
        f"two threads stepping two envs took {', '.join(f'{t:.2f}x' for t in tries)} one "
        f"thread in {len(tries)} tries (GIL-free hashing: {control:.2f}x)"
    )
