"""The live viewer in a real browser (headless Debian chromium driven by Playwright).

One viewer (the paper scenario) and one browser serve the whole module. The flight is
paused between tests and resumed inside each one, so MuJoCo's process-global control
callback is never installed while the shared fixtures check for leaks. The last test
takes docs/viewer.md's screenshot from a real flight at ~6 s of sim time (written to
``docs/viewer.png`` with ``QUAD_MJ_UPDATE_DOCS=1``). Only that run has viser's default environment
map (image-based lighting): the other runs turn it off, since SwiftShader compiled its shaders for 20-25 s
of the first page's first frame and no test looks at the lighting.
"""

from __future__ import annotations

import io
import os
import re
import shutil
import time
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest
from conftest import wait_until

from quad_mj.apps.viewer import ViewerApp
from quad_mj.config import load_config

pytestmark = pytest.mark.browser

CHROMIUM = "/usr/bin/chromium"
ARGS = ["--no-sandbox", "--disable-gpu", "--use-gl=swiftshader", "--enable-unsafe-swiftshader",
        "--disable-background-networking", "--disable-component-update", "--disable-sync", "--no-first-run"]
VIEWPORT = {"width": 960, "height": 600}  # small: swiftshader renders on the CPU
DOCS_VIEWPORT = {"width": 1280, "height": 800}
SCENE = {"x": 0, "y": 0, "width": 600, "height": 600}  # the 3-D view, left of the control panel
HIDE_TOASTS = ".mantine-Notifications-root { display: none !important; }"  # the "software WebGL" toast
DOCS_PNG = Path(__file__).resolve().parents[2] / "docs" / "viewer.png"
T = 30.0  # s, generous timeout of an action (applied within a frame; a first use may JIT-compile)
FIRST_FRAME = 120.0  # s, a fresh page's first SwiftShader frames (CI saw one screenshot take > 30 s under load)

sync_api = pytest.importorskip("playwright.sync_api", reason="playwright (Python) is not installed")
Image = pytest.importorskip("PIL.Image", reason="PIL is not installed")
if not Path(CHROMIUM).exists() and shutil.which("chromium") is None:
    pytest.skip(f"{CHROMIUM} (Debian chromium) is not installed", allow_module_level=True)


def image(png: bytes) -> np.ndarray:
    return np.asarray(Image.open(io.BytesIO(png)).convert("RGB"), dtype=float)


def shot(page) -> np.ndarray | None:
    """The 3-D view as an (H, W, 3) float image, or None when the starved page gives no frame within T
    (a screenshot waits for the next rendered frame: under both cores' load SwiftShader can take longer)."""
    try:
        return image(page.screenshot(clip=SCENE, timeout=T * 1000))
    except sync_api.TimeoutError:
        return None


def next_shot(page, timeout: float = T) -> np.ndarray:
    """The next frame the page gives within ``timeout`` (s); fails the test when none comes."""
    end = time.perf_counter() + timeout
    while (img := shot(page)) is None:
        assert time.perf_counter() < end, f"the page gave no frame in {timeout:.0f} s"
    return img


def drawn(page) -> bool:
    """The 3-D view shows more than its blank background."""
    img = shot(page)
    return img is not None and img.std() > 8.0


def open_page(browser, app: ViewerApp):
    page = browser.new_page(viewport=VIEWPORT)
    page.goto(f"http://127.0.0.1:{app.port}/")
    page.wait_for_selector("canvas", timeout=30_000)
    page.add_style_tag(content=HIDE_TOASTS)
    page.get_by_role("button", name="Reset", exact=True).wait_for(timeout=30_000)
    return page


def page_time(page) -> float:
    """The sim time the page's read-out shows, s."""
    m = re.search(r"t = ([0-9.]+) s", page.inner_text("body"))
    assert m, "no sim-time read-out in the page"
    return float(m.group(1))


@pytest.fixture(scope="module")
def app() -> Iterator[ViewerApp]:
    a = ViewerApp(load_config(), host="127.0.0.1", port=0, paused=True)
    if os.environ.get("QUAD_MJ_UPDATE_DOCS") != "1":
        # no image-based lighting (viser's default environment map) but for docs/viewer.png: SwiftShader
        # compiles its shaders on the CPU, 20-25 s of a fresh browser's first frame on a 2-core machine,
        # and no test looks at the lighting (only at what is drawn, what moves, the wind arrow)
        a.server.scene.configure_environment_map(None)
    a.start()
    yield a
    a.stop(timeout=60)


