"""``quad-mj``: the command line. Composes config, simulation, metrics and figures.

Exit codes: 0 success; 1 a run diverged (its log is still saved); 2 bad input (one
line on stderr naming what was wrong and where, nothing written).
"""

from __future__ import annotations

import argparse
import datetime as _dt
import sys
import time
from pathlib import Path
from typing import Any

from quad_mj.errors import QuadMjError

__all__ = ["main"]


class _Progress:
    """A one-line progress bar on a terminal, shown only for work that takes over a second."""

    def __init__(self, label: str, enabled: bool | None = None) -> None:
        self.label = label
        self.enabled = sys.stderr.isatty() if enabled is None else enabled
        self.t0 = time.perf_counter()
        self.shown = False

    def __call__(self, frac: float) -> None:
        if not self.enabled:
            return
        el = time.perf_counter() - self.t0
        if el < 1.0 and not self.shown:
            return
        self.shown = True
        n = int(30 * frac)
        eta = el / frac * (1 - frac) if frac > 0 else 0.0
        sys.stderr.write(f"\r{self.label} [{'#' * n}{'.' * (30 - n)}] {100 * frac:5.1f}%  eta {eta:4.1f}s")
        sys.stderr.flush()

    def close(self) -> None:
        if self.shown:
            sys.stderr.write("\n")


def _load_cfg(args: argparse.Namespace) -> Any:
    from quad_mj.api import make_config

    return make_config(args.config, model=getattr(args, "model", None),
                       controller=getattr(args, "controller", None) or None, overrides=list(args.set or []))


def _out_dir(arg: str | None, tag: str) -> Path:
    if arg:
        return Path(arg)
    stamp = _dt.datetime.now().strftime("%Y%m%d-%H%M%S")
    return Path("runs") / f"{stamp}-{tag}"


def cmd_run(args: argparse.Namespace) -> int:
    from quad_mj.api import run
    from quad_mj.metrics import format_summary

    cfg = _load_cfg(args)
    out = _out_dir(args.out, cfg.controller.name)
    bar = _Progress(cfg.controller.name, None if not args.quiet else False)
    try:
        res = run(cfg, out=out, figures=args.figures, progress=bar)
    finally:
        bar.close()
    print(format_summary({cfg.controller.name: res.metrics}))
    print(f"status: {res.status}\nwrote {out}/ (log.npz, log.csv, metrics.json, config.yaml)")
    return 0 if res.completed else 1


def cmd_compare(args: argparse.Namespace) -> int:
    from quad_mj.api import compare
    from quad_mj.metrics import format_summary

    base = _load_cfg(args)
    out = _out_dir(args.out, "compare")
    cmd = "quad-mj " + " ".join(sys.argv[1:]) if sys.argv and "quad-mj" in sys.argv[0] else "quad-mj compare"
    bars: dict[str, _Progress] = {}

    def progress(name: str, frac: float) -> None:
        if name not in bars:  # one bar per controller, the previous one ends its line
            for b in bars.values():
                b.close()
            bars[name] = _Progress(name, None if not args.quiet else False)
        bars[name](frac)

    try:
        comp = compare(base, controllers=args.controllers, out=out, command=cmd, progress=progress)
    finally:
        if bars:
            list(bars.values())[-1].close()
    print(format_summary(comp.metrics))
    print(f"wrote {out}/ (report.md, {len(comp.figures)} figures, one folder per controller)")
    return 0 if comp.completed else 1


def cmd_models(args: argparse.Namespace) -> int:
    import os

    from quad_mj.airframe import airframe_from_model, load_model
    from quad_mj.paths import bundled_models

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


