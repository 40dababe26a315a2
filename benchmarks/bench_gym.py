"""env.step per second of quad-mj's Gymnasium environments, single and vectorized, beside the
Gymnasium environments of crazyflow and gym-pybullet-drones when they are installed.

quad-mj: ``QuadEnv("hover", action_space)`` for each action space, one env step = one 1 kHz
control tick (the default), actions drawn beforehand (uniform in [-0.2, 0.2]); the reset at
the end of an episode is inside the timing (an episode is 5000 steps). Vectorized:
``QuadVectorEnv(num_envs=N)`` (today N simulations stepped in a loop in one call),
vehicle-steps per second = N x steps per second. The paper's expert in the loop
(``expert("gftsm_rbf", env)``) is timed too: that is the rate of collecting demonstrations.

Peers, when installed (a missing one prints "<name> not installed: skipped"):

* crazyflow (JAX, CPU): ``gymnasium.make_vec("DroneReachPos-v0", num_envs=N)`` (its own
  vector env, attitude actions at its default 500 Hz, one step = one control tick), random
  actions from its action space, ``jax.block_until_ready`` on every step's observation;
* gym-pybullet-drones: ``HoverAviary`` (PyBullet, its default 240 Hz physics, 30 Hz control,
  RPM actions), random actions.

Ratios are quad-mj / peer (> 1: quad-mj is faster), each a median of ``--repeat`` runs in
this process.

    python benchmarks/bench_gym.py [--quick] [--steps 5000] [--vector 8,32] [--worlds 1,256,1024] [--repeat 3]
"""

from __future__ import annotations

import os

os.environ.setdefault("SCIPY_ARRAY_API", "1")  # crazyflow refuses to import without it once scipy is loaded

import argparse  # noqa: E402
import importlib.metadata  # noqa: E402
import importlib.util  # noqa: E402
import statistics  # noqa: E402
import time  # noqa: E402
import warnings  # noqa: E402
from collections.abc import Callable  # noqa: E402

import numpy as np  # noqa: E402

import quad_mj.gym as qg  # noqa: E402


def _median_rate(fn: Callable[[], float], repeat: int) -> float:
    return statistics.median(fn() for _ in range(repeat))


def bench_single(action_space: str, steps: int, expert: str | None = None) -> float:
    """env.step per second (with the expert's policy call when ``expert`` is set)."""
    env = qg.QuadEnv("hover", action_space)
    acts = np.random.default_rng(0).uniform(-0.2, 0.2, (steps, env.action_space.shape[0])).astype(np.float32)
    pol = qg.expert(expert, env) if expert else None
    obs, _ = env.reset(seed=0)
    for i in range(50):  # compile and warm up
        env.step(acts[i])
    env.reset(seed=0)
    t = time.perf_counter()
    for i in range(steps):
        obs, _, te, tr, _ = env.step(pol(obs) if pol else acts[i])
        if te or tr:
            obs, _ = env.reset()
    return steps / (time.perf_counter() - t)


def bench_sim_step(steps: int) -> float:
    """Simulation.step(1) per second with the env's action controller alone (the env's floor)."""
    env = qg.QuadEnv("hover", "thrust_rates")
    env.reset(seed=0)
    sim = env.sim
    for _ in range(50):
        sim.step(1)
    t = time.perf_counter()
    for _ in range(steps):
        sim.step(1)
    return steps / (time.perf_counter() - t)


def bench_reset(n: int) -> float:
    """Milliseconds per QuadEnv.reset (a new episode: its config and a new Simulation)."""
    env = qg.QuadEnv("recover")
    env.reset(seed=0)
    t = time.perf_counter()
    for _ in range(n):
        env.reset()
    return (time.perf_counter() - t) / n * 1e3


def bench_vector(n: int, steps: int) -> float:
    """Vehicle-steps per second of QuadVectorEnv(num_envs=n)."""
    venv = qg.QuadVectorEnv(num_envs=n, task="hover")
    acts = np.random.default_rng(0).uniform(-0.2, 0.2, (steps, n, 4)).astype(np.float32)
    venv.reset(seed=0)
    for i in range(20):
        venv.step(acts[i])
    t = time.perf_counter()
    for i in range(steps):
        venv.step(acts[i])
    return n * steps / (time.perf_counter() - t)


def bench_crazyflow(n: int, steps: int) -> float | None:
    """Vehicle-steps per second of crazyflow's DroneReachPos-v0 with n worlds (None if not installed)."""
    if importlib.util.find_spec("crazyflow") is None:
        return None
    import crazyflow  # noqa: F401  (registers its envs)
    import gymnasium as gym
    import jax

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        env = gym.make_vec("DroneReachPos-v0", num_envs=n)
    env.reset(seed=0)
    space = env.action_space
    space.seed(0)
    acts = [space.sample() for _ in range(min(steps, 256))]
    for i in range(5):  # jit compile
        jax.block_until_ready(env.step(acts[i])[0])
    t = time.perf_counter()
    for i in range(steps):
        obs = env.step(acts[i % len(acts)])[0]
        jax.block_until_ready(obs)
    rate = n * steps / (time.perf_counter() - t)
    env.close()
    return rate


