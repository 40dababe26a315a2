"""What the controller sees: the true state plus sensor noise, a gyro bias that drifts, and a delay.

Per control tick (period ``dt``), on the state vector in :class:`quad_mj.types.State` slot
order (20,):

* position, velocity and the ZYX Euler angles get white noise of standard deviations
  ``pos_std`` (m), ``vel_std`` (m/s), ``att_std`` (rad), each sample independent;
* the body rates are a gyro's: ``p_meas = p + b + n``, white noise ``n`` of standard
  deviation ``gyro_noise_density / sqrt(dt)`` (the discrete form of a continuous noise
  density in rad/s/sqrt(Hz), Kalibr's IMU noise model), and a bias ``b`` that starts at a
  turn-on value drawn with ``gyro_bias_std`` and walks as ``b_{k+1} = b_k +
  gyro_bias_walk sqrt(dt) n_k`` (rad/s^2/sqrt(Hz));
* the Euler-angle rates and the quaternion are recomputed from the noisy angles and rates,
  so the measurement is one consistent state;
* with ``delay_ticks = k`` the controller gets the measurement of k ticks earlier (the
  first k ticks repeat the first measurement): a measurement-to-actuation delay of
  ``k dt``.

The time slot is kept exact. Random numbers come from the run's generator, drawn per
chunk of ticks outside the compiled loop (:meth:`Sensors.draw`), so a run is reproducible
bit for bit from its seed.

Presets (``preset``), each field's source in its comment:

* ``mocap``: a motion-capture system (Vicon / OptiTrack class) with the vehicle's gyro for
  the body rates;
* ``onboard``: an onboard estimator (EKF fusing IMU with GNSS or optical flow) of a small
  multirotor, same gyro, an imperfectly calibrated turn-on bias.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from quad_mj.cfgbase import check
from quad_mj.jit import njit

__all__ = ["SensorsCfg", "PRESETS", "Sensors", "sense_tick", "sense_core", "sense_lane", "sensors_size", "delay_line",
           "delay_read", "NP", "NNOISE", "SB"]

_GYRO_ARW = 0.30 / 60.0 * math.pi / 180.0
"""MPU-6000 angular random walk, 0.30 deg/sqrt(h), in rad/s/sqrt(Hz) (AirSim's SimpleImuParams, after
Greenheck 2009 and the InvenSense datasheet)."""
_GYRO_WALK = 4.6 / 3600.0 * math.pi / 180.0 / math.sqrt(500.0)
"""MPU-6000 bias stability 4.6 deg/h over tau = 500 s as a random-walk density, rad/s^2/sqrt(Hz)."""

PRESETS: dict[str, dict[str, float]] = {
    "mocap": {
        "pos_std": 0.0005,  # m: RotorPy's default motion capture, "based on real data from Vicon"
        "vel_std": 0.001,  # m/s: idem
        "att_std": 0.0005,  # rad: idem
        "gyro_noise_density": _GYRO_ARW,
        "gyro_bias_walk": _GYRO_WALK,
        "gyro_bias_std": 0.0,  # calibrated at start-up
    },
    "onboard": {
        "pos_std": 0.02,  # m: EKF with GNSS-RTK / optical flow, small multirotor (project choice, order of PX4 EKF2)
        "vel_std": 0.05,  # m/s: idem
        "att_std": math.radians(0.5),  # rad: idem
        "gyro_noise_density": _GYRO_ARW,
        "gyro_bias_walk": _GYRO_WALK,
        "gyro_bias_std": math.radians(0.5),  # rad/s: residual turn-on bias after a quick calibration
    },
}
_FIELDS = ("pos_std", "vel_std", "att_std", "gyro_noise_density", "gyro_bias_walk", "gyro_bias_std")


@dataclasses.dataclass
class SensorsCfg:
    """Measurement noise and delay between the plant and the controller (off by default)."""

    preset: str = "none"
    """``none`` (exact state), ``mocap``, ``onboard`` or ``custom`` (the fields below)."""
    pos_std: float = 0.0
    """Position white noise, m (custom)."""
    vel_std: float = 0.0
    """Velocity white noise, m/s (custom)."""
    att_std: float = 0.0
    """Roll, pitch, yaw white noise, rad (custom)."""
    gyro_noise_density: float = 0.0
    """Body-rate white noise density, rad/s/sqrt(Hz) (custom)."""
    gyro_bias_walk: float = 0.0
    """Gyro bias random walk, rad/s^2/sqrt(Hz) (custom)."""
    gyro_bias_std: float = 0.0
    """Standard deviation of the gyro's turn-on bias, rad/s (custom)."""
    delay_ticks: int = 0
    """Measurement-to-actuation delay in control ticks (any preset)."""

    def validate(self, path: str) -> None:
        check(self.preset in ("none", "custom", *PRESETS), f"{path}.preset",
              f"must be none, mocap, onboard or custom; got '{self.preset}'")
        for k in _FIELDS:
            v = getattr(self, k)
            check(math.isfinite(v) and v >= 0, f"{path}.{k}", f"must be finite and >= 0, got {v}")
            check(self.preset == "custom" or v == 0, f"{path}.{k}",
                  f"is set, but preset '{self.preset}' fixes it: use preset: custom")
        check(0 <= self.delay_ticks <= 1000, f"{path}.delay_ticks", f"must be in 0..1000, got {self.delay_ticks}")

    def levels(self) -> dict[str, float]:
        """The six noise levels in force (the preset's, or the fields for custom)."""
        if self.preset in PRESETS:
            return dict(PRESETS[self.preset])
        return {k: (getattr(self, k) if self.preset == "custom" else 0.0) for k in _FIELDS}

    @property
    def enabled(self) -> bool:
        return self.delay_ticks > 0 or any(v > 0 for v in self.levels().values())


