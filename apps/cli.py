"""``quad-mj``: the command line. Composes config, simulation, metrics and figures.

Exit codes: 0 success (every flight tracked); 1 a flight was lost or diverged (its log is
still saved; ``--allow-lost`` exits 0 for those), or ``inspect`` judged the airframe unable
to fly; 2 bad input (one line on stderr naming what was wrong and where, nothing written).
"""

from __future__ import annotations

import argparse
import contextlib
import math
import os
import signal
import sys
import warnings
from typing import Any

from quad_mj import _gl
from quad_mj.apps.common import ALLOW_LOST_HELP, Progress, add_gate_args, command_line, finish_gate, gate_spec
from quad_mj.errors import QuadMjError

__all__ = ["main", "ALLOW_LOST_HELP"]

CSV_HELP = ("also write log.csv (one row per sample, for spreadsheets and pandas; about 1.3 s for a 20 s "
            "flight; log.npz always holds the same numbers: quad-mj csv DIR writes it later)")



def _load_cfg(args: argparse.Namespace) -> Any:
    """The config of ``run``, ``compare`` and ``view``: the file, ``--set``, ``--controller``, ``--model``,
    and ``--force`` (model.force)."""
    from quad_mj.api import make_config

    cfg = make_config(args.config, model=getattr(args, "model", None),
                      controller=getattr(args, "controller", None) or None, overrides=list(args.set or []),
                      origin="--set")
    if args.force:
        cfg.model.force = True
    return cfg


def _add_force(p: argparse.ArgumentParser) -> None:
    p.add_argument("--force", action="store_true",
                   help="fly even an airframe inspect judges unable to fly the scenario (same as model.force)")


def _flight(name: str, res: Any, allow_lost: bool) -> Any:
    from quad_mj.checks.gate import Flight

    return Flight(name, res.metrics, res.ok or allow_lost, res.verdict_text)


def cmd_run(args: argparse.Namespace) -> int:
    from quad_mj.analysis.metrics import format_summary
    from quad_mj.analysis.results import RunFolder
    from quad_mj.api import run

    cfg = _load_cfg(args)
    gs = gate_spec(args, _config_checks(cfg))
    folder = RunFolder(args.out, cfg.controller.name, overwrite=args.overwrite)  # claimed (or refused) before flying
    bar = Progress(cfg.controller.name, None if not args.quiet else False)
    try:
        res = run(cfg, out=folder, figures=args.figures, progress=bar, csv=args.csv)
    except BaseException:
        folder.abort()  # refused before flying (a bad model) or interrupted: nothing stays behind
        raise
    finally:
        bar.close()
    print(format_summary({cfg.controller.name: res.metrics}))
    files = ["log.npz", *(["log.csv"] if args.csv else []), "metrics.json", "config.yaml",
             *(["figures"] if args.figures else [])]
    print(f"status: {res.verdict_text}\nwrote {res.folder}/ ({', '.join(files)})")
    ok = finish_gate(args, gs, [_flight(cfg.controller.name, res, args.allow_lost)], res.folder, single=True)
    return 0 if ok else 1


def _config_checks(cfg: Any) -> list[Any]:
    from quad_mj.checks import parse_checks

    return parse_checks(cfg.checks, "checks", aggregates=False)


def cmd_compare(args: argparse.Namespace) -> int:
    from quad_mj.analysis.metrics import format_summary
    from quad_mj.analysis.results import RunFolder
    from quad_mj.api import _controller_names, compare

    base = _load_cfg(args)
    names = _controller_names(args.controllers, "--controllers")  # (the API's errors say 'controllers')
    gs = gate_spec(args, _config_checks(base))
    folder = RunFolder(args.out, "compare")  # claimed (or refused) before flying
    cmd = command_line(args)
    bars: dict[str, Progress] = {}

    def progress(name: str, frac: float) -> None:
        if name not in bars:  # one bar per controller, the previous one ends its line
            for b in bars.values():
                b.close()
            bars[name] = Progress(name, None if not args.quiet else False)
        bars[name](frac)

    try:
        comp = compare(base, controllers=names, out=folder, command=cmd, progress=progress, csv=args.csv)
    except BaseException:
        folder.abort()
        raise
    finally:
        if bars:
            list(bars.values())[-1].close()
    print(format_summary(comp.metrics))
    w = max(len(n) for n in comp.results)
    for n, r in comp.results.items():
        print(f"status: {n:<{w}}  {r.verdict_text}")
    print(f"wrote {comp.folder}/ (report.md, {len(comp.figures)} figures, one folder per controller)")
    flights = [_flight(n, r, args.allow_lost) for n, r in comp.results.items()]
    return 0 if finish_gate(args, gs, flights, comp.folder, figures=comp.figures) else 1


