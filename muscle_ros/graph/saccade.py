"""A brain-stem saccade generator for the CNS slot (``cns.controller: saccade_generator``).

Local-feedback model (Robinson 1975; Jürgens, Becker & Kornhuber 1981; Scudder 1988):

* **Trigger.** A change of the target θ* (``/cns/target``) is acted on ``latency_s`` later
  (if a saccade is running, after it ends). The desired displacement is Δ = θ* − N, N the
  eye-position command (the neural integrator's output, i.e. where the CNS believes the
  eye is).
* **Burst with efference copy.** A resettable integrator D (reset to 0 at the trigger)
  integrates the burst B; motor error ME = Δ − D drives the burst neurons

      B = sgn(ME) · min(g |Δ|^b, |ME| / τ_d)      [rad/s]

  a burst that saturates at a peak growing with the planned amplitude (g |Δ|^b: the
  power law of the main sequence, fitted to the norms of
  :mod:`muscle_ros.models.main_sequence`) and falls linearly with the remaining motor
  error (the local feedback: deceleration with time constant τ_d). This is our variant of
  the saturating ME → burst characteristic of Scudder (1988) (B_max (1 − e^{−ME/e₀})),
  whose exponential tail makes durations far longer than Carpenter's law at every
  amplitude (docs/physiology.md § Saccade generator). The burst ends (omnipause neurons
  resume) when |ME| ≤ ``burst_end_rad``. The same burst feeds the neural integrator,
  N' = B, so the step follows the pulse. D and N move by the exact travel of a tick
  (:meth:`SaccadeGeneratorBlock.burst_travel`), not an Euler step.
* **Motoneurons: pulse–slide–step**, from the CNS's internal model of the plant
  (:class:`PlantModel`: the same F_ISO, F_V, activation time constants and orbit as the
  blocks it drives — a calibrated model, as cerebellar adaptation is held to keep it):
  - *step* (no burst): the rates that hold the eye at N + b in a steady state,
    α_i = clip(α_c + d_i u(N + b)), u(θ) the static inverse of the torque balance of the
    two F_ISO against the orbital elasticity, solved once at construction;
  - *pulse* (burst on): the agonist gets the rate whose force, reduced by F_V at ω = B,
    balances the antagonist, the orbital elasticity k N and viscosity β B: the eye moves
    at ω = B; the antagonist pauses (0 pps);
  - both go through an inverse of the muscles' activation dynamics: the rate sent is
    120·u with u = â + (a* − â)·max(τ/T, 1), a* the wanted activation (rate/120), â the
    internal-model activation, T = ``tracking_time_s`` (stepped exactly over a tick,
    :meth:`SaccadeGeneratorBlock.drive`). At the pulse onset u exceeds 1:
    motoneuron rates above 120 pps (up to ``burst_rate_max``), which the muscle's
    excitation saturates. When the burst stops, the drive relaxes from the pulse to the
    step as â approaches the step's activation: the *slide*.
* **Slow calibration from spindles.** During fixation only — from ``calibration_delay_s``
  after a saccade, then every ``calibration_period_s`` — the eye angle is decoded from the
  Spindle II rates of both muscles (hold mode, the decoder of
  :class:`~muscle_ros.graph.cns.SpindleDecoder`). A read counts only if the two muscles' angles
  agree within ``cns.gate_rad`` (both II in their settled hold mode; after a saccade the
  shortened muscle's II needs ≈ 2 s, its slow pole p̲ = 2.858 s⁻¹); it sets the bias
  target b* ← clip(b + g (N − θ̂), ±b_max). The step bias b moves towards b* at most
  ``calibration_rate_rad_s``, slow enough that the eye's drift stays inside the spindles'
  dead-band and the next read is valid again. Spindles are not read during saccades.

Ports: the CNS slot's (SpindleDecoder) — inputs ``/cns/target`` and ``/<muscle>/spindle_ii``, outputs
``/<muscle>/alpha`` and ``/<muscle>/gamma``. Units: θ, N, Δ, D, ME, b [rad]; B [rad/s];
α [pps]; a [1]; time [s]. Bad input: a NaN/±inf target or II rate is replaced by the last
valid value and counted (docs/reliability.md), as in CnsBlock; a finite target beyond
``angle_limit_rad`` is clipped to it.
"""
from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from ..models.activation import activation_step, excitation
from ..models.domain import ALPHA_RANGE
from ..models.force_velocity import FV_SETS, force_velocity
from .blocks import LENGTH_RANGE, Counters, muscle_model
from .burst import gated
from .cns import SpindleDecoder
from .schema import ConfigError

