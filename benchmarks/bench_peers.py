"""quad-mj vs RotorPy and crazyflow on comparable scenarios, measured in one process.

Optional: each peer is timed only when it is installed (``pip install rotorpy crazyflow``);
a missing one prints "<name> not installed: skipped". The scenario is the same for all:
a horizontal circle in 3-D (radius 1 m, 0.5 rad/s, center [0, 0, 1] m, yaw 0), starting
on the circle at [1, 0, 1] m, 1 kHz physics and control, no wind or disturbance.

(a) one vehicle, closed loop (simulation + controller), us per physics step and
    real-time factor:

    * quad-mj: ``Simulation(cfg).run()``, the paper's controller (GFTSM-RBF);
    * RotorPy: ``Environment.run`` with its SE3 controller, Crazyflie parameters,
      ``ThreeDCircularTraj``, ``sim_rate=1000`` (scipy ``solve_ivp`` per step, its default);
    * crazyflow: ``Sim(control="state")``, its onboard Mellinger cascade (state -> attitude ->
      force/torque -> rotor speeds) in the loop at 1 kHz, first-principles dynamics, JAX on
      the CPU; fed the circle's setpoint every tick in two ways: a Python loop of
      ``sim.state_control`` + ``sim.step(1)`` (its object API, as its own benchmark drives it)
      and one jitted ``lax.scan`` over the setpoints (its best case, no Python per step).

(b) many vehicles, drone-steps per second: quad-mj ``run_batched`` (groups of 4 vehicles
    per MjModel, 2 worker processes) vs crazyflow with N worlds (same two feeds). crazyflow
    keeps only the current state, so quad-mj logs at 10 Hz here (``--batch-log-every 100``);
    ``--batch-log-every 1`` times it with the full 1 kHz log shipped back from the workers.

Ratios are speed ratios quad-mj / peer (> 1: quad-mj is faster), medians of ``--repeat``
runs. RotorPy and crazyflow's Python loop cost the same per step whatever the flight's
length, so they fly ``--peer-duration`` seconds (default 5) instead of ``--duration`` to keep
a full run within about 5 minutes. quad-mj's batched runs are measured first, before
JAX starts (its worker processes are forked, and forking a process running JAX threads is
unsafe); everything else is interleaved repeat by repeat.

    python benchmarks/bench_peers.py [--quick] [--duration 20] [--peer-duration 5]
        [--worlds 256,1024] [--batch-duration 5] [--repeat 3]
"""

from __future__ import annotations

import os

# crazyflow refuses to import once scipy is loaded without this flag; set it before anything imports scipy.
os.environ.setdefault("SCIPY_ARRAY_API", "1")

import argparse  # noqa: E402
import contextlib  # noqa: E402
import copy  # noqa: E402
import importlib.metadata  # noqa: E402
import importlib.util  # noqa: E402
import io  # noqa: E402
import statistics  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
import warnings  # noqa: E402
from collections.abc import Callable, Iterator  # noqa: E402
from dataclasses import dataclass  # noqa: E402
from typing import Any  # noqa: E402

import numpy as np  # noqa: E402

from quad_mj.config import Config, load_config  # noqa: E402
from quad_mj.sim.batch import BatchSimulation, run_batched  # noqa: E402
from quad_mj.sim.simulation import Simulation  # noqa: E402

HZ = 1000  # physics and control rate of every system, Hz
RADIUS, OMEGA = 1.0, 0.5  # circle: m, rad/s
CENTER = np.array([0.0, 0.0, 1.0])
START = CENTER + [RADIUS, 0.0, 0.0]  # the circle's point at t = 0
GROUP, WORKERS = 4, 2  # quad-mj batched: vehicles per MjModel (fastest measured), worker processes
FULL = {"duration": 20.0, "peer_duration": 5.0, "worlds": "256,1024", "batch_duration": 5.0, "repeat": 3}
QUICK = {"duration": 2.0, "peer_duration": 1.0, "worlds": "256", "batch_duration": 1.0, "repeat": 1}


@dataclass
class Row:
    """One measured system: median wall time per run and what the run did."""

    name: str
    setup: str
    sim_s: float
    steps: int  # physics steps per vehicle
    vehicles: int
    wall_s: float  # median over repeats
    err_m: float  # final position error of (the first) vehicle, m: a sanity check

    @property
    def us_per_step(self) -> float:
        return self.wall_s / self.steps * 1e6

    @property
    def rtf(self) -> float:
        return self.steps / HZ / self.wall_s

    @property
    def rate(self) -> float:
        return self.steps * self.vehicles / self.wall_s