@pytest.fixture(scope="module")
def browser() -> Iterator:
    with sync_api.sync_playwright() as p:
        b = p.chromium.launch(executable_path=CHROMIUM, args=ARGS, headless=True)
        yield b
        b.close()


@pytest.fixture(scope="module")
def page(app, browser):
    pg = open_page(browser, app)
    # a fresh page compiles its shaders on the CPU: its first frame is waited for here, once, with a
    # budget of its own, so that each test's timeouts measure the page's reaction, not its start
    wait_until(lambda: drawn(pg), timeout=FIRST_FRAME, dt=0.5)
    yield pg
    pg.close()


@pytest.fixture
def flying(app) -> Iterator[ViewerApp]:
    """The shared app, flying from the start of its flight during the test and paused after it (on a
    slow machine the earlier tests' first frames can take long enough for its 20 s flight to end)."""
    app.resume().result(T)
    app.reset().result(T)
    yield app
    app.pause().result(T)


def test_page_connects_and_renders(flying, page):
    assert wait_until(lambda: len(flying.server.get_clients()) == 1)
    # SwiftShader renders on the CPU: on a loaded machine the first frames can take seconds
    assert wait_until(lambda: drawn(page), timeout=T), "the 3-D view is blank"
    img = next_shot(page)
    # more than the white background: grid, reference path and vehicle are drawn
    assert (img.mean(axis=2) < 200).mean() > 0.002


def test_view_changes_while_the_vehicle_flies(flying, page):
    assert wait_until(lambda: flying.sim_time > 0.5)
    # the first frame can lag on a loaded machine (SwiftShader renders on the CPU): wait for a drawn one
    assert wait_until(lambda: drawn(page), timeout=T)
    a = next_shot(page)

    def moved() -> bool:
        b = shot(page)
        return b is not None and bool(np.abs(a - b).mean() > 0.01 and (np.abs(a - b).max(axis=2) > 30).sum() > 20)

    time.sleep(1.0)
    assert wait_until(moved, timeout=T)


def test_controls_are_present_by_label(flying, page):
    for name in ("Reset", "Drop mass now", "Pause"):
        assert page.get_by_role("button", name=name, exact=True).count() == 1, name
    body = page.inner_text("body")
    for label in ("Controller", "Trajectory", "Speed", "Side by side", "Disturbances", "Drop time (s)",
                  "Follow camera", "Position error (m)"):
        assert label in body, label


def test_clicking_reset_resets_sim_time(flying, page):
    assert wait_until(lambda: flying.sim_time > 1.5, 15)
    flying.pause().result(T)  # held at t > 1.5 s: the flight cannot end before the click is served
    before = flying.sim_time
    button = page.get_by_role("button", name="Reset", exact=True)
    # a starved SwiftShader page can drop a click (seen once in CI under both cores' load): up to three
    # clicks, each given a third of the timeout; a Reset that never resets still fails
    for _ in range(3):
        button.click()
        if wait_until(lambda: flying.sim_time < before - 1.0, T / 3):
            break
    assert flying.sim_time < before - 1.0, (before, flying.sim_time)


def test_clicking_drop_mass_changes_the_plant_mass(flying, page):
    flying.reset().result(T)
    sim = flying.sims[0]
    m0 = sim.mass
    assert m0 == pytest.approx(sim.airframe.mass)
    page.get_by_role("button", name="Drop mass now", exact=True).click()
    assert wait_until(lambda: sim.mass < m0, T)
    assert sim.mass == pytest.approx(m0 * (1 - flying.cfg.events.mass_drop.fraction))


def test_a_second_page_sees_the_same_flight(flying, browser, page):
    # paused while the second page loads (the first page renders nothing then and the load has the CPU: a few
    # seconds less on a 2-core machine), then flying from the start: the pages must agree on a flight that goes on
    flying.pause().result(T)
    second = open_page(browser, flying)
    flying.resume().result(T)
    flying.reset().result(T)
    try:
        assert wait_until(lambda: len(flying.server.get_clients()) == 2)
        assert second.locator("canvas").first.is_visible()
        assert wait_until(lambda: abs(page_time(second) - flying.sim_time) < 1.0, T)
        # the second page's time lies between two reads of the first page's (each read of a starved
        # SwiftShader page can take a second while the flight goes on: CI saw 1.09 s between two reads)
        before, other, after = page_time(page), page_time(second), page_time(page)
        assert before - 0.5 < other < after + 0.5, (before, other, after)
    finally:
        second.close()
    assert wait_until(lambda: len(flying.server.get_clients()) == 1)
    # closing a page changes nothing: the flight goes on (from its start: on this slow machine the
    # second page's load and first SwiftShader frames can outlast the whole 20 s flight)
    flying.reset().result(T)
    t = flying.sim_time
    assert wait_until(lambda: flying.sim_time > t + 0.2, T), (t, flying.state)


