"""The Gymnasium environment (quad_mj.gym): API conformance, determinism, the vector env, the
experts, the action maps, rendering and watching, and bad arguments."""

from __future__ import annotations

import copy
import os
import re
import subprocess
import sys
import warnings

import numpy as np
import pytest

gym = pytest.importorskip("gymnasium", reason="the gym extra is not installed (pip install 'quad-mj[gym]')")

import quad_mj.gym as qg  # noqa: E402
from quad_mj.errors import ConfigError, ModelError  # noqa: E402
from quad_mj.gym import kernels as K  # noqa: E402
from quad_mj.sim.simulation import Simulation  # noqa: E402


def _rollout(env, actions):
    """obs, rewards, flags of an open-loop rollout (stops at the episode's end)."""
    out = []
    for a in actions:
        o, r, te, tr, _ = env.step(a)
        out.append((o, r, te, tr))
        if te or tr:
            break
    return out


def test_importing_quad_mj_does_not_import_gymnasium():
    code = "import sys, quad_mj, quad_mj.sim.simulation, quad_mj.config; print('gymnasium' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False"


def test_without_gymnasium_the_import_says_how_to_get_it():
    code = ("import sys; sys.modules['gymnasium'] = None\n"
            "try:\n    import quad_mj.gym\nexcept ImportError as e:\n    print(e)\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "quad_mj.gym needs gymnasium: pip install 'quad-mj[gym]'"


@pytest.mark.parametrize("action_space", qg.ACTION_SPACES)
@pytest.mark.parametrize("task", qg.TASKS)
def test_check_env_passes(task, action_space):
    from gymnasium.utils.env_checker import check_env

    env = qg.QuadEnv(task, action_space, attitude="quaternion" if action_space == "rotors" else "matrix")
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", message=".*infinity.*")  # unbounded velocity errors, by design
        check_env(env, skip_render_check=True)


@pytest.mark.slow
def test_make_finds_the_ids_without_an_import():
    code = "import gymnasium as gym; print(gym.make('quad_mj.gym:quad_mj/Recover-v0').reset(seed=0)[0].shape)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "(23,)"


def test_registered_ids_and_make_vec():
    env = gym.make("quad_mj/Track-v0", reference="figure8", action_space="rotors")
    assert env.unwrapped.options.task == "track" and env.unwrapped.episode is None
    obs, _ = env.reset(seed=0)
    assert env.unwrapped.episode.cfg.trajectory.kind == "figure8" and obs.shape == env.observation_space.shape
    venv = gym.make_vec("quad_mj/Recover-v0", num_envs=2)
    assert isinstance(venv, qg.QuadVectorEnv) and venv.observation_space.shape == (2, env.unwrapped.obs_dim)


@pytest.mark.parametrize("task", qg.TASKS)
def test_seeded_episodes_are_bit_identical(task):
    kw = {"sensors": "onboard", "disturbance": True, "reference": "waypoints"}
    actions = np.random.default_rng(7).uniform(-0.3, 0.3, (300, 4)).astype(np.float32)
    runs = []
    for seed in (11, 11, 12):
        env = qg.QuadEnv(task, **kw)
        obs, info = env.reset(seed=seed)
        runs.append((obs, info["episode_seed"], _rollout(env, actions), env.episode.cfg.to_dict()))
    (o1, s1, r1, c1), (o2, s2, r2, c2), (o3, s3, r3, c3) = runs
    assert s1 == s2 and c1 == c2 and o1.tobytes() == o2.tobytes()
    assert len(r1) == len(r2)
    for a, b in zip(r1, r2):
        assert a[0].tobytes() == b[0].tobytes() and a[1:] == b[1:]
    assert s3 != s1 and o3.tobytes() != o1.tobytes()  # another seed: another episode


def test_each_randomness_has_its_own_stream():
    """Turning on sensor noise changes what is observed, never the episode (rewards use the true state)."""
    actions = np.random.default_rng(1).uniform(-0.2, 0.2, (200, 4)).astype(np.float32)
    clean, noisy = qg.QuadEnv("recover"), qg.QuadEnv("recover", sensors="mocap")
    oc, _ = clean.reset(seed=5)
    on, _ = noisy.reset(seed=5)
    assert clean.episode.cfg.to_dict() == noisy.episode.cfg.to_dict()
    rc, rn = _rollout(clean, actions), _rollout(noisy, actions)
    assert [x[1] for x in rc] == [x[1] for x in rn]
    assert not np.array_equal(rc[-1][0], rn[-1][0])
    assert np.abs(rc[-1][0][:3] - rn[-1][0][:3]).max() < 0.01  # mocap: millimetres


def test_recover_draws_drop_time_and_phases():
    env = qg.QuadEnv("recover", drop_window=(1.0, 2.0))
    seen = set()
    for seed in range(3):
        _, info = env.reset(seed=seed)
        cfg = env.episode_config()
        assert 1.0 <= info["drop_time"] <= 2.0 and cfg.events.mass_drop.time == info["drop_time"]
        assert cfg.disturbance.enabled and cfg.disturbance.amplitude == [0.2, 0.2, 0.2, 0.06, 0.06, 0.06]
        seen.add((info["drop_time"], tuple(cfg.disturbance.phase)))
    assert len(seen) == 3


def test_vector_env_equals_single_envs_step_for_step():
    """QuadVectorEnv against gymnasium's own SyncVectorEnv of single envs (NEXT_STEP autoreset), with
    episodes short enough that every vehicle resets twice."""
    kw = {"task": "recover", "duration": 0.03, "drop_window": (0.01, 0.02), "action_space": "thrust_rates"}
    n = 3
    venv = qg.QuadVectorEnv(num_envs=n, **kw)
    ref = gym.vector.SyncVectorEnv([lambda: qg.QuadEnv(**kw) for _ in range(n)],
                                   autoreset_mode=gym.vector.AutoresetMode.NEXT_STEP)
    o1, _ = venv.reset(seed=3)
    o2, _ = ref.reset(seed=3)
    assert o1.tobytes() == o2.tobytes()
    rng = np.random.default_rng(0)
    resets = 0
    for _ in range(75):
        a = rng.uniform(-0.5, 0.5, (n, 4)).astype(np.float32)
        s1, s2 = venv.step(a), ref.step(a)
        for x, y in zip(s1[:4], s2[:4]):
            assert np.asarray(x).tobytes() == np.asarray(y).tobytes()
        resets += int(np.sum(s1[3]))
    assert resets >= 2 * n


# success: no termination before the time limit, and the mean position error over the last
# second below the bound (recover: SE(3) has no integral action, so the 30 % drop leaves it a
# steady offset of about 0.2 m; docs/gym.md)
_SUCCESS = {"hover": 0.05, "track": 0.05, "recover": 0.25}
# episodes as short as the check allows: a second to settle (hover, track) before the last second
# that is judged; recover's drop is drawn in 1..3 s, so it needs the full 4 s
_SHORT = {"hover": {"duration": 2.0}, "track": {"duration": 3.0}, "recover": {"duration": 4.0}}


def _fly(env, policy, seed=0):
    obs, _ = env.reset(seed=seed)
    ret, errs, done = 0.0, [], False
    while not done:
        obs, r, te, tr, info = env.step(policy(obs))
        ret += r
        errs.append(float(np.linalg.norm(env.state[1:4] - env.reference_row()[:3])))
        done = te or tr
    return ret, te, np.array(errs), info


@pytest.mark.parametrize("name", qg.EXPERTS)
@pytest.mark.parametrize("task", qg.TASKS)
def test_expert_completes_task(task, name):
    env = qg.QuadEnv(task, "thrust_rates", **_SHORT[task])
    ret, terminated, errs, info = _fly(env, qg.expert(name, env), seed=1)
    last = errs[-int(round(1.0 / env.dt)):]
    assert not terminated, info.get("status")
    assert info["status"] == "completed" and len(errs) == env.n_steps
    assert last.mean() < _SUCCESS[task], f"mean error over the last second {last.mean():.3f} m"
    assert ret > 0.5 * env.options.duration  # the alive bonus minus the errors


@pytest.mark.parametrize("action_space", ["rotors", "thrust_torque"])
def test_paper_expert_in_other_action_spaces(action_space):
    env = qg.QuadEnv("recover", action_space, duration=4.0)
    _, terminated, errs, _ = _fly(env, qg.expert("gftsm_rbf", env), seed=2)
    assert not terminated and errs[-1000:].mean() < 0.05


@pytest.mark.parametrize("name", ["gftsm_rbf", "pid"])
def test_expert_flies_like_the_closed_loop(name):
    """Through the rotors action space an expert is the controller in the simulation's own loop:
    the env's trajectory equals Simulation(episode config).run() with that controller (float32
    actions are the only difference)."""
    env = qg.QuadEnv("recover", "rotors", duration=3.0, drop_window=(1.0, 1.5))
    policy = qg.expert(name, env)
    obs, _ = env.reset(seed=4)
    pos = [env.state[1:4].copy()]
    done = False
    while not done:
        obs, _, te, tr, _ = env.step(policy(obs))
        pos.append(env.state[1:4].copy())
        done = te or tr
    cfg = copy.deepcopy(env.episode_config())
    cfg.controller.name = name
    log = Simulation(cfg).run()
    n = len(log["pos"])
    assert n == env.n_steps == len(pos) - 1  # the sim logs each tick's state (t = 0 .. duration - dt)
    assert np.abs(np.array(pos)[:n] - log["pos"]).max() < 1e-6


@pytest.mark.parametrize("action_space", qg.ACTION_SPACES)
@pytest.mark.parametrize("model", ["paper_quad", "hex_x", "cf2"])
def test_zero_action_hovers(model, action_space):
    """Every action space is hover-centred: a = 0 holds a vehicle at rest where it is."""
    env = qg.QuadEnv("hover", action_space, model=model, init_offset=0.0, init_yaw=0.0)
    env.reset(seed=0)
    p0 = env.state[1:4].copy()
    zero = np.zeros(env.action_space.shape, dtype=np.float32)
    for _ in range(300):
        env.step(zero)
    assert np.abs(env.state[1:4] - p0).max() < 1e-6 and np.abs(env.state[4:7]).max() < 1e-5


def test_action_maps():
    env = qg.QuadEnv("hover", "thrust_torque")
    P, af = env.action_params, env.airframe
    w = np.zeros(4)
    for a0, ut in ((-1.0, 0.0), (0.0, af.weight), (1.0, af.max_thrust), (-0.5, 0.5 * af.weight)):
        K.action_wrench(K.THRUST_TORQUE, af.nu, np.array([a0, 1.0, -1.0, 0.5]), P, np.zeros(3), 0, 0, 0, w)
        assert w[0] == pytest.approx(ut) and w[1:] == pytest.approx(af.authority().torque * [1, -1, 0.5])
    K.action_wrench(K.THRUST_TORQUE, af.nu, np.array([3.0, -7.0, 0.0, 0.0]), P, np.zeros(3), 0, 0, 0, w)
    assert w[0] == pytest.approx(af.max_thrust) and w[1] == pytest.approx(-af.authority().torque[0])  # clipped
    env = qg.QuadEnv("hover", "rotors")
    u = np.zeros(af.nu)
    for a, target in ((-1.0, af.lo), (0.0, af.hover_command), (1.0, af.hi)):
        K.action_wrench(K.ROTORS, af.nu, np.full(af.nu, a), env.action_params, np.zeros(3), 0, 0, 0, w)
        assert w == pytest.approx(af.alloc @ target)
    # the rate loop and its inverse (what the experts use): the setpoint found gives the torque asked for
    env = qg.QuadEnv("hover", "thrust_rates")
    I, rates = np.array([0.5, -0.3, 0.1]), (0.4, -0.2, 0.3)
    tau = np.array([af.weight, 0.01, -0.02, 0.003])
    a = np.zeros(4)
    Jinv = np.linalg.inv(af.inertia).reshape(-1)
    K.action_from_wrench(K.THRUST_RATES, af.nu, tau, env.action_params, I, Jinv, *rates, np.zeros(1), u, a)
    K.action_wrench(K.THRUST_RATES, af.nu, a, env.action_params, I.copy(), *rates, w)
    assert w == pytest.approx(tau, rel=1e-9, abs=1e-12)


def test_observation_layout():
    for att, n_att in (("matrix", 9), ("quaternion", 4)):
        env = qg.QuadEnv("track", "thrust_torque", attitude=att)
        env.reset(seed=3)
        a = np.array([0.1, -0.2, 0.3, -0.05], dtype=np.float32)
        for _ in range(50):
            obs, r, *_ = env.step(a)
        st, ref = env.state, env.reference_row()
        assert obs.dtype == np.float32 and obs.shape == (7 + n_att + 3 + 4,)
        assert obs[:3] == pytest.approx(st[1:4] - ref[:3], abs=1e-6)
        assert obs[3:6] == pytest.approx(st[4:7] - ref[3:6], abs=1e-6)
        q = st[16:20] * np.sign(st[16])
        if att == "quaternion":
            assert obs[7:11] == pytest.approx(q, abs=1e-6)
        else:
            import mujoco

            R = np.zeros(9)
            mujoco.mju_quat2Mat(R, q)
            assert obs[7:16] == pytest.approx(R, abs=1e-6)
        assert obs[-7:-4] == pytest.approx(st[13:16], abs=1e-5) and np.array_equal(obs[-4:], a)
        ep, ev = np.linalg.norm(st[1:4] - ref[:3]), np.linalg.norm(st[4:7] - ref[3:6])
        ey = abs((st[9] - ref[9] + np.pi) % (2 * np.pi) - np.pi)
        expect = env.dt * (1.0 - ep - 0.1 * ev - 0.1 * ey - 0.02 * np.linalg.norm(st[13:16]))
        assert r == pytest.approx(expect, rel=1e-9)


def test_leaving_the_box_terminates_with_the_reason():
    env = qg.QuadEnv("hover", "thrust_torque", box_margin=0.6, init_offset=0.0)
    env.reset(seed=0)
    full = np.array([1.0, 0.0, 0.0, 0.0], dtype=np.float32)
    for _ in range(5000):
        obs, r, te, tr, info = env.step(full)
        if te or tr:
            break
    assert te and not tr and "left the box" in info["status"] and info["status"].startswith("diverged at t=")
    assert np.isfinite(obs).all()
    with pytest.raises(RuntimeError, match=r"^step: the episode has ended \(terminated or truncated\): call reset"):
        env.step(full)


def test_divergence_terminates_with_the_simulations_status():
    env = qg.QuadEnv("hover", "thrust_torque")
    env.reset(seed=0)
    obs, r, te, tr, info = env.step(np.array([0.0, np.nan, 0.0, 0.0], dtype=np.float32))
    assert te and not tr and "controller output is not finite" in info["status"]
    assert np.isfinite(obs).all() and np.isfinite(r)


@pytest.mark.parametrize(("kwargs", "exc", "match"), [
    ({"task": "hovr"}, ConfigError, r"^task: 'hovr' is not one of hover, track, recover \(did you mean 'hover'\?\)$"),
    ({"action_space": "rates"}, ConfigError, r"^action_space: 'rates' is not one of rotors, thrust_torque, "
                                             r"thrust_rates \(did you mean 'thrust_rates'\?\)$"),
    ({"model": "no_such_quad"}, ConfigError, r"^model: 'no_such_quad' is neither a bundled airframe"),
    ({"attitude": "euler"}, ConfigError, r"^attitude: 'euler' is not one of matrix, quaternion"),
    ({"task": "track", "reference": "spiral"}, ConfigError, r"^reference: 'spiral' is not one of helix"),
    ({"sensors": "gps"}, ConfigError, r"^sensors: 'gps' is not one of none, mocap, onboard"),
    ({"control_ticks": 0}, ConfigError, r"^control_ticks: must be an integer >= 1"),
    ({"reward": {"speed": 1.0}}, ConfigError, r"^reward.speed: unknown weight"),
    ({"rate_gains": {"p": [1, 2]}}, ConfigError, r"^rate_gains.p: needs 3 finite numbers > 0"),
    ({"target": [0, 1]}, ConfigError, r"^target: needs 3 finite values"),
    ({"init_ofset": 0.1}, ConfigError, r"^init_ofset: unknown option \(did you mean 'init_offset'\?\)$"),
    ({"task": "recover", "duration": 2.0, "drop_window": (1.0, 3.0)}, ConfigError, r"^drop_window: ends at 3 s"),
    ({"overrides": ["sim.control_hz=300"]}, ConfigError, r"control_hz: must be an integer divisor"),
    ({"overrides": "sim.duration=1"}, ConfigError, r"^overrides: expected a list of 'dotted.key=value' strings"),
    # the options' types: a string, a wrong-length window, a list for a dict, a bool for an integer
    ({"target": "abc"}, ConfigError, r"^target: needs 3 finite values \[x, y, z\] m, got 'abc'$"),
    ({"duration": "5"}, ConfigError, r"^duration: must be a finite number > 0 s, got '5'$"),
    ({"init_offset": "0.1"}, ConfigError, r"^init_offset: must be a finite number >= 0 m, got '0.1'$"),
    ({"init_yaw": "0.1"}, ConfigError, r"^init_yaw: must be a finite number >= 0 rad, got '0.1'$"),
    ({"task": "track", "reference": "waypoints", "segment_time": "2"}, ConfigError,
     r"^segment_time: must be a finite number > 0 s, got '2'$"),
    ({"box_margin": "2"}, ConfigError, r"^box_margin: must be a finite number > 0 m, got '2'$"),
    ({"task": "recover", "drop_window": "ab"}, ConfigError,
     r"^drop_window: needs \[start, end\] s with 0 <= start <= end, got 'ab'$"),
    ({"task": "recover", "drop_window": (1, 2, 3)}, ConfigError, r"^drop_window: needs .*, got \(1, 2, 3\)$"),
    ({"task": "recover", "drop_window": None}, ConfigError, r"^drop_window: needs .*, got None$"),
    ({"reward": [1]}, ConfigError, r"^reward: expected a dict of weight name -> number \(alive, pos, .*\), got \[1\]$"),
    ({"rate_gains": [1]}, ConfigError, r"^rate_gains: expected a dict of gain name -> 3 numbers \(p, i, .*got \[1\]$"),
    ({"rate_gains": {"p": "abc"}}, ConfigError, r"^rate_gains.p: needs 3 finite numbers > 0, got 'abc'$"),
    ({"reward": {"pos": "1"}}, ConfigError, r"^reward.pos: must be a finite number, got '1'$"),
    ({"task": "track", "reference": "waypoints", "n_waypoints": True}, ConfigError,
     r"^n_waypoints: must be an integer >= 1, got True$"),
    ({"control_ticks": True}, ConfigError, r"^control_ticks: must be an integer >= 1, got True$"),
    ({"disturbance": "no"}, ConfigError,
     r"^disturbance: must be True, False or None \(the task's default\), got 'no'$"),
    # the options' values
    ({"task": "track", "reference": "waypoints", "waypoint_box": [-np.inf, -1, 0, np.inf, 1, 2]}, ConfigError,
     r"^waypoint_box: needs \[xmin, ymin, zmin, xmax, ymax, zmax\] m, finite, min <= max, got \[-inf, "),
    ({"task": "track", "reference": "waypoints", "waypoint_box": [-1e308, 0, 0, 1e308, 1, 1]}, ConfigError,
     r"^waypoint_box: needs"),  # finite, but a span beyond float
    ({"task": "track", "reference": "waypoints", "n_waypoints": 10**7}, ConfigError,
     r"^n_waypoints: at most 100 \(each reset solves the spline through them\), got 10000000$"),
    ({"render_size": (-1, 0)}, ConfigError, r"^render_size: needs \(height, width\) integers from 1 to the model's "
                                            r"offscreen framebuffer \(480, 640; .*got \(-1, 0\)$"),
    ({"render_size": (10**6, 10**6)}, ConfigError, r"^render_size: needs .*, got \(1000000, 1000000\)$"),
    ({"render_size": (240.0, 320)}, ConfigError, r"^render_size: needs .*, got \(240.0, 320\)$"),
    ({"render_size": 240}, ConfigError, r"^render_size: needs .*, got 240$"),
])
def test_bad_arguments_raise_one_line_errors(kwargs, exc, match):
    with pytest.raises(exc, match=match) as ei:
        qg.QuadEnv(**kwargs)
    assert "\n" not in str(ei.value)


def test_options_are_stored_as_plain_python_and_numpy_values_are_numbers():
    env = qg.QuadEnv("track", reference="waypoints", target=np.array([0.0, 0.5, 1.0], dtype=np.float32),
                     n_waypoints=np.int64(3), segment_time=np.float32(1.5), disturbance=np.bool_(True),
                     render_size=[np.int64(96), 128])
    o = env.options
    assert o.target == (0.0, 0.5, 1.0) and type(o.target[0]) is float
    assert o.n_waypoints == 3 and type(o.n_waypoints) is int and o.disturbance is True
    assert env.render_size == (96, 128) and env.n_steps == 5500  # 3 x 1.5 s + 1 s at 1 kHz


@pytest.mark.parametrize(("action", "got"), [
    (np.zeros(3, dtype=np.float32), "ndarray of shape (3,), dtype float32"),
    (np.zeros((1, 4)), "ndarray of shape (1, 4), dtype float64"),
    ("abcd", "str of shape (), dtype <U4"),
    (np.array(["a"] * 4), "ndarray of shape (4,), dtype <U1"),
    (0.5, "float of shape (), dtype float64"),  # numpy would broadcast it to every component
    ([[0.0], [0.0, 1.0]], "list"),  # ragged
])
def test_a_wrong_action_is_a_one_line_error_naming_the_space(action, got):
    env = qg.QuadEnv("hover", "thrust_torque")
    env.reset(seed=0)
    with pytest.raises(ConfigError) as ei:
        env.step(action)
    assert str(ei.value) == ("step: the action must be 4 numbers, shape (4,) (action space Box(-1.0, 1.0, (4,), "
                             f"float32)), got {got}")
    assert env.k == 0 and not env.controller.action.any()  # nothing stepped, nothing half-written
    obs, *_ = env.step([0.1, 0.0, 0.0, 0.0])  # a list of the right shape is an action
    assert env.k == 1 and obs[-4] == pytest.approx(0.1)


@pytest.mark.parametrize("shape", [(2, 3), (4,), (3, 4)])
def test_a_wrong_vector_action_is_a_one_line_error(shape):
    venv = qg.QuadVectorEnv(num_envs=2, task="hover")
    venv.reset(seed=0)
    with pytest.raises(ConfigError) as ei:
        venv.step(np.zeros(shape, dtype=np.float32))
    assert str(ei.value) == ("step: the actions must be numbers of shape (2, 4) (one row per env; action space "
                             f"Box(-1.0, 1.0, (2, 4), float32)), got ndarray of shape {shape}, dtype float32")
    with pytest.raises(ConfigError, match=r"^num_envs: must be an integer >= 1, got True$"):
        qg.QuadVectorEnv(num_envs=True)


def test_bad_model_file_raises_model_error(tmp_path):
    p = tmp_path / "rock.xml"
    p.write_text("<mujoco><worldbody><body><geom size='0.1'/></body></worldbody></mujoco>")
    with pytest.raises(ModelError, match=r"rock.xml: no free joint") as ei:
        qg.QuadEnv(model=p)
    assert "\n" not in str(ei.value)


def test_unknown_expert():
    env = qg.QuadEnv()
    with pytest.raises(ConfigError, match=r"^expert: unknown controller 'gftsm_rfb' \(did you mean 'gftsm_rbf'\?\)$"):
        qg.expert("gftsm_rfb", env)
    with pytest.raises(TypeError, match="needs a quad-mj env"):
        qg.expert("pid", gym.make("CartPole-v1"))


def test_vector_expert_matches_single_experts():
    venv = qg.QuadVectorEnv(num_envs=2, task="hover", duration=0.5)
    pol = qg.expert("se3", venv)
    obs, _ = venv.reset(seed=8)
    singles = [qg.QuadEnv("hover", duration=0.5) for _ in range(2)]
    spols = [qg.expert("se3", e) for e in singles]
    sobs = [e.reset(seed=8 + i)[0] for i, e in enumerate(singles)]
    for _ in range(100):
        obs, *_ = venv.step(pol(obs))
        sobs = [e.step(p(o))[0] for e, p, o in zip(singles, spols, sobs)]
    assert np.stack(sobs).tobytes() == obs.tobytes()


def _headless_env(**extra: str) -> dict[str, str]:
    """This process's environment as a machine without a display and without MUJOCO_GL has it."""
    env = {k: v for k, v in os.environ.items() if k not in ("DISPLAY", "WAYLAND_DISPLAY", "MUJOCO_GL",
                                                              "PYOPENGL_PLATFORM")}
    return {**env, "QUAD_MJ_NO_JIT": "1", **extra}


@pytest.mark.slow
def test_headless_rendering_picks_a_backend_and_check_env_passes():
    from quad_mj import _gl

    if not (_gl._egl_works() or _gl._osmesa_works()):
        pytest.skip("neither EGL nor OSMesa works on this machine")
    code = ("import warnings; warnings.simplefilter('always')\n"
            "from gymnasium.utils.env_checker import check_env\n"
            "import quad_mj.gym as qg\n"
            "env = qg.QuadEnv('hover', render_mode='rgb_array', render_size=(48, 64), duration=0.5)\n"
            "check_env(env, skip_render_check=False)\n"
            "env.reset(seed=0); print(env.render().shape, env.render().shape)\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=_headless_env(),
                         timeout=300)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == "(48, 64, 3) (48, 64, 3)"
    said = [ln for ln in out.stderr.splitlines() if "rendering headless with MUJOCO_GL=" in ln]
    assert len(said) == 1 and re.search(r"MUJOCO_GL=(egl|osmesa) ", said[0]), out.stderr


def test_rendering_without_a_display_never_aborts():
    # mujoco imported before quad_mj: too late to choose a backend, GLFW it is; each render()
    # raises the same one line (the second used to abort the process in GLFW: SIGABRT, exit 134)
    code = ("import mujoco, quad_mj.gym as qg\n"
            "env = qg.QuadEnv('hover', render_mode='rgb_array', duration=0.5); env.reset(seed=0)\n"
            "for _ in range(3):\n"
            "    try: env.render()\n"
            "    except RuntimeError as e: print('error:', e)\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=_headless_env(),
                         timeout=300)
    assert out.returncode == 0, out.stderr
    lines = out.stdout.splitlines()
    assert len(lines) == 3 and len(set(lines)) == 1, out.stdout
    assert "no display" in lines[0] and "MUJOCO_GL=egl or osmesa" in lines[0]


def test_render_with_egl():
    code = ("import numpy as np, quad_mj.gym as qg\n"
            "env = qg.QuadEnv('track', render_mode='rgb_array', render_size=(96, 128)); env.reset(seed=0)\n"
            "f0 = env.render()\n"
            "for _ in range(400): env.step(np.array([0.5, 0.3, 0.0, 0.0], dtype=np.float32))\n"
            "f1 = env.render()\n"
            "print(f0.shape, f0.dtype, int(f0.std() > 5), int(np.abs(f0.astype(int) - f1).sum() > 0))\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         env={**os.environ, "MUJOCO_GL": "egl"}, timeout=120)
    if out.returncode != 0:
        if "OpenGL" in out.stderr or "EGL" in out.stderr:
            pytest.skip(f"no EGL on this machine: {out.stderr.strip().splitlines()[-1]}")
        raise AssertionError(out.stderr)
    assert out.stdout.strip() == "(96, 128, 3) uint8 1 1"


def test_watch_streams_pose_and_reference():
    env = qg.QuadEnv("track")
    env.reset(seed=0)
    w = env.watch(port=0)
    try:
        assert w.port > 0 and w.pushes == 1
        for _ in range(20):
            env.step(np.array([0.2, 0.0, 0.1, 0.0], dtype=np.float32))
        w.push()
        qa = env.airframe.qpos_adr
        assert np.allclose(w.vehicle.position, env._qpos[qa : qa + 3])
        assert np.allclose(w.vehicle.wxyz, env._qpos[qa + 3 : qa + 7])
        assert np.allclose(w.point.position, env.reference_row()[:3])
        env.reset(seed=1)  # a new episode resends the path
        assert w.pushes >= 3
    finally:
        env.close()


def test_a_non_finite_action_ends_the_episode_naming_the_action():
    env = qg.QuadEnv("hover", duration=0.5)
    env.reset(seed=0)
    _, rew, terminated, _, info = env.step(np.array([np.inf, 0.0, 0.0, 0.0], dtype=np.float32))
    assert terminated and rew == 0.0
    assert "action [inf, 0, 0, 0] is not finite" in info["status"] and "left the box" not in info["status"], info


@pytest.mark.parametrize("options, piece", [
    ({"target": [0, 0, 1]}, "reset(options=...): unknown key 'target' (QuadEnv takes none: pass task options "
                            "to QuadEnv(...))"),
    ([1, 2], "reset(options=...): expected a dict or None, got list"),
])
def test_reset_options_it_cannot_use_are_refused(options, piece):
    env = qg.QuadEnv("hover", duration=0.5)
    with pytest.raises(ConfigError) as ei:
        env.reset(seed=0, options=options)
    assert str(ei.value) == piece
    env.reset(seed=0, options={})  # an empty dict (what wrappers pass) is fine
    env.reset(seed=0, options=None)


@pytest.mark.parametrize("kw, piece", [
    ({"port": -1}, "watch(): port -1: must be in 0..65535"),
    ({"port": 70000}, "watch(): port 70000: must be in 0..65535"),
    ({"port": "abc"}, "watch(): port 'abc': must be an integer"),
    ({"host": "192.0.2.1"}, "watch(): host 192.0.2.1: 192.0.2.1 is not an address of this machine"),
    ({"fps": 0}, "watch(): fps: must be a finite rate in (0, 1000] Hz, got 0"),
    ({"fps": float("nan")}, "watch(): fps: must be a finite rate in (0, 1000] Hz, got nan"),
    ({"fps": "x"}, "watch(): fps: must be a finite rate in (0, 1000] Hz, got 'x'"),
])
def test_watch_refuses_a_bad_address_or_rate_in_one_line(kw, piece):
    # these hung after viser's OverflowError (port, host) or failed later in ZeroDivisionError (fps=0)
    env = qg.QuadEnv("hover", duration=0.5)
    env.reset(seed=0)
    try:
        with pytest.raises(ConfigError) as ei:
            env.watch(**kw)
        assert str(ei.value) == piece or str(ei.value).startswith(piece), str(ei.value)
        assert "\n" not in str(ei.value) and env.unwrapped._watcher is None
    finally:
        env.close()


@pytest.mark.parametrize("reference", ["figure8", "waypoints"])
def test_expert_tracks_every_reference(reference):
    env = qg.QuadEnv("track", reference=reference, **_SHORT["track"])  # a second to settle, the last judged
    _, terminated, errs, _ = _fly(env, qg.expert("pid", env), seed=2)
    assert not terminated and errs[-1000:].mean() < _SUCCESS["track"]
    kinds = {"figure8": "figure8", "waypoints": "waypoints"}
    assert env.episode_config().trajectory.kind == kinds[reference]


def _doc_examples():
    import re
    from pathlib import Path

    text = (Path(__file__).resolve().parents[2] / "docs" / "gym.md").read_text()
    return re.findall(r"```python\n# example: (\S+)\n(.*?)```", text, re.S)


# the examples that fly whole episodes step by step from Python (8,000-13,000 env steps at about
# 0.5-1 ms each, the env's per-step Python cost; the demonstrations' waypoint reference is sampled
# in numpy at each step): the full suite runs them, the fast tier the short ones
_LONG_EXAMPLES = {"expert", "demonstrations", "imitation"}


@pytest.mark.parametrize(("name", "code"), [pytest.param(n, c, id=n, marks=[pytest.mark.slow] if n in _LONG_EXAMPLES
                                                         else []) for n, c in _doc_examples()])
def test_docs_examples_run(name, code):
    exec(compile(code, f"docs/gym.md:{name}", "exec"), {"__name__": "__docs__"})


def test_docs_name_every_task_action_space_and_reward_weight():
    from pathlib import Path

    text = (Path(__file__).resolve().parents[2] / "docs" / "gym.md").read_text()
    assert len(_doc_examples()) >= 4 and _LONG_EXAMPLES <= {n for n, _ in _doc_examples()}
    for word in (*qg.TASKS, *qg.ACTION_SPACES, *qg.ENV_IDS, *(f"`{k}` = " for k in qg.REWARD_DEFAULTS)):
        assert word in text, word


@pytest.mark.parametrize("name", ["cf2", "hex_x", "x2", "x250"])
def test_user_mjcf_airframes_fly(name):
    """Any MJCF airframe by path: the pid expert holds each bundled one through the rate loop."""
    from quad_mj.paths import bundled_models

    env = qg.QuadEnv("hover", "thrust_rates", model=bundled_models()[name], duration=2.0)  # settled within 1 s
    assert env.airframe.source.endswith(f"{name}/scene.xml")
    _, terminated, errs, _ = _fly(env, qg.expert("pid", env), seed=0)
    assert not terminated and errs[-1000:].mean() < _SUCCESS["hover"]


def test_control_ticks_hold_the_action_over_several_ticks():
    env = qg.QuadEnv("hover", control_ticks=10, duration=3.0)
    assert env.dt == pytest.approx(0.01) and env.n_steps == 300
    _, terminated, errs, info = _fly(env, qg.expert("se3", env), seed=0)
    assert not terminated and len(errs) == 300 and errs[-100:].mean() < _SUCCESS["hover"]
    assert env.sim.step_index == 3000 and env.time == pytest.approx(3.0)