def one_line(e: BaseException) -> str:
    return " ".join(str(e).split())


def progress(msg: str) -> None:
    print(f"  .. {msg}", file=sys.stderr, flush=True)


def circle(t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(pos, vel, acc), each (len(t), 3), of the reference circle at times t."""
    s, c = np.sin(OMEGA * t), np.cos(OMEGA * t)
    z = np.zeros_like(t)
    pos = np.stack([CENTER[0] + RADIUS * c, CENTER[1] + RADIUS * s, CENTER[2] + z], axis=1)
    vel = RADIUS * OMEGA * np.stack([-s, c, z], axis=1)
    acc = RADIUS * OMEGA**2 * np.stack([-c, -s, z], axis=1)
    return pos, vel, acc


def median_time(fn: Callable[[], Any], repeat: int) -> tuple[float, Any]:
    """Median wall time of ``repeat`` calls of fn, and the last call's result."""
    times, out = [], None
    for _ in range(repeat):
        t = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - t)
    return statistics.median(times), out


@contextlib.contextmanager
def quiet() -> Iterator[None]:
    """Silence prints, Python warnings and C-level stderr (MuJoCo's "WARNING: ...") of a peer's setup."""
    sys.stderr.flush()
    saved = os.dup(2)
    try:
        with open(os.devnull, "w") as null, contextlib.redirect_stdout(io.StringIO()), warnings.catch_warnings():
            warnings.simplefilter("ignore")
            os.dup2(null.fileno(), 2)
            yield
    finally:
        os.dup2(saved, 2)
        os.close(saved)


# ---- peers: availability -------------------------------------------------------------------------
def available(name: str) -> tuple[bool, str]:
    """(importable, the line to print when not) without importing the package yet."""
    if importlib.util.find_spec(name) is None:
        return False, f"{name} not installed: skipped"
    return True, ""


def version(dist: str) -> str:
    try:
        return importlib.metadata.version(dist)
    except importlib.metadata.PackageNotFoundError:
        return "-"


# ---- quad-mj ---------------------------------------------------------------------------------------
def qmj_config(duration: float, log_every: int = 1) -> Config:
    return load_config(overrides=[f"sim.log_every={log_every}",
        "controller.name=gftsm_rbf", "trajectory.kind=circle", f"trajectory.circle.radius={RADIUS}",
        f"trajectory.circle.omega={OMEGA}", f"trajectory.circle.center=[{','.join(map(str, CENTER))}]",
        f"sim.initial_position=[{','.join(map(str, START))}]", "disturbance.enabled=false",
        "events.mass_drop.enabled=false", f"sim.duration={duration}", f"sim.physics_hz={HZ}", f"sim.control_hz={HZ}",
    ])


def qmj_final_err(log: dict[str, Any]) -> float:
    return float(np.linalg.norm(log["pos"][-1] - log["pos_ref"][-1]))


def qmj_warm() -> None:
    """Compile (or load from numba's cache) the single and batched kernels, and build one group's model,
    before any timing (forked workers inherit both)."""
    cfg = qmj_config(0.05)
    Simulation(cfg).run()
    BatchSimulation([copy.deepcopy(cfg) for _ in range(GROUP)]).run()


class QuadMjSingle:
    def __init__(self, duration: float) -> None:
        self.sim = Simulation(qmj_config(duration))
        self.times: list[float] = []
        self.err = float("nan")

    def once(self) -> None:
        self.sim.reset()
        t = time.perf_counter()
        log = self.sim.run()
        self.times.append(time.perf_counter() - t)
        self.err = qmj_final_err(log)

    def row(self) -> Row:
        return Row("quad-mj", "GFTSM-RBF, MuJoCo Euler", self.sim.n_steps / HZ, self.sim.n_steps, 1,
                   statistics.median(self.times), self.err)


def _final_err(cfg: Any, log: dict) -> float:  # runs in the worker: only this number travels back
    return qmj_final_err(log)


def qmj_batched(n: int, duration: float, log_every: int, repeat: int) -> Row:
    cfg = qmj_config(duration, log_every)
    cfgs = [copy.deepcopy(cfg) for _ in range(n)]
    steps = int(round(duration * HZ))

    def go() -> float:
        errs = dict(run_batched(cfgs, group_size=GROUP, workers=WORKERS, reduce=_final_err))
        return errs[0]

    wall, err = median_time(go, repeat)
    log = f"log {HZ / log_every:g} Hz" if log_every > 1 else "log 1 kHz"
    return Row("quad-mj", f"run_batched G={GROUP}, {WORKERS} workers, {log}", duration, steps, n, wall, err)


