"""What the live viewer costs the simulation loop, and what a client receives.

Measured in one process, alternating rounds so the machine's other load hits both:

* **headless**: ``Simulation(cfg).run()`` (as ``quad-mj run``), real-time factor;
* **viewer + client**: :class:`~quad_mj.apps.viewer.ViewerApp` at speed ``max`` with a
  connected client, real-time factor of the same flight, and the rate of scene updates
  (frames carrying the vehicle pose) the client receives.

Clients: ``websocket`` (a raw viser-protocol client in another process: the
server-side cost alone), ``browser`` (headless Debian chromium through Playwright: also pays for
rendering on the same CPU), or ``both`` (default; ``browser`` is skipped when chromium
or Playwright is missing). Targets: viewer RTF >= 0.8 x headless RTF, >= 30 updates/s.

``--soak``: 10 minutes of sim time at full speed (the run looping at its end) with a
client connected, printing the peak RSS and the scene-node count; not run in CI.

    python benchmarks/bench_viewer.py [--config PATH] [--duration S] [--rounds N] [--client both|websocket|browser]
    python benchmarks/bench_viewer.py --soak [--soak-minutes 10]
"""

from __future__ import annotations

import argparse
import math
import multiprocessing
import os
import resource
import shutil
import statistics
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import msgspec
import viser
import zstandard

from quad_mj.apps.viewer import ViewerApp
from quad_mj.config import Config, load_config
from quad_mj.sim.simulation import Simulation

CHROMIUM = "/usr/bin/chromium"
CHROMIUM_ARGS = ["--no-sandbox", "--disable-gpu", "--use-gl=swiftshader", "--enable-unsafe-swiftshader",
                 "--disable-background-networking", "--disable-component-update", "--disable-sync",
                 "--no-first-run"]
POSE_NODE = "/vehicles/0"


def decode_frame(raw: bytes, dz: zstandard.ZstdDecompressor) -> list[dict[str, Any]]:
    """The messages of one viser websocket frame (see viser.infra._infra._message_producer)."""
    n = int.from_bytes(raw[:8], "little")
    c = int.from_bytes(raw[8:16], "little")
    return msgspec.msgpack.decode(dz.decompress(raw[16 : 16 + c], max_output_size=n))["messages"]


def is_pose_update(messages: list[dict[str, Any]]) -> bool:
    return any(m.get("type") == "SetPositionMessage" and m.get("name") == POSE_NODE for m in messages)


class PoseCounter:
    """Counts received frames that carry a vehicle-pose update (thread-safe enough: one writer)."""

    def __init__(self) -> None:
        self.frames = 0
        self.pose_frames = 0
        self._dz = zstandard.ZstdDecompressor()

    def feed(self, raw: bytes) -> None:
        self.frames += 1
        if is_pose_update(decode_frame(raw, self._dz)):
            self.pose_frames += 1


def _ws_client_main(port: int, pose_frames: Any, connected: Any, stop: Any) -> None:
    """Child process: a raw viser-protocol client that only receives and counts."""
    from websockets.sync.client import connect

    counter = PoseCounter()
    with connect(f"ws://127.0.0.1:{port}", subprotocols=[f"viser-v{viser.__version__}"], max_size=None) as ws:
        connected.set()
        while not stop.is_set():
            try:
                raw = ws.recv(timeout=0.2)
            except TimeoutError:
                continue
            except Exception:  # closed
                return
            if isinstance(raw, bytes):
                counter.feed(raw)
                pose_frames.value = counter.pose_frames


class _Count:
    def __init__(self, value: Any) -> None:
        self._v = value

    @property
    def pose_frames(self) -> int:
        return int(self._v.value)


class WebsocketClient:
    """A raw viser-protocol client in a separate process (as a real client would be):
    receives and decodes every frame, never renders."""

    def __init__(self, port: int) -> None:
        ctx = multiprocessing.get_context("spawn")
        self._count = ctx.Value("q", 0)
        self._stop = ctx.Event()
        connected = ctx.Event()
        self._proc = ctx.Process(target=_ws_client_main, args=(port, self._count, connected, self._stop),
                                 daemon=True)
        self._proc.start()
        if not connected.wait(30):
            raise RuntimeError("websocket client did not connect")
        self.counter = _Count(self._count)

    def close(self) -> None:
        self._stop.set()
        self._proc.join(5)
        if self._proc.is_alive():
            self._proc.terminate()


