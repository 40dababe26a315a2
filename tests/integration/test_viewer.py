"""The live viewer without a browser: server, scene nodes, actions, pacing, and that a
flight in the viewer is the headless flight bit for bit.

Every test builds its own :class:`ViewerApp` on a free port and stops it (joining the
sim-loop thread) before the test ends, so no MuJoCo control callback outlives a test.
"""

from __future__ import annotations

import math
import time
import urllib.request

import mujoco
import numpy as np
import pytest
from conftest import wait_until

from quad_mj.analysis.figures import CONTROLLER_COLORS
from quad_mj.apps import viewer
from quad_mj.apps.viewer import scene, vehicle_meshes
from quad_mj.apps.viewer.track import rgb
from quad_mj.config import load_config
from quad_mj.errors import ConfigError
from quad_mj.sim.simulation import Simulation

T = 30.0  # s, generous timeout of an action (the loop applies one within a frame; a first use may JIT-compile)
SIDE = ("gftsm_rbf", "gftsm")




def test_server_serves_the_client_and_builds_the_scene(make_app):
    app = make_app()
    assert app.port == app.server.get_port() > 0
    with urllib.request.urlopen(f"http://127.0.0.1:{app.port}/", timeout=5) as r:
        assert r.status == 200 and b"<html" in r.read(2000).lower()
    names = set(app.nodes)
    for n in ("/grid", "/reference/path", "/reference/point", "/vehicles/0", "/vehicles/0/thrust",
              "/trails/0/head"):
        assert n in names, n
    meshes = [n for n in names if n.startswith("/vehicles/0/mesh")]
    assert len(meshes) == 4  # the paper quad's four materials: frame, nose, two propeller colours
    assert "/vehicles/1" not in names
    for label in ("Pause", "Reset", "Drop mass now", "Speed", "Controller", "Trajectory", "Side by side",
                  "Disturbances", "Disturbance scale", "Scheduled drop", "Drop time (s)", "Follow camera",
                  "Body axes", "Thrust arrows"):
        assert label in app.gui, label
    assert set(app.gui["Controller"].options) >= {"gftsm", "gftsm_rbf"}
    assert len(app.plots.handles) == 3
    # the reference path spans the whole run: first and last points are the reference at 0 and duration
    path = app.nodes["/reference/path"].points
    ref = app.sims[0].reference.sample_array(np.array([0.0, app.sims[0].cfg.sim.duration]))
    np.testing.assert_allclose(path[0, 0], ref[0, :3], atol=1e-5)
    np.testing.assert_allclose(path[-1, 1], ref[1, :3], atol=1e-5)


def test_vehicle_meshes_come_from_the_mjcf_geoms(tmp_path):
    """Every primitive type and a mesh geom on a child body, in the body frame, coloured by material."""
    xml = tmp_path / "v.xml"
    xml.write_text("""<mujoco>
  <asset>
    <mesh name="tet" vertex="0 0 0  0.1 0 0  0 0.1 0  0 0 0.1"/>
    <material name="red" rgba="1 0 0 1"/>
  </asset>
  <worldbody>
    <geom name="floor" type="plane" size="5 5 0.1"/>
    <body name="v" pos="3 0 1">
      <freejoint/>
      <inertial pos="0 0 0" mass="1" diaginertia="0.01 0.01 0.01"/>
      <geom type="box" size="0.1 0.2 0.05" material="red"/>
      <geom type="sphere" size="0.05" pos="0.5 0 0" rgba="0 1 0 1"/>
      <geom type="ellipsoid" size="0.1 0.05 0.02" pos="0 0.5 0" rgba="0 1 0 1"/>
      <geom type="cylinder" size="0.05 0.1" pos="0 0 0.5" rgba="0 0 1 0.5"/>
      <geom type="capsule" fromto="-0.6 0 0 -0.4 0 0" size="0.01" rgba="0 0 1 0.5"/>
      <geom type="box" size="1 1 1" rgba="1 1 1 0"/>
      <geom type="box" size="2 2 2" group="3"/>
      <body name="child" pos="0 -0.5 0">
        <geom type="mesh" mesh="tet" rgba="0.5 0.5 0.5 1"/>
      </body>
    </body>
  </worldbody>
</mujoco>""")
    m = mujoco.MjModel.from_xml_path(str(xml))
    body = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, "v")
    meshes = vehicle_meshes(m, body)
    assert len(meshes) == 4  # red, green, translucent blue, grey; invisible and group-3 geoms skipped
    allv = np.concatenate([x.vertices for x in meshes])
    np.testing.assert_allclose(allv.min(axis=0), [-0.61, -0.5, -0.05], atol=2e-3)  # body frame, not world
    np.testing.assert_allclose(allv.max(axis=0), [0.55, 0.55, 0.6], atol=2e-3)
    colors = sorted(tuple(x.visual.material.baseColorFactor) for x in meshes)
    assert (255, 0, 0, 255) in colors and (0, 0, 255, 128) in colors
    blend = [x for x in meshes if x.visual.material.alphaMode == "BLEND"]
    assert len(blend) == 1