GRID_STEP_RAD = math.radians(0.1)
"""Resolution of the static-inverse table u(θ) [rad]."""
BISECTIONS = 48


class PlantModel:
    """The CNS's internal model of the plant: the muscles' forces (F_ISO, F_V, activation
    time constants, from the same config the muscle blocks are built from) and the orbit."""

    def __init__(self, muscles, radius, stiffness, damping):
        if len(muscles) != 2 or {m["direction"] for m in muscles} != {1, -1}:
            raise ConfigError("cns.controller saccade_generator: needs exactly two muscles, "
                              "one of each direction")
        lengths = {m["optimal_length"] for m in muscles}
        if len(lengths) != 1:
            raise ConfigError("cns.controller saccade_generator: muscles must share "
                              "optimal_length")
        self.muscles = sorted(muscles, key=lambda m: -m["direction"])   # (+1, −1)
        self.models = [muscle_model(m["model"]) for m in self.muscles]
        self.radius, self.stiffness, self.damping = radius, stiffness, damping
        self.optimal_length = lengths.pop()
        self.arms = [m["direction"] * radius / self.optimal_length for m in self.muscles]
        self.time_constants = [(m["activation_time_constant_s"],
                                m["deactivation_time_constant_s"]) if m["activation"] else None
                               for m in self.muscles]

    def length(self, i, theta):
        """L_i(θ) [L/L_o], clipped to the model's range like the muscle block."""
        L = self.muscles[i]["neutral_length"] - self.arms[i] * theta
        if L.__class__ is float:        # pulse_rate's bisection: no numpy on scalars
            return min(max(L, LENGTH_RANGE[0]), LENGTH_RANGE[1])
        return np.clip(L, *LENGTH_RANGE)

    def force(self, i, alpha, theta):
        """Isometric F_o F_ISO(α, L_i(θ)) [N], α clipped to [0, 120] pps (floats or arrays)."""
        rate = (min(max(alpha, ALPHA_RANGE[0]), ALPHA_RANGE[1]) if alpha.__class__ is float
                else np.clip(alpha, *ALPHA_RANGE))
        return self.muscles[i]["max_force"] * self.models[i].net_force(rate,
                                                                       self.length(i, theta))

    def force_velocity(self, i, theta, speed):
        """F_V of muscle i when the eye turns at ``speed`` [rad/s] (signed, θ̇) at θ."""
        if not self.muscles[i]["force_velocity"]:
            return 1.0
        return force_velocity(float(self.length(i, theta)), -self.arms[i] * speed,
                              FV_SETS[self.muscles[i]["force_velocity_set"]])

    def torque(self, u, theta, co_contraction):
        """R Σ d_i sat₀(F_i(clip(α_c + d_i u))) − k θ at rest [N·m]."""
        tau = -self.stiffness * theta
        for i, m in enumerate(self.muscles):
            alpha = np.clip(co_contraction + m["direction"] * u, *ALPHA_RANGE)
            tau = tau + m["direction"] * self.radius * np.maximum(self.force(i, alpha, theta), 0.0)
        return tau


def _bisect(f, lo, hi):
    """Vectorized bisection of an increasing f on [lo, hi] (arrays)."""
    lo, hi = np.array(lo, dtype=float), np.array(hi, dtype=float)
    for _ in range(BISECTIONS):
        mid = 0.5 * (lo + hi)
        up = f(mid) > 0.0
        hi = np.where(up, mid, hi)
        lo = np.where(up, lo, mid)
    return 0.5 * (lo + hi)