def cmd_csv(args: argparse.Namespace) -> int:
    """``quad-mj csv DIR...``: each folder's log.csv from its log.npz (every folder checked first)."""
    from pathlib import Path

    from quad_mj.analysis.results import LOG_FILE, load_log, save_csv

    dirs = [Path(d) for d in args.dirs]
    for d in dirs:
        if not (d / LOG_FILE).is_file():
            why = (f"not a run folder (no {LOG_FILE})" if d.is_dir()
                   else f"a file, not a run folder (give the folder: {d.parent})" if d.exists() else "no such folder")
            raise QuadMjError(f"{d}: {why}")
    logs = [load_log(d / LOG_FILE) for d in dirs]  # every log read before the first file is written
    for d, log in zip(dirs, logs):
        print(f"wrote {save_csv(log, d)}")
    return 0


def cmd_models(args: argparse.Namespace) -> int:
    import os

    from quad_mj.paths import bundled_models
    from quad_mj.vehicle.airframe import airframe_from_model
    from quad_mj.vehicle.mjcf import load_model

    rows = [("name", "style", "act", "mass kg", "T/W", "hover per thrust actuator", "file")]
    for name, path in bundled_models().items():
        try:
            af = airframe_from_model(load_model(path), str(path))
        except QuadMjError as e:
            rows.append((name, "error", "", "", "", str(e), ""))
            continue
        thrusting = [i for i, r in enumerate(af.rotors) if af.alloc[0, i] != 0]
        h = af.hover_command[thrusting]
        frac = 100 * h / af.hi[thrusting]
        lo_h, hi_h = float(h.min()), float(h.max())
        hover = (f"{lo_h:.4g} N ({frac.min():.0f} %)" if abs(hi_h - lo_h) < 1e-9 * max(1.0, hi_h)
                 else f"{lo_h:.4g}-{hi_h:.4g} N ({frac.min():.0f}-{frac.max():.0f} %)")
        rel = os.path.relpath(path)
        rows.append((name, af.style, str(af.nu), f"{af.mass:.4g}", f"{af.thrust_to_weight:.2f}", hover,
                     rel if not rel.startswith("..") else str(path)))
    widths = [max(len(r[k]) for r in rows if r[1] != "error" or k < 2) for k in range(len(rows[0]))]
    for r in rows:
        if r[1] == "error":
            print(f"{r[0]:<{widths[0]}}  error: {r[5]}")
            continue
        cells = (f"{c:<{w}}" if k in (0, 1, 5, 6) else f"{c:>{w}}" for k, (c, w) in enumerate(zip(r, widths)))
        print("  ".join(cells).rstrip())
    print("(hover: command of each thrust actuator at hover, and its share of the actuator's limit; "
          "`quad-mj inspect NAME` for the details and a verdict)")
    return 0


def _drag_line(model: Any, af: Any) -> str:
    """The airframe's drag coefficients as `quad-mj inspect` prints them (docs/robustness.md)."""
    import mujoco

    from quad_mj.plant.drag import fluid_elements
    from quad_mj.sim.effects import uses_native_fluid
    from quad_mj.vehicle.mjcf import custom_numeric

    k_r = custom_numeric(model, "quad_mj/rotor_drag", af.source)  # (ModelError: not one finite number)
    kr = (f"rotor k_r {k_r:g} s/m (quad_mj/rotor_drag)" if k_r is not None
          else "rotor k_r: none in the MJCF (drag.rotor needs drag.rotor_coef)")
    els = fluid_elements(model, af.body_id)
    geoms = [mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_GEOM, k) or f"geom{k}" for kind, k in els if kind == 0]
    boxes = [mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_BODY, k) or f"body{k}" for kind, k in els if kind == 1]
    body = []
    if geoms:
        body.append(f"ellipsoids {', '.join(geoms)}")
    if boxes:
        body.append(f"inertia boxes of {', '.join(boxes)}")
    if uses_native_fluid(model):
        state = (f"the body drag is on already, in still air (the MJCF's density {model.opt.density:g}, viscosity "
                 f"{model.opt.viscosity:g}); drag.body applies it in the run's wind instead, drag.rotor adds the "
                 "rotors'")
    else:
        state = "off unless drag.body / drag.rotor"
    return f"drag       {kr}; body: MuJoCo's fluid model on {'; '.join(body)} ({state})"


