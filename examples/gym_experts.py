"""Each expert policy on each task of quad_mj.gym: its return and whether it completes the task.

Success (as in tests/integration/test_gym.py): the episode reaches its time limit without termination and
the mean position error over its last second is below 0.05 m (hover, track) or 0.25 m
(recover). Returns are means over the seeds; the best possible return is the episode's length
in seconds (the alive bonus with zero error).

    python examples/gym_experts.py [--action-space thrust_rates] [--seeds 0,1,2] [--px4-rates] [--model x2]

``--px4-rates`` flies thrust_rates with PX4's rate-loop defaults (P 26/26/11.2, 220/220/200
deg/s) instead of the env's, to show why the env's are higher.
"""

from __future__ import annotations

import argparse

import numpy as np

import quad_mj.gym as qg

BOUND = {"hover": 0.05, "track": 0.05, "recover": 0.25}
RUNS = (("hover", {}), ("track", {"reference": "helix"}), ("track", {"reference": "figure8"}),
        ("track", {"reference": "waypoints"}), ("recover", {}))


def fly(env: qg.QuadEnv, policy: qg.Expert, seed: int) -> tuple[float, bool, float]:
    """(return, success, mean error over the last second, m) of one episode."""
    obs, _ = env.reset(seed=seed)
    ret, errs, done, te = 0.0, [], False, False
    while not done:
        obs, r, te, tr, _ = env.step(policy(obs))
        ret += r
        errs.append(float(np.linalg.norm(env.state[1:4] - env.reference_row()[:3])))
        done = te or tr
    last = float(np.mean(errs[-int(round(1.0 / env.dt)):]))
    return ret, (not te) and last < BOUND[env.options.task], last


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--action-space", default="thrust_rates", choices=qg.ACTION_SPACES)
    ap.add_argument("--seeds", default="0,1,2")
    ap.add_argument("--px4-rates", action="store_true")
    ap.add_argument("--model", default=None, help="a bundled airframe or an MJCF path (default: paper_quad)")
    a = ap.parse_args()
    seeds = [int(s) for s in a.seeds.split(",")]
    gains = {"p": (26.0, 26.0, 11.2), "max_rate_deg": (220.0, 220.0, 200.0)} if a.px4_rates else None
    print(f"action space {a.action_space}{' (PX4 rate gains)' if a.px4_rates else ''}; seeds {seeds}; "
          f"airframe {a.model or 'paper_quad'}")
    print(f"{'task':<18} {'expert':<10} {'return':>8} {'of':>5} {'last-1s err m':>14} {'completed':>10}")
    for task, opts in RUNS:
        env = qg.QuadEnv(task, a.action_space, rate_gains=gains, model=a.model, **opts)
        label = f"{task} ({opts['reference']})" if opts else task
        for name in qg.EXPERTS:
            pol = qg.expert(name, env)
            res = [fly(env, pol, s) for s in seeds]
            ret = np.mean([r[0] for r in res])
            err = np.mean([r[2] for r in res])
            ok = sum(r[1] for r in res)
            print(f"{label:<18} {name:<10} {ret:8.3f} {env.options.duration_of():5.1f} {err:14.4f} "
                  f"{ok:>6}/{len(seeds)}")


if __name__ == "__main__":
    main()