# ---- RotorPy ------------------------------------------------------------------------------------------
class RotorPySingle:
    def __init__(self, duration: float) -> None:
        with quiet():
            from rotorpy.controllers.quadrotor_control import SE3Control
            from rotorpy.environments import Environment
            from rotorpy.trajectories.circular_traj import ThreeDCircularTraj
            from rotorpy.vehicles.crazyflie_params import quad_params
            from rotorpy.vehicles.multirotor import Multirotor
        self.duration = duration
        f = OMEGA / (2 * np.pi)  # ThreeDCircularTraj takes revolutions per second

        def make() -> Any:
            x0 = {"x": START.copy(), "v": np.zeros(3), "q": np.array([0.0, 0.0, 0.0, 1.0]), "w": np.zeros(3),
                  "wind": np.zeros(3), "rotor_speeds": np.full(4, 1788.53)}  # RotorPy's hover speeds
            traj = ThreeDCircularTraj(center=CENTER.copy(), radius=np.array([RADIUS, RADIUS, 0.0]),
                                      freq=np.array([f, f, f]))
            return Environment(vehicle=Multirotor(quad_params, initial_state=x0), controller=SE3Control(quad_params),
                               trajectory=traj, sim_rate=HZ)

        self.make = make
        self.times: list[float] = []
        self.steps, self.err = 0, float("nan")
        with quiet():
            make().run(t_final=0.05, terminate=False)  # warm up (imports, first calls)

    def once(self) -> None:
        env = self.make()
        with quiet():
            t = time.perf_counter()
            res = env.run(t_final=self.duration, terminate=False)
            self.times.append(time.perf_counter() - t)
        self.steps = len(res["time"]) - 1
        self.err = float(np.linalg.norm(res["state"]["x"][-1] - res["flat"]["x"][-1]))
        if res["exit"].name != "TIMEOUT":
            print(f"  !! RotorPy run ended early: {res['exit'].value}", file=sys.stderr)

    def row(self) -> Row:
        return Row("RotorPy", "SE3Control, Crazyflie, solve_ivp", self.steps / HZ, self.steps, 1,
                   statistics.median(self.times), self.err)


# ---- crazyflow ------------------------------------------------------------------------------------------
class Crazyflow:
    """crazyflow Sim with n worlds of one drone, state control, every loop at HZ, started on the circle."""

    def __init__(self, n_worlds: int) -> None:
        with quiet():
            import crazyflow.sim.functional as F
            import jax
            import jax.numpy as jnp
            from crazyflow import Control, Sim

            self.sim = Sim(n_worlds=n_worlds, n_drones=1, control=Control.state, freq=HZ, state_freq=HZ,
                           attitude_freq=HZ, force_torque_freq=HZ, device="cpu")
        self.jax, self.jnp, self.F, self.n = jax, jnp, F, n_worlds
        st = self.sim.data.states
        pos = jnp.broadcast_to(jnp.asarray(START, dtype=st.pos.dtype), st.pos.shape)
        self.sim.data = self.sim.data.replace(states=st.replace(pos=pos))
        self.sim.build_default_data()  # reset() returns here
        self._rollouts: dict[int, Callable[[Any, Any], Any]] = {}

    @staticmethod
    def setpoints(steps: int) -> np.ndarray:
        """(steps, 16) state commands [pos, vel, acc, quat xyzw, body rates] of the circle, yaw 0."""
        pos, vel, acc = circle(np.arange(steps) / HZ)
        cmd = np.zeros((steps, 16), np.float32)
        cmd[:, 0:3], cmd[:, 3:6], cmd[:, 6:9], cmd[:, 12] = pos, vel, acc, 1.0
        return cmd

    def final_err(self, data: Any, steps: int) -> float:
        p = np.asarray(data.states.pos)[0, 0]
        return float(np.linalg.norm(p - circle(np.array([steps / HZ]))[0][0]))

    def loop(self, cmds: np.ndarray) -> float:
        """Python loop: the tick's setpoint, then one step; returns the final position error."""
        sim, shape = self.sim, (self.n, 1, 16)
        sim.reset()
        for c in cmds:
            sim.state_control(np.broadcast_to(c, shape))
            sim.step(1)
        self.jax.block_until_ready(sim.data.states.pos)
        return self.final_err(sim.data, len(cmds))

    def scan(self, cmds: Any) -> float:
        """One jitted lax.scan over the setpoints (compiled on the first call for a given length)."""
        n = int(cmds.shape[0])
        if n not in self._rollouts:
            jax, jnp, F, step, shape = self.jax, self.jnp, self.F, self.sim._step, (self.n, 1, 16)

            def body(d: Any, c: Any) -> tuple[Any, None]:
                return step(F.state_control(d, jnp.broadcast_to(c, shape)), 1), None

            self._rollouts[n] = jax.jit(lambda d, cs: jax.lax.scan(body, d, cs)[0])
        self.sim.reset()
        out = self._rollouts[n](self.sim.data, cmds)
        self.jax.block_until_ready(out.states.pos)
        return self.final_err(out, n)