# P: [pos_std, vel_std, att_std, rate_std (per sample), bias step std (per tick), k, n_ring]
NP = 7
NNOISE = 12
"""Standard normals per tick: 3 position, 3 velocity, 3 angles, 3 gyro (+3 bias steps: 15)."""


SB = NP + 3
"""Start of the delay ring in a lane's sensor block: [P (NP) | gyro bias (3) | ring (n_ring * 20)]."""


def sensors_size(delay_ticks: int) -> int:
    """Length of one lane's sensor block (:func:`sense_lane`) for a delay of delay_ticks ticks."""
    return SB + 20 * (delay_ticks + 1)


@njit
def delay_read(ring: np.ndarray, ro: int, n_ring: int, width: int, k: int, tick: int, out: np.ndarray,
               oo: int) -> None:
    """The value written k ticks ago into a ring of n_ring >= k + 1 slots of ``width`` floats at
    ring[ro:], copied to out[oo:oo+width]; before k ticks have passed, the first one (tick 0)."""
    src = tick - k if tick >= k else 0
    rs = ro + (src % n_ring) * width
    for i in range(width):
        out[oo + i] = ring[rs + i]


@njit
def delay_line(x: np.ndarray, xo: int, ring: np.ndarray, ro: int, n_ring: int, width: int, k: int, tick: int,
               out: np.ndarray, oo: int) -> None:
    """A delay of exactly k ticks: store x[xo:xo+width] as tick ``tick``'s slot, then
    :func:`delay_read`. Ticks must come in order 0, 1, 2, ...; k = 0 copies x through."""
    w = ro + (tick % n_ring) * width
    for i in range(width):
        ring[w + i] = x[xo + i]
    delay_read(ring, ro, n_ring, width, k, tick, out, oo)


@njit
def sense_core(st: np.ndarray, so: int, P: np.ndarray, po: int, bias: np.ndarray, bo: int, noise: np.ndarray,
               no: int, ring: np.ndarray, ro: int, tick: int, out: np.ndarray, oo: int) -> None:
    """One tick's measurement: true state st[so:so+20] -> what the controller sees, out[oo:oo+20].

    P[po:po+NP]: levels (see above); bias[bo:bo+3]: the gyro bias, advanced here;
    noise[no:no+15]: this tick's standard normals (a row of the chunk's :meth:`Sensors.draw`);
    ring[ro:ro+n_ring*20]: the last n_ring measurements, for the delay (slot tick % n_ring);
    tick: the control tick's index from 0. out may be st itself (in place). Allocates nothing.
    """
    t = st[so]
    n_ring = int(P[po + 6])
    w = ro + (tick % n_ring) * 20
    ring[w] = t
    for i in range(3):
        ring[w + 1 + i] = st[so + 1 + i] + P[po] * noise[no + i]
        ring[w + 4 + i] = st[so + 4 + i] + P[po + 1] * noise[no + 3 + i]
        ring[w + 7 + i] = st[so + 7 + i] + P[po + 2] * noise[no + 6 + i]
        ring[w + 13 + i] = st[so + 13 + i] + bias[bo + i] + P[po + 3] * noise[no + 9 + i]
        bias[bo + i] += P[po + 4] * noise[no + 12 + i]
    roll, pitch, yaw = ring[w + 7], ring[w + 8], ring[w + 9]
    if not -math.pi < yaw <= math.pi:  # yaw stays in (-pi, pi]
        yaw = math.pi - (math.pi - yaw) % (2.0 * math.pi)
        ring[w + 9] = yaw
    p, q, r = ring[w + 13], ring[w + 14], ring[w + 15]
    sr, cr = math.sin(roll), math.cos(roll)
    cp, tp = math.cos(pitch), math.tan(pitch)
    ring[w + 10] = p + (sr * q + cr * r) * tp
    ring[w + 11] = cr * q - sr * r
    ring[w + 12] = (sr * q + cr * r) / cp
    cy, sy = math.cos(0.5 * yaw), math.sin(0.5 * yaw)
    cpp, spp = math.cos(0.5 * pitch), math.sin(0.5 * pitch)
    crr, srr = math.cos(0.5 * roll), math.sin(0.5 * roll)
    ring[w + 16] = crr * cpp * cy + srr * spp * sy
    ring[w + 17] = srr * cpp * cy - crr * spp * sy
    ring[w + 18] = crr * spp * cy + srr * cpp * sy
    ring[w + 19] = crr * cpp * sy - srr * spp * cy
    delay_read(ring, ro, n_ring, 20, int(P[po + 5]), tick, out, oo)
    out[oo] = t  # the controller's clock is exact