def bench_pybullet_drones(steps: int) -> float | None:
    """env.step per second of gym-pybullet-drones' HoverAviary (None if not installed)."""
    if importlib.util.find_spec("gym_pybullet_drones") is None:
        return None
    from gym_pybullet_drones.envs.HoverAviary import HoverAviary

    env = HoverAviary(gui=False)
    env.reset(seed=0)
    env.action_space.seed(0)
    t = time.perf_counter()
    for _ in range(steps):
        _, _, te, tr, _ = env.step(env.action_space.sample())
        if te or tr:
            env.reset()
    rate = steps / (time.perf_counter() - t)
    env.close()
    return rate


def _version(name: str) -> str:
    try:
        return importlib.metadata.version(name)
    except importlib.metadata.PackageNotFoundError:
        return "-"


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=5000, help="env steps per timing")
    ap.add_argument("--vector", default="8,32", help="num_envs of the vectorized runs")
    ap.add_argument("--worlds", default="1,256,1024", help="crazyflow's num_envs")
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--quick", action="store_true", help="1000 steps, one repeat, fewer sizes")
    a = ap.parse_args(argv)
    if a.quick:
        a.steps, a.repeat, a.vector, a.worlds = 1000, 1, "8", "1,256"
    vec = [int(x) for x in a.vector.split(",") if x]
    worlds = [int(x) for x in a.worlds.split(",") if x]
    print(f"quad-mj {_version('quad-mj')}, mujoco {_version('mujoco')}, gymnasium {_version('gymnasium')}, "
          f"crazyflow {_version('crazyflow')}, jax {_version('jax')}, gym-pybullet-drones "
          f"{_version('gym-pybullet-drones')}; {a.steps} steps, median of {a.repeat}; {os.cpu_count()} cores")
    print(f"{'system':<22} {'setup':<46} {'envs':>5} {'vehicle-steps/s':>16}")
    rows: dict[str, float] = {}
    for act in qg.ACTION_SPACES:
        r = _median_rate(lambda act=act: bench_single(act, a.steps), a.repeat)
        rows[f"single {act}"] = r
        print(f"{'quad-mj':<22} {'QuadEnv hover, ' + act + ', random actions':<46} {1:>5} {r:>16,.0f}")
    r = _median_rate(lambda: bench_single("thrust_rates", a.steps, "gftsm_rbf"), a.repeat)
    print(f"{'quad-mj':<22} {'QuadEnv hover, thrust_rates, gftsm_rbf expert':<46} {1:>5} {r:>16,.0f}")
    r = _median_rate(lambda: bench_sim_step(min(a.steps, 4000)), a.repeat)
    print(f"{'quad-mj':<22} {'its Simulation.step(1) alone (the floor)':<46} {1:>5} {r:>16,.0f}")
    print(f"{'quad-mj':<22} {'QuadEnv recover, reset (ms per episode)':<46} {1:>5} "
          f"{_median_rate(lambda: bench_reset(50), a.repeat):>16.2f}")
    for n in vec:
        r = _median_rate(lambda n=n: bench_vector(n, max(200, a.steps // n)), a.repeat)
        rows[f"vector {n}"] = r
        print(f"{'quad-mj':<22} {'QuadVectorEnv hover, thrust_rates':<46} {n:>5} {r:>16,.0f}")
    peers: dict[str, float] = {}
    cf_ok = importlib.util.find_spec("crazyflow") is not None
    for n in worlds:
        if not cf_ok:
            break
        r = _median_rate(lambda n=n: bench_crazyflow(n, max(100, min(a.steps, 200_000 // n))) or 0.0, a.repeat)
        peers[f"crazyflow {n}"] = r
        print(f"{'crazyflow (JAX, CPU)':<22} {'DroneReachPos-v0, attitude, 500 Hz':<46} {n:>5} {r:>16,.0f}")
    if not cf_ok:
        print("crazyflow not installed: skipped (pip install crazyflow)")
    pb = bench_pybullet_drones(min(a.steps, 2000))
    if pb is None:
        print("gym-pybullet-drones not installed: skipped (pip install gym-pybullet-drones)")
    else:
        peers["gym-pybullet-drones 1"] = pb
        print(f"{'gym-pybullet-drones':<22} {'HoverAviary, rpm, 30 Hz control':<46} {1:>5} {pb:>16,.0f}")
    if peers:
        best_single = rows["single thrust_rates"]
        print("ratios quad-mj / peer (> 1: quad-mj faster):")
        for k, v in peers.items():
            n = int(k.rsplit(" ", 1)[1])
            mine = best_single if n == 1 else max(rows[f"vector {m}"] for m in vec) if vec else best_single
            what = "single thrust_rates" if n == 1 else f"best vector ({', '.join(map(str, vec))} envs)"
            print(f"  vs {k:<24} {mine / v:8.2f}x   (quad-mj {what})")


if __name__ == "__main__":
    main()
