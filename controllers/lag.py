"""The actuator rule: the cascade's bandwidths follow the motors and the measurement delay.

The paper's gains assume ideal actuators. With a first-order motor of time constant tau and
a measurement delay T_d, the attitude loop sees the lag ``e^{-s T_d} / (1 + tau s)`` between
its command and the angular acceleration. The rule (docs/airframes.md, "The actuator rule",
derives it) is computed once, when the controller is built:

1. **The attitude loop, linearised at the origin.** On a channel, ``s = e' + alpha e`` and
   ``u = -lambda s`` make the loop ``L(p) = lambda (p + alpha) / p^2`` about a double
   integrator: a PD with ``k_d = lambda``, ``k_p = lambda alpha``. Its crossover is
   ``w_c = sqrt((k_d^2 + sqrt(k_d^4 + 4 k_p^2)) / 2)`` and its phase margin
   ``PM_0 = atan(w_c / alpha)``. The terminal terms beta sig(e)^{q/r}, delta sig(s)^{q/r}
   have unbounded slope at 0 (errata): their describing-function gain grows without bound as
   the amplitude falls, so with ANY lag they limit-cycle. Under a lag the rule therefore
   gives them a boundary layer ``eps`` (``linear_zone``) at which their slope equals the
   linear one (``beta eps^{q/r-1} = alpha``; the delta term's layer in s likewise,
   ``delta eps_s^{q/r-1} = lambda``), and uses the slopes at the origin,
   ``alpha + beta eps^{q/r-1} = 2 alpha``, ``lambda + delta eps_s^{q/r-1} = 2 lambda``.
2. **Timescale separation by phase margin.** Scaling time by k (``alpha, beta, lambda ->
   k alpha, k beta, k lambda``, ``delta -> k^{2-q/r} delta``, ``eta -> k^2 eta``) moves the
   crossover to ``k w_c`` and keeps the phase margin. The lag costs ``atan(w tau) + w T_d``
   at w, so the fastest crossover that keeps ``PM_min`` is the root of
   ``atan(w tau) + w T_d = PM_0 - PM_min``; ``k_att = min(1, w / w_c)``.
3. **The position loop stays below the attitude loop** by the paper's own ratio
   ``N = w_c,att / w_c,pos`` of its printed gains (1.98): ``k_pos = k_att`` for x and y, so
   the ratio is kept. z commands the thrust through the same motors: it gets its own k from
   step 2 with its own gains (the position set).
4. **Tilt.** The attitude loop's surface asks ``surface_decel(theta)`` (Eq 2.9) of a tilt
   step; slower gains ask less, so the authority tilt limit
   (:func:`quad_mj.controllers.cascade.authority_tilt_limit`) is evaluated with the scaled gains
   (it can only rise, never above ``max_tilt_deg``). The cascade has no separate rate limit: the
   scaled surface is what bounds the commanded rates.

For ideal motors and no delay (tau = T_d = 0) nothing changes: the rule returns k = 1 and
no layer, and the controller is built exactly as before (the paper scenario's logs are
bit-identical; ``tests/unit/test_lag_rule.py``).
"""

from __future__ import annotations

import dataclasses
import math

from quad_mj.cfgbase import check
from quad_mj.controllers.sliding import ChannelGains

__all__ = ["ActuatorsCfg", "LoopPlan", "LagPlan", "crossover", "lag_plan", "scaled_gains", "paper_separation"]


@dataclasses.dataclass
class ActuatorsCfg:
    """The actuator rule (:mod:`quad_mj.controllers.lag`) and the lag compensation (a robust option)."""

    rule: bool = True
    """Scale the cascade's gains to the motors' time constant and the measurement delay (no effect
    on ideal motors without delay)."""
    phase_margin_deg: float = 45.0
    """Phase margin the attitude (and z) loop keeps against the lag, degrees."""
    delay: float | None = None
    """Measurement-to-actuation delay the rule assumes, s. None: the sensors' (sensors.delay_ticks
    control ticks; the runner fills it in)."""
    lag_compensation: bool = False
    """Robust option: a lead ``(1 + T p) / (1 + r T p)`` on the z and attitude commands, T = the
    motors' time constant plus the delay, cancelling most of the lag (the rule then sees r T)."""
    lead_ratio: float = 0.25
    """r of the lead: the lag left after compensation, as a fraction of T (0 < r < 1)."""

    def validate(self, path: str) -> None:
        check(10.0 <= self.phase_margin_deg <= 80.0, f"{path}.phase_margin_deg",
              f"must be in [10, 80] degrees, got {self.phase_margin_deg}")
        check(self.delay is None or (math.isfinite(self.delay) and 0 <= self.delay <= 1.0), f"{path}.delay",
              f"must be null (from sensors.delay_ticks) or a delay in [0, 1] s, got {self.delay}")
        check(math.isfinite(self.lead_ratio) and 0.01 <= self.lead_ratio < 1.0, f"{path}.lead_ratio",
              f"must be in [0.01, 1), got {self.lead_ratio}")


def crossover(kd: float, kp: float) -> float:
    """Crossover of the PD loop ``(kd p + kp) / p^2``, rad/s (|L(jw)| = 1)."""
    return math.sqrt((kd * kd + math.sqrt(kd**4 + 4.0 * kp * kp)) / 2.0)