def test_actions_take_effect(make_app):
    app = make_app(paused=True)
    app.start()
    sim = app.sims[0]
    assert app.paused and app.sim_time == 0.0
    app.resume().result(T)
    assert wait_until(lambda: app.sim_time > 0.3)

    # pause: sim time stops advancing
    app.pause().result(T)
    t0 = app.sim_time
    time.sleep(0.3)
    assert app.sim_time == t0 and app.paused and app.gui["Pause"].label == "Resume"

    # reset: back to t = 0, trail cleared
    app.reset().result(T)
    assert app.sim_time == 0.0 and app.sims[0] is sim and sim.n_logged == 0
    assert not [n for n in app.nodes if n.startswith("/trails/0/c")]

    # drop mass now: the configured fraction of the current mass
    m0 = sim.mass
    app.drop_mass_now().result(T)
    assert sim.mass == pytest.approx(m0 * (1 - app.cfg.events.mass_drop.fraction))

    # controller: rebuilt and reset; the GUI shows it
    app.set_controller("gftsm").result(T)
    assert app.sims[0].controller.name == "gftsm" and app.sims[0] is not sim
    assert app.sim_time == 0.0 and app.gui["Controller"].value == "gftsm"
    assert app.sims[0].mass == pytest.approx(app.sims[0].airframe.mass)

    # trajectory, disturbances, scheduled drop
    app.set_trajectory("circle").result(T)
    assert app.sims[0].cfg.trajectory.kind == "circle"
    assert app.sims[0].cfg.controller.name == "gftsm"  # settings accumulate
    app.set_disturbance(False, 0.5).result(T)
    assert not app.sims[0].cfg.disturbance.enabled and app.sims[0].cfg.disturbance.scale == 0.5
    app.set_mass_drop(True, 3.0).result(T)
    assert app.sims[0].cfg.events.mass_drop.time == 3.0
    app.set_mass_drop(True, 3.0, fraction=0.5).result(T)  # the fraction, also for "Drop mass now"
    assert app.sims[0].cfg.events.mass_drop.fraction == 0.5 and app.gui["Drop fraction"].value == 0.5
    m0 = app.sims[0].mass
    app.drop_mass_now().result(T)
    assert app.sims[0].mass == pytest.approx(0.5 * m0)

    # a bad setting is refused, reported, and changes nothing
    sim = app.sims[0]
    with pytest.raises(ConfigError):
        app.set_controller("no_such_controller").result(T)
    assert app.sims[0] is sim and "no_such_controller" in app.message
    assert app.gui["Controller"].value == "gftsm"

    # speed
    app.set_speed("max").result(T)
    assert app.speed == math.inf and app.gui["Speed"].value == "max"
    app.set_speed(2).result(T)
    assert app.speed == 2.0 and app.gui["Speed"].value == "2x"

    # view toggles
    app.set_view(axes=True, thrust=False, follow=True).result(T)
    assert app.nodes["/vehicles/0"].show_axes and not app.nodes["/vehicles/0/thrust"].visible

    # the GUI's own callbacks enqueue the same actions
    app.gui["Trajectory"].value = "hover"
    assert wait_until(lambda: app.sims[0].cfg.trajectory.kind == "hover", T)