def _contacts_line(model: Any, af: Any) -> str:
    """What the vehicle's geoms can touch (and so whether batched runs share a model)."""
    import mujoco

    from quad_mj.vehicle.groups import lane_coupling

    why = lane_coupling(model, mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, af.body_name))
    if why is None:
        return "contacts   none possible: batched runs share a model (each vehicle flies as alone)"
    return f"contacts   {why}: batched runs fly one vehicle per model (docs/airframes.md)"


def cmd_inspect(args: argparse.Namespace) -> int:
    import numpy as np

    from quad_mj.errors import ConfigError
    from quad_mj.paths import resolve_model
    from quad_mj.vehicle.airframe import MAX_MOTOR_TAU, airframe_from_model
    from quad_mj.vehicle.mjcf import load_model

    path = resolve_model(args.model, "MODEL")
    tau = args.motor_tau
    if not (math.isfinite(tau) and 0 <= tau <= MAX_MOTOR_TAU):
        raise ConfigError(f"--motor-tau: must be a time constant in [0, {MAX_MOTOR_TAU:g}] s (0 = off), got {tau}")
    model = load_model(path, tau, args.motor_dyntype)
    af = airframe_from_model(model, str(path), args.body)
    drag = _drag_line(model, af)  # (before printing: a refused number prints nothing but its error)

    def fmt(a: np.ndarray) -> str:
        a = np.array(a, dtype=float)
        a[np.abs(a) < 1e-12 * np.abs(a).max(initial=0.0)] = 0.0  # rounding dust such as 1e-21
        return np.array2string(a + 0.0, formatter={"float_kind": lambda v: f"{v:11.5g}"}, max_line_width=200)

    print(f"model      {path}\nbody       {af.body_name} (free joint), style: {af.style}, {af.nu} actuators")
    print(f"mass       {af.mass:.6g} kg   weight {af.weight:.5g} N   gravity {af.gravity:.4g} m/s^2")
    print(f"inertia    (kg m^2, about the CoM, body axes)\n{fmt(af.inertia)}")
    print(f"CoM offset {fmt(af.com_offset)} m from the body frame")
    hover = af.hover_command
    w = max(8, *(len(r.name) for r in af.rotors))
    print(f"\n{'actuator':<{w}} {'x':>8} {'y':>8} {'z':>8} {'yaw/u':>9} {'spin':>5} {'lo':>8} {'hi':>8} "
          f"{'hover':>8} {'%':>4}")
    for r, h in zip(af.rotors, hover):
        x, y, z = r.position
        spin = {1: "ccw", -1: "cw", 0: "-"}[r.spin] if r.yaw_per_newton != 0 and r.axis.any() else "-"
        pct = f"{100 * h / r.hi:4.0f}" if r.hi > 0 and r.axis.any() else "   -"
        print(f"{r.name:<{w}} {x:8.4f} {y:8.4f} {z:8.4f} {r.yaw_per_newton:9.5g} {spin:>5} {r.lo:8.4g} {r.hi:8.4g} "
              f"{h:8.4g} {pct}")
    print("(position: of the actuator's site relative to the CoM, m; yaw/u: yaw torque per unit command; "
          "hover: least-norm hover command)")
    if any(r.tau > 0 for r in af.rotors):
        dyn = sorted({r.dyntype for r in af.rotors if r.tau > 0})
        print(f"motor tau  {fmt(af.motor_tau)} s per actuator, first-order lag (dyntype {', '.join(dyn)}; 0: none)")
    else:
        print("motor tau  0 s: ideal actuators (the force is the command at once; plant.motor_tau adds a lag)")
    print(drag)
    print(_contacts_line(model, af))
    print(f"\nallocation (wrench = A @ u; rows U_t N, tau_x, tau_y, tau_z N m)\n{fmt(af.alloc)}")

    au = af.authority()
    tw = au.thrust_to_weight
    print(f"\nthrust-to-weight {tw:.3f}   max collective thrust {af.max_thrust:.4g} N")
    for k, name in enumerate(("roll", "pitch", "yaw")):
        print(f"{name:<6} authority at hover: {au.torque[k]:.4g} N m ({au.accel[k]:.4g} rad/s^2)")
    print(f"headroom per thrust actuator from hover: +{au.headroom_up:.4g} / -{au.headroom_down:.4g}; "
          f"mid-range lift {au.midrange_lift:.3g} x weight")
    tilt = np.degrees(np.arccos(min(1.0, 1.0 / tw)))
    print(f"largest tilt holding altitude: {tilt:.1f} deg")
    from quad_mj.config import load_config
    from quad_mj.controllers.cascade import authority_tilt_limit

    ccfg = load_config().controller
    lim = authority_tilt_limit(af, ccfg.attitude, ccfg.limits.max_tilt_deg, ccfg.limits.hold_collective)
    print(f"tilt limit the cascade will use: {lim:.1f} deg (config {ccfg.limits.max_tilt_deg:g}; "
          "from the roll/pitch authority, docs/airframes.md)")
    from quad_mj.controllers.lag import crossover, lag_plan
    from quad_mj.vehicle.mixer import HOLD_LIFT, holds_collective

    tau_max = float(af.motor_tau.max(initial=0.0))
    plan = lag_plan(tau_max, ccfg.actuators.delay or 0.0, ccfg.position, ccfg.attitude, ccfg.actuators)
    pg, ag = ccfg.position, ccfg.attitude
    w_att, w_pos = crossover(ag.lam, ag.lam * ag.alpha), crossover(pg.lam, pg.lam * pg.alpha)
    if plan.active:
        print(f"actuator rule: motor tau {1000 * tau_max:.1f} ms: attitude crossover {plan.attitude.w_used:.3g} rad/s "
              f"(gains x {plan.attitude.k:.3g}; {plan.attitude.w_paper:.3g} with the paper's gains and the "
              f"layers), x/y {plan.xy.w_used:.3g}, z {plan.z.w_used:.3g} rad/s (x {plan.z.k:.3g}); "
              f"{ccfg.actuators.phase_margin_deg:g} deg phase margin (docs/airframes.md, 'The actuator rule')")
    else:
        print(f"actuator rule: ideal motors: the paper's gains (attitude crossover {w_att:.3g} rad/s, "
              f"position {w_pos:.3g} rad/s)")
    print("mixer: " + (f"holds the collective (mid-range lift {au.midrange_lift:.3g} >= {HOLD_LIFT:g} weights)"
                       if holds_collective(af) else
                       f"may raise the collective for roll/pitch (mid-range lift {au.midrange_lift:.3g} "
                       f"< {HOLD_LIFT:g})"))
    _print_options(model)

    from quad_mj.vehicle.flyability import judge

    v = judge(af)
    print("\nchecks against the default scenario (configs/paper.yaml; thresholds: docs/airframes.md):")
    for c in v.checks:
        mark = {"ok": "ok  ", "warn": "warn", "fail": "FAIL"}[c.level]
        print(f"  [{mark}] {c.label}" + ("" if c.level == "ok" else f": {c.requirement}"))
    print(f"verdict: {v.summary()}" + ("; run it to see" if v.level == "marginal" else ""))
    return 1 if v.level == "unable" else 0