def cmd_inspect(args: argparse.Namespace) -> int:
    import numpy as np

    from quad_mj.airframe import airframe_from_model, load_model
    from quad_mj.paths import resolve_model

    path = resolve_model(args.model, "MODEL")
    af = airframe_from_model(load_model(path), str(path), args.body)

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
    print(f"\nallocation (wrench = A @ u; rows U_t N, tau_x, tau_y, tau_z N m)\n{fmt(af.alloc)}")

    # authority at hover: the largest torque about each axis the actuators give from the hover
    # command (along the mixer's pseudo-inverse direction, the other wrench components unchanged)
    head_lo, head_hi = hover - af.lo, af.hi - hover
    pinv = np.linalg.pinv(af.alloc)
    auth = {}
    for k, name in ((1, "roll"), (2, "pitch"), (3, "yaw")):
        col = pinv[:, k]
        with np.errstate(divide="ignore", invalid="ignore"):
            lim = np.min(np.where(col > 1e-12, head_hi / col, np.where(col < -1e-12, head_lo / -col, np.inf)))
        auth[name] = (float(lim), float(lim / af.inertia[k - 1, k - 1]))
    tw = af.thrust_to_weight
    print(f"\nthrust-to-weight {tw:.3f}   max collective thrust {af.max_thrust:.4g} N")
    for name, (lim, acc) in auth.items():
        print(f"{name:<6} authority at hover: {lim:.4g} N m ({acc:.4g} rad/s^2)")
    tilt = np.degrees(np.arccos(min(1.0, 1.0 / tw)))
    print(f"largest tilt holding altitude: {tilt:.1f} deg")

    # What the default scenario (configs/paper.yaml: helix, the paper's gains, disturbances, mass
    # drop) needs, from measurements on the bundled airframes and variants of them: with the
    # paper's gains the start of the helix asks for ~0.45 rad of pitch at once; vehicles with less
    # than ~75 rad/s^2 of roll/pitch authority at hover saturate long enough that, below 40-65
    # rad/s^2, the loops can lock into a saturated limit cycle (a hexacopter at 40 rad/s^2 did,
    # the paper's quad with 52 did not). Yaw: the helix plus the disturbance need ~0.33 rad/s^2,
    # yaw was lost at 1 rad/s^2 and held at 2. T/W: 35 deg of tilt at 90 % of the maximum thrust
    # needs 1.36, plus a margin for climbing and the disturbances.
    rp = min(auth["roll"][1], auth["pitch"][1])
    checks = [  # (label, ok, marginal, requirement)
        (f"thrust-to-weight {tw:.2f}", tw >= 1.5, tw >= 1.36,
         "needs >= 1.5 (1.36 holds 35 deg of tilt at 90 % thrust)"),
        (f"roll/pitch authority {rp:.3g} rad/s^2", rp >= 75, rp >= 40,
         "needs >= 75 rad/s^2 for the paper's gains (40-75: may lock into a saturated limit cycle)"),
        (f"yaw authority {auth['yaw'][1]:.3g} rad/s^2", auth["yaw"][1] >= 3, auth["yaw"][1] >= 1.5,
         "needs >= 3 rad/s^2 (the scenario peaks at 0.33 rad/s^2; yaw tracking is lost near 1)"),
    ]
    print("\nchecks against the default scenario (configs/paper.yaml):")
    for label, ok, marginal, req in checks:
        mark = "ok  " if ok else ("warn" if marginal else "FAIL")
        print(f"  [{mark}] {label}" + ("" if ok else f": {req}"))
    failed = [c[0] for c in checks if not c[2]]
    warned = [c[0] for c in checks if c[2] and not c[1]]
    if failed:
        print(f"verdict: unlikely to fly the default scenario ({'; '.join(failed)})")
    elif warned:
        print(f"verdict: marginal for the default scenario ({'; '.join(warned)}); run it to see")
    else:
        print("verdict: can fly the default scenario")
    return 0


def cmd_view(args: argparse.Namespace) -> int:
    from quad_mj.apps.viewer import serve

    cfg = _load_cfg(args)
    serve(cfg, host=args.host, port=args.port)
    return 0


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="quad-mj", description=__doc__.splitlines()[0])
    sub = p.add_subparsers(dest="cmd", required=True)

    def common(sp: argparse.ArgumentParser) -> None:
        sp.add_argument("config", nargs="?", default=None,
                        help="YAML config file or bundled name (default: the paper's scenario, paper.yaml)")
        sp.add_argument("--set", action="append", metavar="KEY=VALUE", help="override a config key (repeatable)")
        sp.add_argument("--model", help="airframe: bundled name or MJCF path (same as --set model.path=...)")

    r = sub.add_parser("run", help="one headless run: log.npz, log.csv, metrics.json, config.yaml")
    common(r)
    r.add_argument("--controller", help="controller name (gftsm_rbf, gftsm, or your own)")
    r.add_argument("--out", help="output folder (default: runs/<timestamp>-<controller>)")
    r.add_argument("--figures", action="store_true", help="also write the single-run figures")
    r.add_argument("--quiet", action="store_true", help="no progress bar")
    r.set_defaults(fn=cmd_run)

    c = sub.add_parser("compare", help="both controllers on one scenario: the paper's Figures 5-10 and report.md")
    common(c)
    c.add_argument("--controllers", default="gftsm_rbf,gftsm", help="comma-separated (default: gftsm_rbf,gftsm)")
    c.add_argument("--out", help="output folder (default: runs/<timestamp>-compare)")
    c.add_argument("--quiet", action="store_true")
    c.set_defaults(fn=cmd_compare, controller=None)

    m = sub.add_parser("models", help="list the bundled airframes")
    m.set_defaults(fn=cmd_models)

    i = sub.add_parser("inspect", help="what quad-mj derives from an MJCF airframe")
    i.add_argument("model", help="bundled name or MJCF path")
    i.add_argument("--body", help="name of the free-jointed body (if there are several)")
    i.set_defaults(fn=cmd_inspect)

    v = sub.add_parser("view", help="live browser viewer (viser)")
    common(v)
    v.add_argument("--controller", help="controller name")
    v.add_argument("--host", default="127.0.0.1", help="bind address (0.0.0.0 to view from another machine)")
    v.add_argument("--port", type=int, default=8080)
    v.set_defaults(fn=cmd_view)

    from quad_mj.apps.sweep_cli import add_commands

    add_commands(sub)  # sweep, sweep-plot
    return p


def main(argv: list[str] | None = None) -> int:
    args = _parser().parse_args(argv)
    try:
        return int(args.fn(args))
    except QuadMjError as e:
        print(f"quad-mj: error: {e}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("quad-mj: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