def test_side_by_side_flies_both_controllers_from_the_same_start(make_app):
    app = make_app(paused=True, speed=math.inf)
    app.start()
    app.set_side_by_side(True).result(T)
    assert [s.controller.name for s in app.sims] == ["gftsm_rbf", "gftsm"]
    assert app.side_by_side and app.gui["Controller"].disabled
    for i in (0, 1):
        assert f"/vehicles/{i}" in app.nodes and f"/trails/{i}/head" in app.nodes
    np.testing.assert_array_equal(app.sims[0].vehicle_pose()[0], app.sims[1].vehicle_pose()[0])
    heads = [np.asarray(app.nodes[f"/trails/{i}/head"].colors).reshape(-1, 3)[0] for i in (0, 1)]
    assert [tuple(int(c) for c in h) for h in heads] == [rgb(CONTROLLER_COLORS[n]) for n in SIDE]
    app.resume().result(T)
    assert wait_until(lambda: app.sim_time >= 3.0)
    app.pause().result(T)
    assert app.sims[0].time == app.sims[1].time
    assert not np.array_equal(app.sims[0].vehicle_pose()[0], app.sims[1].vehicle_pose()[0])
    app.drop_mass_now().result(T)
    assert all(s.mass < s.airframe.mass for s in app.sims)
    app.set_side_by_side(False).result(T)
    assert len(app.sims) == 1 and "/vehicles/1" not in app.nodes and "/trails/1/head" not in app.nodes


def test_side_by_side_takes_any_two_registered_controllers(make_app):
    app = make_app(paused=True, speed=math.inf)
    app.start()
    app.set_side_by_side(True, ("pid", "se3")).result(T)
    assert [s.controller.name for s in app.sims] == ["pid", "se3"]
    assert (app.gui["Side A"].value, app.gui["Side B"].value) == ("pid", "se3")
    heads = [np.asarray(app.nodes[f"/trails/{i}/head"].colors).reshape(-1, 3)[0] for i in (0, 1)]
    assert [tuple(int(c) for c in h) for h in heads] == [rgb(CONTROLLER_COLORS[n]) for n in ("pid", "se3")]
    app.resume().result(T)
    assert wait_until(lambda: app.sim_time >= 1.0)
    app.pause().result(T)
    assert all(s.status == "running" for s in app.sims)
    # bad pairs are refused, reported, and change nothing
    sims = list(app.sims)
    for bad, msg in ((("pid", "pid"), "two different controllers"), (("pid", "nope"), "unknown controller 'nope'")):
        with pytest.raises(ConfigError, match=msg):
            app.set_side_by_side(True, bad).result(T)
        assert app.sims == sims and msg in app.message
    # the GUI's dropdown picks side B
    app.gui["Side B"].value = "gftsm"
    assert wait_until(lambda: [s.controller.name for s in app.sims] == ["pid", "gftsm"], T)


def test_trail_is_bounded_and_sent_in_chunks(make_app, monkeypatch):
    monkeypatch.setattr(scene, "TRAIL_POINTS", 100)  # read where it is used
    app = make_app(speed=math.inf)
    app.start()
    assert wait_until(lambda: app.sims[0].done, 30)
    app.pause().result(T)
    chunks = sorted((n for n in app.nodes if n.startswith("/trails/0/c")), key=lambda n: int(n.split("c")[-1]))
    assert 1 <= len(chunks) <= 100 // viewer.TRAIL_CHUNK
    assert int(chunks[0].split("c")[-1]) > 0  # the oldest chunks were removed
    n_samples = int(app.cfg.sim.duration / viewer.SAMPLE_DT)
    assert app.tracks[0].n_trail <= 100 < n_samples
    # the chunks join up: each starts where the previous one ended
    segs = [app.nodes[n].points for n in chunks]
    for a, b in zip(segs, segs[1:]):
        np.testing.assert_allclose(a[-1, 1], b[0, 0])
    # the head reaches the newest logged position (the vehicle)
    head = app.nodes["/trails/0/head"].points
    np.testing.assert_allclose(head[-1, 1], app.sims[0].log()["pos"][-1], atol=1e-6)
    np.testing.assert_allclose(head[-1, 1], app.sims[0].vehicle_pose()[0], atol=1e-3)
    assert app.frames_sent >= 3  # a 20 s flight takes well under a second at max speed


def test_keeps_up_with_real_time_at_1x(make_app):
    app = make_app()
    app.start()
    assert wait_until(lambda: app.sim_time > 0.2)
    w0, t0, f0 = time.perf_counter(), app.sim_time, app.frames_sent
    time.sleep(1.0)
    dw, dt, df = time.perf_counter() - w0, app.sim_time - t0, app.frames_sent - f0
    assert 0.8 * dw <= dt <= 1.3 * dw, (dt, dw)
    assert df >= 20  # ~40 scene updates per second
    assert 0.5 < app.rtf < 1.5