class CrazyflowSingle:
    def __init__(self, duration: float, peer_duration: float) -> None:
        self.cf = Crazyflow(1)
        self.loop_cmds = Crazyflow.setpoints(int(round(peer_duration * HZ)))
        self.scan_cmds = self.cf.jnp.asarray(Crazyflow.setpoints(int(round(duration * HZ))))
        self.cf.loop(self.loop_cmds[:20])  # jit the step and the setter
        self.cf.scan(self.scan_cmds)  # jit the rollout
        self.t_loop: list[float] = []
        self.t_scan: list[float] = []
        self.err_loop = self.err_scan = float("nan")

    def once(self) -> None:
        t = time.perf_counter()
        self.err_loop = self.cf.loop(self.loop_cmds)
        self.t_loop.append(time.perf_counter() - t)
        t = time.perf_counter()
        self.err_scan = self.cf.scan(self.scan_cmds)
        self.t_scan.append(time.perf_counter() - t)

    def rows(self) -> list[Row]:
        nl, ns = len(self.loop_cmds), int(self.scan_cmds.shape[0])
        return [Row("crazyflow", "state ctrl, Python loop", nl / HZ, nl, 1, statistics.median(self.t_loop),
                    self.err_loop),
                Row("crazyflow", "state ctrl, jit scan", ns / HZ, ns, 1, statistics.median(self.t_scan),
                    self.err_scan)]


def crazyflow_many(n: int, duration: float, repeat: int) -> list[Row]:
    cf = Crazyflow(n)
    steps = int(round(duration * HZ))
    cmds = Crazyflow.setpoints(steps)
    jcmds = cf.jnp.asarray(cmds)
    cf.loop(cmds[:20])
    cf.scan(jcmds)  # compile
    rows = []
    wall, err = median_time(lambda: cf.loop(cmds), repeat)
    rows.append(Row("crazyflow", f"{n} worlds, Python loop", duration, steps, n, wall, err))
    wall, err = median_time(lambda: cf.scan(jcmds), repeat)
    rows.append(Row("crazyflow", f"{n} worlds, jit scan", duration, steps, n, wall, err))
    return rows


# ---- report -----------------------------------------------------------------------------------------------
def print_single(rows: list[Row]) -> None:
    base = rows[0]
    print(f"{'system':<10} {'setup':<40} {'sim s':>6} {'us/step':>9} {'RTF':>8} {'final err m':>11} "
          f"{'quad-mj/peer':>12}")
    for r in rows:
        ratio = "" if r is base else f"{r.us_per_step / base.us_per_step:11.1f}x"
        print(f"{r.name:<10} {r.setup:<40} {r.sim_s:6g} {r.us_per_step:9.1f} {r.rtf:7.2f}x {r.err_m:11.4f} "
              f"{ratio:>12}".rstrip())


