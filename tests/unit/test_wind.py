"""The wind field as a specification: Dryden spectra and intensities (MIL-F-8785C /
MIL-HDBK-1797 low altitude), the discrete gust shapes, the constant wind's direction,
and reproducibility from the seed."""

from __future__ import annotations

import math

import numpy as np
import pytest

from quad_mj.errors import ConfigError
from quad_mj.plant.wind import FT, KT, GustCfg, Wind, WindCfg, dryden_params, dryden_psd, gust_profile


def _welch(x: np.ndarray, dt: float, nseg: int) -> tuple[np.ndarray, np.ndarray]:
    """One-sided Welch PSD per Hz (Hann window, 50 % overlap), mean removed per segment."""
    w = np.hanning(nseg)
    step = nseg // 2
    segs = np.lib.stride_tricks.sliding_window_view(x, nseg)[::step]
    segs = segs - segs.mean(axis=1, keepdims=True)
    spec = np.abs(np.fft.rfft(segs * w, axis=1)) ** 2
    psd = spec.mean(axis=0) * 2.0 * dt / (w**2).sum()
    return np.fft.rfftfreq(nseg, dt), psd


def test_dryden_intensities_and_scales_follow_the_low_altitude_formulas() -> None:
    sigma, length = dryden_params("moderate", 10 * FT)
    k = 0.177 + 0.000823 * 10.0
    assert sigma[2] == pytest.approx(0.1 * 30 * KT)
    assert sigma[0] == sigma[1] == pytest.approx(sigma[2] / k**0.4)
    assert length[2] == pytest.approx(10 * FT) and length[0] == pytest.approx(10 / k**1.2 * FT)
    # below 10 ft the model's 10 ft values hold; the levels scale sigma as W20 = 15 / 30 / 45 kt
    assert np.array_equal(dryden_params("moderate", 0.5)[0], sigma)
    assert dryden_params("severe", 3.048)[0][2] / dryden_params("light", 3.048)[0][2] == pytest.approx(3.0)


@pytest.fixture(scope="module")
def turbulence() -> tuple[Wind, np.ndarray, float]:
    """A long seeded moderate-turbulence record in 5 m/s wind: 2^21 steps of 5 ms (2.9 h), in wind axes.

    The filters are sampled exactly at any step, so a coarser step than the physics' 1 ms
    tests the same formulas on a record long enough for a Welch estimate of +-3 %."""
    dt = 0.005
    wind = Wind(WindCfg(speed=5.0, turbulence="moderate"), dt, np.random.default_rng(7))
    return wind, (wind.sample(2**21) - wind.mean) @ wind.axes, dt


@pytest.mark.parametrize("axis", [0, 1, 2], ids=["u", "v", "w"])
def test_dryden_spectrum_matches_the_analytic_psd_within_10_percent(turbulence, axis: int) -> None:
    wind, v, dt = turbulence
    f, psd = _welch(v[:, axis], dt, 2**14)
    analytic = 2.0 * math.pi * dryden_psd(2.0 * math.pi * f, wind.sigma[axis], wind.length[axis], 5.0, axis)
    edges = np.geomspace(0.1, 10.0, 9)  # the band of a small multirotor's loops, 8 log bands
    for lo, hi in zip(edges[:-1], edges[1:]):
        sel = (f >= lo) & (f < hi)
        ratio = psd[sel].mean() / analytic[sel].mean()
        assert abs(ratio - 1.0) < 0.10, f"{lo:.3g}-{hi:.3g} Hz: measured/analytic = {ratio:.3f}"
    assert v[:, axis].std() == pytest.approx(wind.sigma[axis], rel=0.05)


def test_the_same_seed_gives_the_same_bits_whatever_the_chunks() -> None:
    cfg = WindCfg(speed=3.0, direction_deg=30.0, turbulence="light", gusts=[GustCfg(time=0.2, duration=0.3)])
    one = Wind(cfg, 0.001, np.random.default_rng(1)).sample(1000)
    w = Wind(cfg, 0.001, np.random.default_rng(1))
    chunks = np.concatenate([w.sample(n) for n in (1, 333, 2, 664)])
    assert np.array_equal(one, chunks)
    other = Wind(cfg, 0.001, np.random.default_rng(2)).sample(1000)
    assert not np.array_equal(one, other)
    calm = Wind(WindCfg(speed=3.0, gusts=cfg.gusts), 0.001, np.random.default_rng(1))
    first = calm.sample(1000)
    calm.reset()  # back to t = 0: the deterministic parts repeat exactly
    assert np.array_equal(calm.sample(1000), first)


def test_constant_wind_blows_toward_its_heading() -> None:
    v = Wind(WindCfg(speed=6.0, direction_deg=90.0), 0.01, np.random.default_rng(0)).sample(5)
    assert np.allclose(v, [0.0, 6.0, 0.0], atol=1e-12)
    calm = Wind(WindCfg(), 0.01, np.random.default_rng(0)).sample(5)
    assert not WindCfg().enabled and np.array_equal(calm, np.zeros((5, 3)))


@pytest.mark.parametrize("shape", ["one_minus_cosine", "ramp_hold"])
def test_gust_shape_is_exact(shape: str) -> None:
    g = GustCfg(time=1.0, duration=0.5, amplitude=4.0, direction_deg=180.0, vertical=1.0, shape=shape)
    dt = 0.001
    v = Wind(WindCfg(gusts=[g]), dt, np.random.default_rng(0)).sample(3000)
    t = np.arange(3000) * dt
    tau = t - 1.0
    if shape == "one_minus_cosine":
        f = np.where((tau >= 0) & (tau <= 0.5), 0.5 * (1 - np.cos(2 * np.pi * tau / 0.5)), 0.0)
        assert gust_profile(np.array([1.25]), g)[0] == pytest.approx(1.0)  # the peak at T/2
        assert np.all(v[t > 1.5] == 0.0)
    else:
        f = np.where(tau < 0, 0.0, np.where(tau <= 0.5, 0.5 * (1 - np.cos(np.pi * tau / 0.5)), 1.0))
        assert np.all(v[t > 1.5, 0] == pytest.approx(-4.0))
    assert np.array_equal(v[:, 2], f * 1.0)
    assert np.allclose(v[:, 0], -4.0 * f, atol=1e-12) and np.allclose(v[:, 1], 0.0, atol=1e-12)
    assert np.all(v[t < 1.0] == 0.0)


@pytest.mark.parametrize(("cfg", "match"), [
    (WindCfg(speed=-1.0), "wind.speed: must be >= 0"),
    (WindCfg(speed=math.inf), "wind.speed: must be finite"),
    (WindCfg(turbulence="storm"), "wind.turbulence: must be one of"),
    (WindCfg(gusts=[GustCfg(duration=0.0)]), r"wind.gusts\[0\].duration: must be > 0"),
    (WindCfg(gusts=[GustCfg(shape="square")]), r"wind.gusts\[0\].shape"),
])
def test_bad_wind_settings_are_refused_by_key(cfg: WindCfg, match: str) -> None:
    with pytest.raises(ConfigError, match=match):
        cfg.validate("wind")