def _print_options(model: Any) -> None:
    """The MJCF's <option> values: which quad-mj overrides and which it keeps (docs/airframes.md)."""
    import mujoco

    o = model.opt
    integ = mujoco.mjtIntegrator(int(o.integrator)).name.removeprefix("mjINT_").lower()
    print("\nthe model's <option> (quad-mj overrides the first two, keeps the rest):")
    print(f"  timestep   {o.timestep:g} s    -> replaced by 1 / sim.physics_hz")
    print(f"  integrator {integ:<10} -> replaced by sim.integrator (unless 'model')")
    print(f"  gravity    {' '.join(f'{v:g}' for v in o.gravity)} m/s^2 (kept)")
    print(f"  density    {o.density:g} kg/m^3, viscosity {o.viscosity:g} Pa s (kept: MuJoCo's fluid drag"
          + (" acts on this vehicle)" if o.density > 0 or o.viscosity > 0 else ", off here)"))
    print(f"  wind       {' '.join(f'{v:g}' for v in o.wind)} m/s (kept)")


def cmd_view(args: argparse.Namespace) -> int:
    """``quad-mj view``: address, config and model are checked before the server starts."""
    from quad_mj.serving import check_address, exposure_warning

    loopback = check_address(args.host, args.port)
    cfg = _load_cfg(args)
    from quad_mj.api import check_flyable
    from quad_mj.sim.simulation import Simulation

    vehicle = check_flyable(cfg)  # as run says it: an unable airframe refused (unless --force), start contacts
    Simulation(cfg, vehicle=vehicle)  # the airframe and the controller load (ModelError, ConfigError) before any server
    if not loopback:
        print(exposure_warning(args.host, args.port), file=sys.stderr, flush=True)
    from quad_mj.apps.viewer import serve

    serve(cfg, host=args.host, port=args.port, checked=True)
    return 0