def print_many(rows: list[Row]) -> None:
    print(f"{'system':<10} {'setup':<40} {'vehicles':>8} {'sim s':>6} {'drone-steps/s':>14} {'final err m':>11} "
          f"{'quad-mj/peer':>12}")
    base = {r.vehicles: r for r in rows if r.name == "quad-mj"}
    for r in rows:
        b = base.get(r.vehicles)
        ratio = "" if b is None or r is b else f"{b.rate / r.rate:11.2f}x"
        print(f"{r.name:<10} {r.setup:<40} {r.vehicles:8d} {r.sim_s:6g} {r.rate:14,.0f} {r.err_m:11.4f} "
              f"{ratio:>12}".rstrip())


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true",
                    help="short runs: " + " ".join(f"--{k.replace('_', '-')} {v:g}" if isinstance(v, float) else
                                                    f"--{k.replace('_', '-')} {v}" for k, v in QUICK.items())
                    + " (about 30 s here)")
    ap.add_argument("--duration", type=float, help="(a) flight of quad-mj and crazyflow's jit scan, s")
    ap.add_argument("--peer-duration", type=float,
                    help="(a) flight of RotorPy and crazyflow's Python loop, s (their cost per step is flat)")
    ap.add_argument("--worlds", help="(b) vehicle counts, comma-separated (multiples of 32 fill quad-mj's groups)")
    ap.add_argument("--batch-duration", type=float, help="(b) flight of every vehicle, s")
    ap.add_argument("--batch-log-every", type=int, default=100,
                    help="(b) quad-mj logs every N-th step (1: the full 1 kHz log, shipped back from the workers)")
    ap.add_argument("--repeat", type=int, help="runs per measurement; the median is printed")
    args = ap.parse_args()
    for k, v in (QUICK if args.quick else FULL).items():
        if getattr(args, k) is None:
            setattr(args, k, v)
    args.repeat = max(1, args.repeat)
    args.peer_duration = min(args.peer_duration, args.duration)
    worlds = [int(x) for x in args.worlds.split(",") if x]
    have_rp, why_rp = available("rotorpy")
    have_cf, why_cf = available("crazyflow")
    t_start, load0 = time.perf_counter(), os.getloadavg()

    # (b) quad-mj first: run_batched forks its workers, which must happen before JAX starts its threads.
    progress("warming up quad-mj (numba kernels)")
    qmj_warm()
    many: list[Row] = []
    for n in worlds:
        progress(f"(b) quad-mj run_batched, {n} vehicles x {args.batch_duration:g} s")
        many.append(qmj_batched(n, args.batch_duration, args.batch_log_every, args.repeat))

    # (a) one vehicle, repeats interleaved across systems
    progress("(a) setting up one-vehicle runs (RotorPy warm-up, JAX compiles)")
    qmj = QuadMjSingle(args.duration)
    peers: list[Any] = [qmj]
    notes: list[str] = []
    rp = cf1 = None
    if have_rp:
        try:
            rp = RotorPySingle(args.peer_duration)
            peers.append(rp)
        except Exception as e:  # any import or setup failure skips the peer
            notes.append(f"rotorpy installed but unusable here ({type(e).__name__}: {one_line(e)}): skipped")
    else:
        notes.append(why_rp)
    if have_cf:
        try:
            cf1 = CrazyflowSingle(args.duration, args.peer_duration)
            peers.append(cf1)
        except Exception as e:
            have_cf = False
            notes.append(f"crazyflow installed but unusable here ({type(e).__name__}: {one_line(e)}): skipped")
    else:
        notes.append(why_cf)
    for i in range(args.repeat):
        progress(f"(a) repeat {i + 1}/{args.repeat}")
        for p in peers:
            p.once()
    single = [qmj.row()] + ([rp.row()] if rp else []) + (cf1.rows() if cf1 else [])

    # (b) crazyflow
    if have_cf:
        for n in worlds:
            progress(f"(b) crazyflow, {n} worlds x {args.batch_duration:g} s")
            try:
                many += crazyflow_many(n, args.batch_duration, args.repeat)
            except Exception as e:
                notes.append(f"crazyflow {n} worlds failed ({type(e).__name__}: {one_line(e)}): skipped")

    # report
    vers = ", ".join(f"{d} {version(d)}" for d in ("quad-mj", "mujoco", "rotorpy", "crazyflow", "jax", "numpy"))
    print(f"quad-mj vs peers, one process; {os.cpu_count()} cores; {vers}")
    print(f"scenario: circle r={RADIUS:g} m, {OMEGA:g} rad/s, center {CENTER.tolist()} m, start on it; "
          f"{HZ} Hz physics and control; no wind/disturbance; median of {args.repeat}")
    for line in notes:
        print(line)
    print("\n(a) one vehicle, closed loop: us per physics step, real-time factor; quad-mj/peer = peer us / quad-mj us")
    print_single(single)
    print("\n(b) many vehicles: drone-steps per second; quad-mj/peer = quad-mj rate / peer rate (same vehicle count)")
    print_many(many)
    load1 = os.getloadavg()
    print(f"\nwall {time.perf_counter() - t_start:.0f} s; load average (1 min) {load0[0]:.1f} at start, "
          f"{load1[0]:.1f} at end")


if __name__ == "__main__":
    main()