class BrowserClient:
    """Headless chromium showing the viewer; counts pose frames from the page's websocket."""

    def __init__(self, port: int) -> None:
        from playwright.sync_api import sync_playwright

        self.counter = PoseCounter()
        self._pw = sync_playwright().start()
        self._browser = self._pw.chromium.launch(executable_path=CHROMIUM, args=CHROMIUM_ARGS, headless=True)
        self.page = self._browser.new_page(viewport={"width": 1280, "height": 800})
        self.page.on("websocket", lambda ws: ws.on("framereceived", self._frame))
        self.page.goto(f"http://127.0.0.1:{port}/")
        self.page.wait_for_selector("canvas", timeout=30_000)

    def _frame(self, payload: bytes | str) -> None:
        if isinstance(payload, bytes):
            self.counter.feed(payload)

    def pump(self, seconds: float) -> None:
        """Let Playwright deliver events (its sync API only does so inside calls)."""
        self.page.wait_for_timeout(int(1000 * seconds))

    def close(self) -> None:
        self._browser.close()
        self._pw.stop()


def have_browser() -> bool:
    try:
        import playwright.sync_api  # noqa: F401
    except ImportError:
        return False
    return Path(CHROMIUM).exists() or shutil.which("chromium") is not None


def headless_rtf(cfg: Config) -> tuple[float, float]:
    """(sim s per wall s, sim s per CPU s of this process) of ``Simulation(cfg).run()``."""
    sim = Simulation(cfg)
    t0, c0 = time.perf_counter(), time.process_time()
    sim.run()
    return sim.time / (time.perf_counter() - t0), sim.time / (time.process_time() - c0)


def children_cpu() -> float:
    """CPU seconds used so far by this process's child processes (the browser), 0 without psutil."""
    try:
        import psutil
    except ImportError:
        return 0.0
    total = 0.0
    for c in psutil.Process().children(recursive=True):
        try:
            t = c.cpu_times()
            total += t.user + t.system
        except psutil.Error:
            continue
    return total


def viewer_rtf(cfg: Config, client: str) -> tuple[float, float, float, float]:
    """(sim s per wall s, sim s per CPU s of this process (all its threads: sim loop, viser),
    pose updates per wall second received, client CPU cores busy) of one viewer flight at max speed."""
    app = ViewerApp(cfg, port=0, speed=math.inf, paused=True)
    app.start()
    c: WebsocketClient | BrowserClient = WebsocketClient(app.port) if client == "websocket" else BrowserClient(app.port)
    pump: Callable[[float], None] = c.pump if isinstance(c, BrowserClient) else time.sleep
    try:
        deadline = time.perf_counter() + 30
        while not app.server.get_clients() and isinstance(c, BrowserClient) and time.perf_counter() < deadline:
            pump(0.1)
        pump(0.5)  # initial scene delivered
        app.reset().result(10)
        p0, w0, cpu0, own0 = c.counter.pose_frames, time.perf_counter(), children_cpu(), time.process_time()
        app.resume().result(10)
        while not app.sims[0].done:
            pump(0.05)
        wall = time.perf_counter() - w0
        own = time.process_time() - own0
        rtf = app.sims[0].time / wall
        cores = (children_cpu() - cpu0) / wall
        pump(0.3)  # frames in flight
        rate = (c.counter.pose_frames - p0) / wall
        return rtf, app.sims[0].time / own, rate, cores
    finally:
        c.close()
        app.stop()