@njit
def sense_tick(st: np.ndarray, so: int, P: np.ndarray, bias: np.ndarray, noise: np.ndarray, no: int,
               ring: np.ndarray, tick: int, out: np.ndarray, oo: int) -> None:
    """:func:`sense_core` with the levels P (NP,), the bias (3,) and the ring (n_ring * 20,) as arrays of their own."""
    sense_core(st, so, P, 0, bias, 0, noise, no, ring, 0, tick, out, oo)


@njit
def sense_lane(st: np.ndarray, so: int, W: np.ndarray, wo: int, noise: np.ndarray, no: int, tick: int,
               out: np.ndarray, oo: int) -> None:
    """:func:`sense_core` on one lane's sensor block W[wo:wo+sensors_size(k)] ([P | bias | ring],
    filled by :meth:`Sensors.fill_block`): the form the runner's per-lane step calls."""
    sense_core(st, so, W, wo, W, wo + NP, noise, no, W, wo + SB, tick, out, oo)


class Sensors:
    """The measurement model of one run (see the module docstring).

    Args:
      cfg: the run's :class:`SensorsCfg`.
      dt: control period, s.
      rng: the run's generator.
    """

    def __init__(self, cfg: SensorsCfg, dt: float, rng: np.random.Generator) -> None:
        self.cfg, self.dt, self.rng = cfg, dt, rng
        lv = cfg.levels()
        self.P = np.array([lv["pos_std"], lv["vel_std"], lv["att_std"], lv["gyro_noise_density"] / math.sqrt(dt),
                           lv["gyro_bias_walk"] * math.sqrt(dt), float(cfg.delay_ticks), float(cfg.delay_ticks + 1)])
        self.bias = np.zeros(3)
        """(3,) the gyro bias now, rad/s (body frame)."""
        self.ring = np.zeros((cfg.delay_ticks + 1) * 20)
        self.reset()

    def reset(self) -> None:
        """Back to t = 0: a new turn-on bias, an empty delay line."""
        self.bias[:] = self.cfg.levels()["gyro_bias_std"] * self.rng.standard_normal(3)
        self.ring[:] = 0.0

    @property
    def block_size(self) -> int:
        """Length of this run's lane sensor block (:func:`sensors_size`)."""
        return sensors_size(self.cfg.delay_ticks)

    def fill_block(self, W: np.ndarray, wo: int = 0) -> None:
        """Write the levels, the turn-on bias and an empty ring into W[wo:wo+block_size] (a lane's
        sensor block for :func:`sense_lane`; the kernel then advances the bias there)."""
        W[wo : wo + NP] = self.P
        W[wo + NP : wo + SB] = self.bias
        W[wo + SB : wo + self.block_size] = 0.0

    def draw(self, n_ticks: int) -> np.ndarray:
        """The standard normals of the next n_ticks ticks, flat (n_ticks * 15,)."""
        return self.rng.standard_normal(n_ticks * (NNOISE + 3))

    def measure(self, states: np.ndarray, tick0: int = 0) -> np.ndarray:
        """What the controller sees for true states (K, 20) at ticks tick0.. (a new (K, 20) array)."""
        K = states.shape[0]
        noise = self.draw(K)
        out = np.empty((K, 20))
        flat_in, flat_out = np.ascontiguousarray(states).reshape(-1), out.reshape(-1)
        for k in range(K):
            sense_tick(flat_in, 20 * k, self.P, self.bias, noise, 15 * k, self.ring, tick0 + k, flat_out, 20 * k)
        return out