def test_wind_controls_in_the_page(flying, page):
    """"Gust now" without drag: the refusal is a line in the page; with rotor drag on, the click adds
    a gust at the current time without a restart, and the page reads out the air at the vehicle."""
    flying.reset().result(T)
    gust = page.get_by_role("button", name="Gust now", exact=True)
    gust.click()
    assert wait_until(lambda: "only through drag: turn on Body drag or Rotor drag" in page.inner_text("body"), T)
    assert flying.sims[0].cfg.wind.gusts == []
    page.get_by_text("Rotor drag", exact=True).click()  # the checkbox's label
    assert wait_until(lambda: flying.sims[0].cfg.drag.rotor, T)
    assert wait_until(lambda: flying.sim_time > 0.5, T)
    sim = flying.sims[0]
    gust.click()
    assert wait_until(lambda: len(sim.cfg.wind.gusts) == 1, T)
    assert flying.sims[0] is sim and sim.cfg.wind.gusts[0].time > 0.5  # the flight went on
    assert wait_until(lambda: "air at the vehicle" in page.inner_text("body"), T)
    assert "Traceback" not in page.inner_text("body")
    # the wind arrow is drawn: the same paused scene at t = 0 without and with a 6 m/s wind
    flying.pause().result(T)
    flying.update_settings(gusts=()).result(T)
    shots = [next_shot(page)]

    def steady() -> bool:  # the page shows the calm scene: two shots in a row agree
        shots.append(next_shot(page))
        return int((np.abs(shots[-1] - shots[-2]).max(axis=2) > 40).sum()) < 10

    assert wait_until(lambda: not flying.nodes["/wind"].visible, T) and wait_until(steady, T)
    calm = shots[-1]
    flying.set_wind(6.0, 90.0).result(T)
    assert flying.nodes["/wind"].visible or wait_until(lambda: flying.nodes["/wind"].visible, T)

    def arrow_pixels() -> int:
        return int((np.abs(next_shot(page) - calm).max(axis=2) > 40).sum())

    assert wait_until(lambda: arrow_pixels() > 100, T)
    flying.update_settings(wind_speed=0.0, wind_direction=0.0, drag_body=False, drag_rotor=False).result(T)
    assert flying.sims[0].cfg.to_dict() == flying.cfg.to_dict()  # the paper scenario again


def test_docs_screenshot_of_a_real_flight(flying, page, tmp_path):
    """docs/viewer.md's screenshot: the paper scenario at ~6 s (2x to get there, then paused for a steady
    render). Written to docs/viewer.png only with QUAD_MJ_UPDATE_DOCS=1 (tests do not edit the tree)."""
    flying.reset().result(T)
    flying.set_speed(2.0).result(T)
    assert wait_until(lambda: flying.sim_time >= 6.0, 15)
    flying.pause().result(T)
    flying.set_speed(1.0).result(T)
    page.set_viewport_size(DOCS_VIEWPORT)
    try:
        page.get_by_text("View", exact=True).click()  # fold the settings: show read-outs and plots
        page.get_by_text("Scenario", exact=True).click()
        page.get_by_text("Wind & plant", exact=True).click()
        page.evaluate("document.querySelectorAll('*').forEach(e => { if (e.scrollTop) e.scrollTop = 0; })")
        time.sleep(1.0)  # let the browser lay out, receive and render the last frame and plots
        png = page.screenshot(timeout=FIRST_FRAME * 1000)
    finally:
        page.set_viewport_size(VIEWPORT)
    assert image(png).std() > 8.0
    target = DOCS_PNG if os.environ.get("QUAD_MJ_UPDATE_DOCS") == "1" else tmp_path / "viewer.png"
    target.parent.mkdir(exist_ok=True)
    target.write_bytes(png)