def bench(cfg: Config, rounds: int, clients: list[str]) -> None:
    """Rounds of (headless, viewer + each client), in alternating order. Reported: medians
    over rounds of the per-round ratios, of wall-clock RTF (what you see; at the mercy of
    the machine's other load) and of CPU RTF (sim s per CPU s of this process, all threads:
    the viewer's own cost, robust to other load)."""
    print(f"flight: {cfg.trajectory.kind}, {cfg.controller.name}, {cfg.sim.duration:g} s sim, "
          f"{cfg.sim.physics_hz:g} Hz physics; {rounds} rounds; {os.cpu_count()} CPUs, "
          f"load average {os.getloadavg()[0]:.1f}")
    headless_rtf(load_config(data=cfg.to_dict(), overrides=[("sim.duration", 0.5)]))  # warm-up (numba, imports)
    res: dict[str, list[tuple[float, ...]]] = {cl: [] for cl in clients}
    heads: list[tuple[float, float]] = []
    for r in range(rounds):
        order = ["headless", *clients] if r % 2 == 0 else [*clients, "headless"]
        got: dict[str, tuple[float, ...]] = {}
        for what in order:
            got[what] = headless_rtf(cfg) if what == "headless" else viewer_rtf(cfg, what)
        h, hc = got["headless"]
        heads.append((h, hc))
        line = f"  round {r + 1}: headless RTF {h:6.1f} (CPU {hc:6.1f})"
        for cl in clients:
            v, vc, rate, cores = got[cl]
            res[cl].append((v / h, vc / hc, v, vc, rate, cores))
            line += (f" | viewer+{cl} RTF {v:6.1f} ({v / h:4.2f}x), CPU {vc:6.1f} ({vc / hc:4.2f}x), "
                     f"{rate:4.1f} updates/s")
        print(line, flush=True)

    def med(xs: list[tuple[float, ...]], i: int) -> float:
        return statistics.median(x[i] for x in xs)

    print(f"headless:            RTF {med(heads, 0):7.1f}   CPU RTF {med(heads, 1):7.1f}   (medians)")
    for cl in clients:
        xs = res[cl]
        wall_ratio, cpu_ratio, rate, cores = med(xs, 0), med(xs, 1), med(xs, 4), med(xs, 5)
        ok = "ok" if 1.0 - cpu_ratio <= 0.20 and rate >= 30 else "MISSED"
        print(f"viewer + {cl:<10} RTF {med(xs, 2):7.1f}   CPU RTF {med(xs, 3):7.1f}   ratio wall {wall_ratio:5.3f}, "
              f"CPU {cpu_ratio:5.3f} (cost {100 * (1 - cpu_ratio):4.1f} %, target <= 20 %)   client receives "
              f"{rate:4.1f} scene updates/s (target >= 30)  [{ok}]"
              + (f"   (the client itself kept {cores:.1f} of {os.cpu_count()} CPUs busy)" if cores > 0.05 else ""))


def soak(cfg: Config, minutes: float, client: str) -> None:
    """``minutes`` of sim time at full speed, looping the run, a client connected; peak RSS."""
    app = ViewerApp(cfg, port=0, speed=math.inf, loop_at_end=True)
    c: WebsocketClient | BrowserClient = WebsocketClient(app.port) if client == "websocket" else BrowserClient(app.port)
    pump: Callable[[float], None] = c.pump if isinstance(c, BrowserClient) else time.sleep
    app.start()
    target = 60.0 * minutes
    flown = 0.0
    last = 0.0
    w0 = time.perf_counter()
    rss0 = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    next_report = 0.0
    try:
        while flown < target:
            pump(0.2)
            t = app.sim_time
            flown += t - last if t >= last else t  # the run looped back to 0
            last = t
            if flown >= next_report:
                rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
                print(f"  sim {flown:7.1f} s  wall {time.perf_counter() - w0:6.1f} s  peak RSS {rss:7.1f} MB  "
                      f"nodes {len(app.nodes)}  pose updates {c.counter.pose_frames}", flush=True)
                next_report += 60.0
    finally:
        wall = time.perf_counter() - w0
        c.close()
        app.stop()
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    print(f"soak: {flown:.0f} s of sim time in {wall:.0f} s wall (RTF {flown / wall:.1f}) with a {client} client; "
          f"peak RSS {peak:.1f} MB (at start {rss0 / 1024:.1f} MB)")


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--config", default=None, help="config file (default: the paper scenario)")
    p.add_argument("--set", action="append", default=[], metavar="KEY=VALUE")
    p.add_argument("--rounds", type=int, default=5)
    p.add_argument("--duration", type=float, default=60.0,
                   help="sim s per measured flight (default 60: ~1 s of wall at max speed; 0: the config's)")
    p.add_argument("--client", choices=("both", "websocket", "browser"), default="both")
    p.add_argument("--soak", action="store_true", help="10 minutes of sim time with a client; peak RSS")
    p.add_argument("--soak-minutes", type=float, default=10.0)
    a = p.parse_args()
    cfg = load_config(a.config, a.set)
    if a.duration > 0 and not a.soak:
        cfg = load_config(data=cfg.to_dict(), overrides=[("sim.duration", a.duration)])
    browser = have_browser()
    if a.soak:
        soak(cfg, a.soak_minutes, "browser" if browser and a.client != "websocket" else "websocket")
        return
    clients = ["websocket", "browser"] if a.client == "both" else [a.client]
    if "browser" in clients and not browser:
        print("(no playwright/chromium: browser client skipped)")
        clients = [c for c in clients if c != "browser"] or ["websocket"]
    bench(cfg, a.rounds, clients)


if __name__ == "__main__":
    main()