def _int_or_text(text: str) -> int | str:
    """``--port``'s value as an int, or as given when it is not one (refused by the command, in one line)."""
    try:
        return int(text)
    except ValueError:
        return text


def cmd_warmup(args: argparse.Namespace) -> int:
    """``quad-mj warmup``: compile ahead what the given configs (or, with --all, any run) will use."""
    from quad_mj.warmup import all_steps, steps_of, warm

    steps = [s for src in args.configs for s in steps_of(src)]
    if args.all:
        steps += all_steps()
    elif not args.configs:
        steps = steps_of("paper")
    n, cached, secs = warm(steps, report=lambda line: print(line, flush=True))
    print(f"warmup: {n} step(s) compiled in {secs:.1f} s, {cached} cached already")
    return 0


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="quad-mj", description=__doc__.splitlines()[0])
    sub = p.add_subparsers(dest="cmd", required=True)

    def common(sp: argparse.ArgumentParser) -> None:
        sp.add_argument("config", nargs="?", default=None,
                        help="YAML config file or bundled name (default: the paper's scenario, paper.yaml)")
        sp.add_argument("--set", action="append", metavar="KEY=VALUE", help="override a config key (repeatable)")
        sp.add_argument("--model", help="airframe: bundled name or MJCF path (same as --set model.path=...)")

    r = sub.add_parser("run", help="one headless run: log.npz, metrics.json, config.yaml (--csv: and log.csv)")
    common(r)
    r.add_argument("--controller", help="controller name (gftsm_rbf, gftsm, pid, se3, or your own)")
    r.add_argument("--out", help="output folder (default: runs/<timestamp>-<controller>)")
    r.add_argument("--figures", action="store_true", help="also write the single-run figures")
    r.add_argument("--csv", action="store_true", help=CSV_HELP)
    r.add_argument("--overwrite", action="store_true",
                   help="replace the run folder at --out (only one quad-mj wrote), once the new results are written")
    r.add_argument("--quiet", action="store_true", help="no progress bar")
    _add_force(r)
    r.add_argument("--allow-lost", action="store_true", help=ALLOW_LOST_HELP)
    add_gate_args(r)
    r.set_defaults(fn=cmd_run)

    c = sub.add_parser("compare", help="controllers on one scenario: the paper's Figures 5-10 and report.md")
    common(c)
    c.add_argument("--controllers", default="gftsm_rbf,gftsm",
                   help="comma-separated registered names, e.g. gftsm_rbf,gftsm,pid,se3 (default: gftsm_rbf,gftsm)")
    c.add_argument("--out", help="output folder (default: runs/<timestamp>-compare)")
    c.add_argument("--csv", action="store_true", help=CSV_HELP)
    c.add_argument("--quiet", action="store_true")
    _add_force(c)
    c.add_argument("--allow-lost", action="store_true", help=ALLOW_LOST_HELP)
    add_gate_args(c)
    c.set_defaults(fn=cmd_compare, controller=None)

    x = sub.add_parser("csv", help="write log.csv beside log.npz in saved run folders",
                       description="Write DIR/log.csv from DIR/log.npz (the same numbers, 17 significant digits) "
                                   "for each run folder (quad-mj run, compare's per-controller folders, a sweep's "
                                   "runs/<run_id>/).")
    x.add_argument("dirs", nargs="+", metavar="DIR", help="a run folder holding log.npz")
    x.set_defaults(fn=cmd_csv)

    m = sub.add_parser("models", help="list the bundled airframes")
    m.set_defaults(fn=cmd_models)

    i = sub.add_parser("inspect", help="what quad-mj derives from an MJCF airframe")
    i.add_argument("model", help="bundled name or MJCF path")
    i.add_argument("--body", help="name of the free-jointed body (if there are several)")
    i.add_argument("--motor-tau", type=float, default=0.0, metavar="S",
                   help="give every actuator this motor time constant, s, as plant.motor_tau does (0: the MJCF's own)")
    i.add_argument("--motor-dyntype", choices=("filterexact", "filter"), default="filterexact",
                   help="how MuJoCo integrates that lag (as plant.motor_dyntype)")
    i.set_defaults(fn=cmd_inspect)
    i.epilog = "exit code 1 when the verdict is 'unable to fly'"

    v = sub.add_parser("view", help="live browser viewer (viser)")
    common(v)
    v.add_argument("--controller", help="controller name")
    v.add_argument("--host", default="127.0.0.1", help="bind address (0.0.0.0 to view from another machine)")
    v.add_argument("--port", type=_int_or_text, default=8080)  # not an int: check_address says so in one line
    _add_force(v)
    v.set_defaults(fn=cmd_view)

    w = sub.add_parser("warmup", help="compile ahead what runs will use (first runs then load machine code)",
                       description="Compile and cache the closed loops that CONFIGs (configs or sweep files) "
                                   "use; --all: every built-in controller with every effect (docs/speed.md).")
    w.add_argument("configs", nargs="*", metavar="CONFIG", help="config or sweep file (default: paper)")
    w.add_argument("--all", action="store_true", help="every step quad-mj's own controllers can need (16)")
    w.set_defaults(fn=cmd_warmup)

    from quad_mj.apps.sweep_cli import add_commands

    add_commands(sub)  # sweep, sweep-plot
    from quad_mj.firmware.cli import add_commands as add_firmware

    add_firmware(sub)  # firmware build
    return p