class SaccadeState(NamedTuple):
    k: int                 # tick
    goal: float            # θ* of the saccade being made or last made [rad]
    pending_since: int     # tick a new target was seen (−1: none)
    active: bool           # burst on
    desired: float         # Δ [rad]
    displacement: float    # D [rad]
    command: float         # N [rad]
    activation: tuple      # internal-model activation â of the (+1, −1) muscles [1]
    bias: float            # b [rad]
    bias_target: float     # b* [rad]
    fixation: int          # ticks since the last burst ended
    burst: float           # B of this tick [rad/s]
    held: tuple            # last valid inputs (SpindleDecoder.inputs order)
    counters: Counters


class SaccadeGeneratorBlock:
    """Burst generator with efference copy, pulse–slide–step motoneurons (module doc)."""

    def __init__(self, muscles, radius, stiffness, damping, optimal_length_mm,
                 reference_length, initial_angle, co_contraction, gamma, latency_s,
                 burst_gain, burst_exponent, burst_decay_s, burst_end_rad, burst_rate_max,
                 tracking_time_s,
                 calibration_delay_s, calibration_period_s, calibration_gain,
                 calibration_limit_rad, calibration_rate_rad_s, gate_rad, angle_limit_rad):
        self.name = "cns"
        self.plant = PlantModel(muscles, radius, stiffness, damping)
        # the spindle decoder works in L/L_o per rad: the moment arm over L_o
        self.decoder = SpindleDecoder(muscles, radius / self.plant.optimal_length,
                                      optimal_length_mm, reference_length, gamma)
        self.inputs, self.outputs = self.decoder.inputs, self.decoder.outputs
        self.names = [m["name"] for m in self.plant.muscles]      # (+1, −1)
        self.co_contraction, self.gamma = co_contraction, gamma
        self.latency_s = latency_s
        self.burst_gain, self.burst_exponent = burst_gain, burst_exponent
        self.burst_decay = burst_decay_s
        self.burst_end, self.rate_max = burst_end_rad, burst_rate_max
        self.tracking_time = tracking_time_s
        self.calibration = (calibration_delay_s, calibration_period_s, calibration_gain,
                            calibration_limit_rad)
        self.calibration_rate, self.gate = calibration_rate_rad_s, gate_rad
        self.initial_angle = initial_angle
        self._step_table(angle_limit_rad)

    # -- internal model ------------------------------------------------------------------
    def _step_table(self, limit):
        n = int(round(limit / GRID_STEP_RAD))
        theta = np.arange(-n, n + 1) * GRID_STEP_RAD
        top = ALPHA_RANGE[1]
        f = lambda u: self.plant.torque(u, theta, self.co_contraction)  # noqa: E731
        lo, hi = f(np.full_like(theta, -top)), f(np.full_like(theta, top))
        bad = ~((lo <= 0.0) & (hi >= 0.0))
        if bad.any():
            worst = float(np.min(np.abs(theta[bad])))
            raise ConfigError(f"cns.angle_limit_rad: {limit!r} is not reachable: no static "
                              f"rates hold the eye at |θ| = {worst:.4f} rad "
                              f"({math.degrees(worst):.1f}°) with this plant")
        self.theta_grid = theta
        self.u_grid = _bisect(f, np.full_like(theta, -top), np.full_like(theta, top))
        self.angle_limit = limit
        # the rate of each muscle's largest isometric force at each angle (F_ISO is not
        # monotonic in α near 120 pps at short lengths)
        alphas = np.linspace(*ALPHA_RANGE, 241)
        self.peak_rate = [alphas[np.argmax([self.plant.force(i, a, theta) for a in alphas],
                                           axis=0)] for i in range(2)]

    def hold_rates(self, theta):
        """(α₊, α₋): steady rates that hold θ [rad] → [pps] (the step)."""
        u = float(np.interp(theta, self.theta_grid, self.u_grid))
        return (min(max(self.co_contraction + u, 0.0), ALPHA_RANGE[1]),
                min(max(self.co_contraction - u, 0.0), ALPHA_RANGE[1]))

    def pulse_rate(self, theta, burst, antagonist_activation):
        """Agonist rate [pps] whose isometric force, reduced by F_V at ω = B, balances the
        antagonist (activation â, lengthening), the orbital elasticity and viscosity at
        θ = N: the eye moves at ω = B. Beyond the agonist's strongest rate: that rate."""
        p = self.plant
        (ag, ant), sign = ((0, 1), 1.0) if burst > 0 else ((1, 0), -1.0)
        f_ant = max(float(p.force(ant, ALPHA_RANGE[1] * antagonist_activation, theta)), 0.0)
        # along the movement: the elasticity loads (θ on the far side) or helps (near side)
        need = (f_ant * p.force_velocity(ant, theta, burst)
                + (sign * p.stiffness * theta + p.damping * abs(burst)) / p.radius)
        fv = p.force_velocity(ag, theta, burst)
        top = float(np.interp(theta, self.theta_grid, self.peak_rate[ag]))
        if float(p.force(ag, top, theta)) * fv <= need:
            return top
        lo, hi = 0.0, top
        if float(p.force(ag, lo, theta)) * fv >= need:
            return lo
        for _ in range(BISECTIONS // 2):
            mid = 0.5 * (lo + hi)
            if float(p.force(ag, mid, theta)) * fv > need:
                hi = mid
            else:
                lo = mid
        return 0.5 * (lo + hi)

    def burst_travel(self, error, peak, dt):
        """|ΔD| over one tick of Ḋ = min(peak, |ME|/τ_d), ME = Δ − D, from |ME| = ``error``
        [rad]: exact (the burst at its peak until |ME| = peak·τ_d, then ME decays as
        e^{−t/τ_d}), so the saccade does not depend on the tick (docs/numerics.md)."""
        knee = peak * self.burst_decay                  # |ME| where the peak ends
        flat = min(max(error - knee, 0.0) / peak, dt)   # time at the peak within the tick
        rest = error - peak * flat                      # |ME| when the decay starts
        return peak * flat - rest * math.expm1(-(dt - flat) / self.burst_decay)

    def drive(self, i, activation, rate, dt):
        """(rate to send [pps], â after this tick): the inverse of muscle i's activation
        dynamics, stepped exactly. In continuous time the drive is u = â + (a* − â)·g,
        g = max(τ/T, 1), a* = ``rate``/120, T = ``tracking_time_s``: â approaches a* as
        e^{−g t/τ}; while u is beyond the excitation's range [0, 1] the muscle is driven at
        that bound (â → 1 or 0 with τ) until the law comes back into range. Over a tick:
        â' at the end of that path, and the rate held over the tick that takes â to â' (the
        exact activation step, inverted), so the drive does not depend on the tick
        (docs/numerics.md). A tick at the bound throughout sends the law's own rate (above
        120 pps at a pulse onset, up to ``burst_rate_max``; the excitation saturates)."""
        tc = self.plant.time_constants[i]
        if tc is None:                   # no activation dynamics: the force follows the rate
            return rate, min(rate, ALPHA_RANGE[1]) / ALPHA_RANGE[1]
        top = ALPHA_RANGE[1]
        wanted = rate / top
        rising = wanted > activation
        tau = tc[0] if rising else tc[1]
        gain = max(tau / self.tracking_time, 1.0)
        law = activation + (wanted - activation) * gain
        start, flat = activation, 0.0                   # flat: time at the bound
        if (law > 1.0) if rising else (law < 0.0):
            bound = 1.0 if rising else 0.0
            knee = (wanted * gain - bound) / (gain - 1.0)   # â where the law leaves the bound
            # a* at the bound itself (a pause, a* = 0): the law never leaves it
            flat = (tau * math.log((activation - bound) / (knee - bound)) if knee != bound
                    else math.inf)
            if flat >= dt:
                alpha = min(max(top * law, 0.0), self.rate_max)
                return alpha, activation_step(activation, excitation(alpha), dt, *tc)
            start = knee
        end = wanted + (start - wanted) * math.exp(-(dt - flat) * gain / tau)
        u = activation - (end - activation) / math.expm1(-dt / tau)
        alpha = min(max(top * u, 0.0), self.rate_max)
        return alpha, activation_step(activation, excitation(alpha), dt, *tc)

    # -- block ---------------------------------------------------------------------------
    def initial_state(self) -> SaccadeState:
        held = self.decoder.resting_inputs(self.initial_angle)
        act = tuple(r / ALPHA_RANGE[1] for r in self.hold_rates(self.initial_angle))
        return SaccadeState(0, self.initial_angle, -1, False, 0.0, 0.0, self.initial_angle,
                            act, 0.0, 0.0, 0, 0.0, held, Counters())

    def _commands(self, rates):
        out = {}
        for name, alpha in zip(self.names, rates):
            out[f"{name}.alpha"] = alpha
            out[f"{name}.gamma"] = self.gamma
        return out

    def initial_outputs(self, state):
        return self._commands(self.hold_rates(state.command))

    def _calibrate(self, state, inputs, fixation, dt):
        """→ (b, b*): a spindle read on the calibration ticks of a fixation (module doc),
        and b moved towards b* by at most calibration_rate_rad_s·dt."""
        delay, period, gain, limit = self.calibration
        start, every = int(round(delay / dt)), max(int(round(period / dt)), 1)
        target = state.bias_target
        if gain and fixation >= start and (fixation - start) % every == 0:
            hold = [theta for theta, _, _ in self.decoder.candidates(inputs)]
            if max(hold) - min(hold) <= self.gate:
                estimate = sum(hold) / len(hold)
                target = min(max(state.bias + gain * (state.command - estimate), -limit), limit)
        room = self.calibration_rate * dt
        return state.bias + min(max(target - state.bias, -room), room), target

    def step(self, state: SaccadeState, inputs, dt):
        inputs, held, counters = self.decoder.sanitized(inputs, state.held, state.counters)
        target = min(max(inputs["target"], -self.angle_limit), self.angle_limit)
        k, goal, pending, active, desired, displacement = gated(state, target,
                                                                self.latency_s, dt)
        command = state.command
        burst = 0.0
        if active:
            error = desired - displacement
            if abs(error) <= self.burst_end:
                active = False
            else:
                peak = self.burst_gain * abs(desired) ** self.burst_exponent
                moved = math.copysign(self.burst_travel(abs(error), peak, dt), error)
                burst = moved / dt                      # the tick's mean burst
                displacement += moved
                command += moved
        fixation = 0 if active else state.fixation + 1
        bias, bias_target = (self._calibrate(state, inputs, fixation, dt) if fixation
                             else (state.bias, state.bias_target))
        rates, activation = [0.0, 0.0], list(state.activation)
        if burst:
            ag = 0 if burst > 0 else 1
            # the antagonist pauses; the agonist balances the force it has at the end of
            # this tick, when the eye takes both (its tick-start value would be one tick late)
            rates[1 - ag], activation[1 - ag] = self.drive(1 - ag, activation[1 - ag], 0.0, dt)
            wanted = self.pulse_rate(command, burst, activation[1 - ag])
            rates[ag], activation[ag] = self.drive(ag, activation[ag], wanted, dt)
        else:
            for i, rate in enumerate(self.hold_rates(command + bias)):
                rates[i], activation[i] = self.drive(i, activation[i], rate, dt)
        new = SaccadeState(k, goal, pending, active, desired, displacement, command,
                           tuple(activation), bias, bias_target, fixation, burst, held,
                           counters)
        return new, self._commands(rates)