def test_viewer_flight_equals_headless_flight(make_app):
    cfg = load_config(overrides=["sim.duration=2"])
    app = make_app(cfg, speed=math.inf)
    app.start()
    assert wait_until(lambda: app.sims[0].done, 30)
    app.stop()  # joins the loop thread: nothing else may step MuJoCo while the headless run flies
    log_v = app.sims[0].log()
    assert log_v["status"] == "completed"
    log_h = Simulation(cfg).run()
    for k in ("t", "pos", "att", "att_ref", "thrust", "mass"):
        assert np.array_equal(log_v[k], log_h[k]), k
    # and with an odd chunk size: chunking never changes the flight
    assert np.array_equal(Simulation(cfg).run(chunk=7)["pos"], log_h["pos"])


def test_reference_and_actual_attitude_curves_have_distinct_colours(make_app):
    # roll and roll_d were both red, yaw and yaw_d both blue
    app = make_app(load_config(None, ["sim.duration=0.5"]))
    chart = next(h for h, _ in app.plots.handles if "Attitude" in h.title)
    strokes = {s["label"]: s["stroke"] for s in chart.series[1:]}
    assert len(set(strokes.values())) == len(strokes) == 6, strokes


def test_junk_on_the_websocket_is_one_line_per_bad_client(make_app, caplog):
    # each bad client printed websockets' "connection handler failed" traceback
    import asyncio
    import logging
    import os

    import viser
    import websockets

    app = make_app(load_config(None, ["sim.duration=0.5"]))

    async def junk() -> None:
        for payload in (os.urandom(64), "a text frame", b"\x81\x05junk!"):
            try:
                async with websockets.connect(f"ws://127.0.0.1:{app.port}",
                                              subprotocols=[f"viser-v{viser.__version__}"]) as ws:
                    await ws.send(payload)
                    await asyncio.sleep(0.3)
            except websockets.ConnectionClosed:
                pass

    with caplog.at_level(logging.ERROR, logger="websockets.server"):
        asyncio.run(junk())
        wait_until(lambda: len([r for r in caplog.records if r.name == "websockets.server"]) >= 3, T)
    recs = [r for r in caplog.records if r.name == "websockets.server"]
    assert len(recs) == 3 and all(r.exc_info is None and "\n" not in r.getMessage() for r in recs), recs
    assert all(r.getMessage().startswith("quad-mj viewer: dropped a client that sent") for r in recs)
    urllib.request.urlopen(f"http://127.0.0.1:{app.port}", timeout=10).read()  # still serving


def test_a_finished_flight_says_how_to_fly_again(make_app):
    # "Loop at end" stays off (the end of a flight stays on screen to be read); the readout says so
    from quad_mj.apps.viewer import readout

    app = make_app(load_config(None, ["sim.duration=0.2"]), speed=math.inf)
    app.start()
    wait_until(lambda: app.state == "done", T)
    assert "done: Reset flies it again (or tick Loop at end)" in readout.markdown(app.actions, app.rtf)


def test_stopping_during_a_compile_does_not_wait_for_it(make_app, monkeypatch):
    """Ctrl-C while the first flight compiles (a minute on a cold cache) ends the viewer at once:
    the loop thread is a daemon and a compile cannot be interrupted, so stop() does not join it."""
    import threading

    release, started = threading.Event(), threading.Event()

    def slow_compile(self):  # noqa: ANN001, ANN202  (a compile of 20 s, or until released)
        started.set()
        release.wait(20)

    monkeypatch.setattr(Simulation, "needs_compile", property(lambda self: True))
    monkeypatch.setattr(Simulation, "compile", slow_compile)
    app = make_app(load_config(overrides=["sim.duration=1"]))
    app.start()
    try:
        assert started.wait(30) and wait_until(lambda: app.loop.compiling, 30)
        thread = app.loop._thread
        app.stop(timeout=3600)  # a stop that joined the loop would return only once the compile ended
        assert app.loop.compiling  # it returned while the compile still runs
        assert "compiling the controller" in app.message
    finally:
        release.set()
    thread.join(30)  # the compile ends; the stopped loop flies nothing after it (no callback left installed)
    assert not thread.is_alive()