def _layer(gain: float, lin: float, qr: float) -> float:
    """The width eps at which ``gain sig(x)^{q/r}``'s slope ``gain eps^{q/r-1}`` equals ``lin``."""
    return (gain / lin) ** (1.0 / (1.0 - qr)) if gain > 0 else 0.0


@dataclasses.dataclass(frozen=True)
class LoopPlan:
    """What the rule does to one loop: the time scale k, the boundary layer and the bandwidths."""

    k: float
    """Time scale of the gains (1: unchanged)."""
    linear_zone: float
    """Boundary layer of the surface's terminal term beta sig(e)^{q/r}, in e (the config's if set)."""
    boundary_layer: float
    """Boundary layer of the switching term delta sig(s)^{q/r}, in s, after scaling (0: none)."""
    w_paper: float
    """Crossover of the loop's gains as given (at the origin, layers included), rad/s."""
    w_used: float
    """Crossover after scaling, rad/s (0: the rule did not act on this loop)."""

    @property
    def active(self) -> bool:
        return self.w_used > 0.0


@dataclasses.dataclass(frozen=True)
class LagPlan:
    """The rule's result for one airframe and config (computed once)."""

    tau: float
    """Motor time constant, s (the largest of the actuators')."""
    delay: float
    """Measurement delay, s."""
    lag: float
    """The lag the loops see after any compensation, s (tau, or lead_ratio tau, plus the delay)."""
    attitude: LoopPlan
    xy: LoopPlan
    z: LoopPlan

    @property
    def active(self) -> bool:
        return self.lag > 0.0


def _loop(g: ChannelGains, tau: float, delay: float, pm_min: float) -> LoopPlan:
    """Steps 1-2 of the rule for one loop's gains."""
    qr = g.qr
    lz = g.linear_zone
    if g.beta > 0 and lz == 0.0:
        lz = _layer(g.beta, g.alpha, qr)
    a_eff = g.alpha + (g.beta * lz ** (qr - 1.0) if g.beta > 0 and lz > 0 else 0.0)
    bl = g.boundary_layer or g.linear_zone
    if g.delta > 0 and bl == 0.0:
        bl = _layer(g.delta, g.lam, qr)
    l_eff = g.lam + (g.delta * bl ** (qr - 1.0) if g.delta > 0 and bl > 0 else 0.0)
    wc = crossover(l_eff, l_eff * a_eff)
    pm0 = math.atan(wc / a_eff)
    budget = pm0 - math.radians(pm_min)
    if budget <= 0:
        return LoopPlan(1.0, lz, bl, wc, wc)

    def loss(w: float) -> float:
        return math.atan(w * tau) + w * delay

    if loss(wc) <= budget:
        w = wc
    else:
        lo, hi = 0.0, wc
        for _ in range(80):
            mid = 0.5 * (lo + hi)
            if loss(mid) <= budget:
                lo = mid
            else:
                hi = mid
        w = lo
    k = w / wc
    return LoopPlan(k, lz, k * bl, wc, w)  # s scales with k: so does its layer


def paper_separation() -> float:
    """The paper's ratio of attitude to position crossover (its printed gains, no layers), > 1."""
    pos = ChannelGains()
    att = ChannelGains(alpha=8.2, beta=2.5, q=3.5, r=7.5, lam=20.0, delta=2.0, eta=14.5)
    return crossover(att.lam, att.lam * att.alpha) / crossover(pos.lam, pos.lam * pos.alpha)


def lag_plan(tau: float, delay: float, position: ChannelGains, attitude: ChannelGains,
             cfg: ActuatorsCfg) -> LagPlan:
    """The rule for motors of time constant ``tau`` s and a delay ``delay`` s (module docstring)."""
    one = LoopPlan(1.0, 0.0, 0.0, 0.0, 0.0)
    t_eff = (cfg.lead_ratio * tau if cfg.lag_compensation else tau)
    d_eff = (cfg.lead_ratio * delay if cfg.lag_compensation else delay)
    lag = t_eff + d_eff
    if not cfg.rule or lag <= 0.0:
        return LagPlan(tau, delay, lag, one, one, one)
    att = _loop(attitude, t_eff, d_eff, cfg.phase_margin_deg)
    z = _loop(position, t_eff, d_eff, cfg.phase_margin_deg)
    w_pos = crossover(position.lam, position.lam * position.alpha)
    xy = LoopPlan(att.k, position.linear_zone, att.k * position.boundary_layer, w_pos, w_pos * att.k)
    return LagPlan(tau, delay, lag, att, xy, z)


def scaled_gains(g: ChannelGains, plan: LoopPlan) -> ChannelGains:
    """The loop's gains with time scaled by plan.k and the plan's boundary layer (module docstring);
    ``g`` itself when the plan changes nothing."""
    k = plan.k
    if not plan.active or (k == 1.0 and plan.linear_zone == g.linear_zone
                           and plan.boundary_layer == g.boundary_layer):
        return g
    return dataclasses.replace(g, alpha=k * g.alpha, beta=k * g.beta, lam=k * g.lam,
                               delta=k ** (2.0 - g.qr) * g.delta, eta=k * k * g.eta,
                               linear_zone=plan.linear_zone, boundary_layer=plan.boundary_layer)