class Terminated(KeyboardInterrupt):
    """SIGTERM, raised in the main thread like Ctrl-C so that the same clean-up runs."""


def _on_sigterm(signum: int, frame: Any) -> None:
    raise Terminated()


def _show_warning(message: Warning | str, category: type[Warning], *args: Any, **kw: Any) -> None:
    """quad-mj's own warnings as ``quad-mj: warning: ...`` lines on stderr (others as Python prints them)."""
    from quad_mj.errors import QuadMjWarning

    if issubclass(category, QuadMjWarning):
        print(f"quad-mj: warning: {message}", file=sys.stderr, flush=True)
    else:
        _PY_SHOW(message, category, *args, **kw)


_PY_SHOW = warnings.showwarning


def _capped(msg: str, limit: int = 1000) -> str:
    """An error line of at most about ``limit`` characters (a 100 KB value is not echoed whole)."""
    return msg if len(msg) <= limit else f"{msg[: limit - 300]} ... ({len(msg) - limit + 100} characters) ... " \
        f"{msg[-200:]}"


def _signal_in(e: BaseException) -> KeyboardInterrupt | None:
    """The SIGTERM (:class:`Terminated`) or Ctrl-C behind ``e`` (its causes and contexts), if any."""
    seen: set[int] = set()
    cur: BaseException | None = e
    while cur is not None and id(cur) not in seen:
        if isinstance(cur, KeyboardInterrupt):
            return cur
        seen.add(id(cur))
        cur = cur.__cause__ or cur.__context__
    return None


def _interrupted(e: KeyboardInterrupt) -> int:
    """The one line and exit code of a SIGTERM (143) or a Ctrl-C (130)."""
    note = f": {e.args[0]}" if e.args else ""
    if isinstance(e, Terminated):
        print(f"quad-mj: terminated (SIGTERM){note}", file=sys.stderr)
        return 128 + signal.SIGTERM
    print(f"quad-mj: interrupted{note}", file=sys.stderr)
    return 130


def main(argv: list[str] | None = None) -> int:
    """The ``quad-mj`` command; returns the exit code (SIGTERM: 143, Ctrl-C: 130, one line each).

    As the process's entry (``argv`` None: the console script, ``python -m``), every command ends
    the process with its code once its work is done, without the interpreter's teardown
    (:func:`_end_process`). ``view`` skips the exit handlers too: the viewer leaves daemon threads
    (the web server's event loop, the sim loop) in C extensions, and meeting the shutdown there
    crashed one signalled viewer in CI (SIGSEGV after its one line)."""
    args = _parser().parse_args(argv)
    code = _main(args, argv)
    if argv is None:
        _end_process(code, exit_handlers=args.fn is not cmd_view)
    return code


def _end_process(code: int, exit_handlers: bool = True) -> None:
    """End this process with ``code`` as the interpreter's shutdown would, but without its teardown:
    wait for the threads that are not daemons, run the exit handlers (``atexit``: a pool's, Ray's, a
    user's; unless ``exit_handlers`` is False), flush stdout and stderr, then ``os._exit``. The
    teardown frees every module and library one by one (LLVM's among them): 0.17-0.25 s of every
    command here, a sixth of a warm ``quad-mj run``, for memory the OS takes back at once."""
    import threading

    if exit_handlers:
        for t in threading.enumerate():
            if t is not threading.main_thread() and not t.daemon:
                t.join()
        import atexit

        atexit._run_exitfuncs()  # (CPython's own call at shutdown; each handler's error is printed, as then)
    for f in (sys.stdout, sys.stderr):
        with contextlib.suppress(OSError, ValueError):  # (a closed pipe: nothing more to say)
            f.flush()
    os._exit(code)


def _main(args: argparse.Namespace, argv: list[str] | None) -> int:
    """:func:`main` after the arguments are parsed."""
    args.argv = list(sys.argv[1:] if argv is None else argv)  # for report.md's Command line
    # no command draws with MuJoCo's OpenGL (figures: matplotlib; the viewer: the browser): skip loading
    # its GL libraries on import (GLFW, or PyOpenGL's EGL, 0.1-0.2 s, which `import quad_mj` chose on a
    # machine without a display); a MUJOCO_GL the user set is kept
    if _gl.CHOSEN is not None and os.environ.get("MUJOCO_GL") == _gl.CHOSEN and "mujoco" not in sys.modules:
        os.environ["MUJOCO_GL"] = "disable"  # quad-mj's own headless pick, not the user's
    os.environ.setdefault("MUJOCO_GL", "disable")
    warnings.showwarning = _show_warning
    prev = None
    try:
        prev = signal.signal(signal.SIGTERM, _on_sigterm)
    except ValueError:  # not the main thread (tests calling main from a thread)
        pass
    from quad_mj.notices import listen

    try:
        with listen(lambda msg: print(f"quad-mj: {msg}", file=sys.stderr, flush=True)):
            return int(args.fn(args))
    except QuadMjError as e:
        print(f"quad-mj: error: {_capped(str(e))}", file=sys.stderr)
        return 2
    except BrokenPipeError:  # `quad-mj models | head -1`: the reader left; say nothing more
        with contextlib.suppress(OSError):
            os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 128 + signal.SIGPIPE
    except OSError as e:  # what the checks before it did not foresee (a name too long, a folder where a file goes)
        where = f"{e.filename}: " if e.filename else ""
        print(f"quad-mj: error: {where}{e.strerror or e}", file=sys.stderr)
        return 2
    except (Terminated, KeyboardInterrupt) as e:
        return _interrupted(e)
    except ImportError as e:  # a signal while an extension module initialised (mujoco): it raises ImportError
        stop = _signal_in(e)
        if stop is None:
            raise
        return _interrupted(stop)
    finally:
        if prev is not None:
            signal.signal(signal.SIGTERM, prev)


if __name__ == "__main__":
    sys.exit(main())
