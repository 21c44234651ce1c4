"""Oculomotor plant, Eq. 11 with Table 7 (Spirito 2025, §6)."""
import math

import numpy as np
import pytest

from muscle_ros.models import TABLE_7, TABLE_7_ALPHA, ControlModel, EyeParams, EyePlant, EyeState


@pytest.fixture(scope='module')
def eye():
    return EyePlant()


def test_table_7_alpha_is_fraction_of_120(eye):
    # α1 = 0.7·120 = 84 pps, α2 = 0.2·120 = 24 pps
    assert TABLE_7_ALPHA == (84.0, 24.0)
    assert (TABLE_7.inertia, TABLE_7.damping, TABLE_7.radius, TABLE_7.neutral_lengths) == \
        (1.0, 20.0, 1.0, (0.5, 0.5))


def closed_form(theta0, omega0, tau, J, beta, t):
    """J ω̇ = −β ω + τ (τ constant): ω∞ = τ/β, T = J/β,
    ω(t) = ω∞ + (ω0 − ω∞) e^(−t/T),  θ(t) = θ0 + ω∞ t + (ω0 − ω∞) T (1 − e^(−t/T))."""
    w_inf, T = tau / beta, J / beta
    return (theta0 + w_inf * t + (omega0 - w_inf) * T * (1 - math.exp(-t / T)),
            w_inf + (omega0 - w_inf) * math.exp(-t / T))


def rk4(theta, omega, tau, J, beta, dt, n):
    h = dt / n
    f = lambda th, w: (w, (tau - beta * w) / J)  # noqa: E731
    for _ in range(n):
        k1 = f(theta, omega)
        k2 = f(theta + h / 2 * k1[0], omega + h / 2 * k1[1])
        k3 = f(theta + h / 2 * k2[0], omega + h / 2 * k2[1])
        k4 = f(theta + h * k3[0], omega + h * k3[1])
        theta += h / 6 * (k1[0] + 2 * k2[0] + 2 * k3[0] + k4[0])
        omega += h / 6 * (k1[1] + 2 * k2[1] + 2 * k3[1] + k4[1])
    return theta, omega


@pytest.mark.parametrize('state, tau, dt', [
    (EyeState(0.0, 0.0), 0.26, 0.001), (EyeState(0.01, 0.3), 0.7, 0.02),
    (EyeState(-0.05, -1.0), -2.0, 0.1), (EyeState(0.02, 0.0), 0.0, 0.05),
])
def test_exact_step(eye, state, tau, dt):
    # by hand, state (0, 0), τ = 0.26, dt = 1 ms: ω∞ = 0.013, T = 0.05,
    # ω = 0.013 (1 − e^(−0.02)) = 0.013·0.0198013 = 2.574e-4,
    # θ = 0.013·0.001 − 0.013·0.05·0.0198013 = 1.3e-5 − 1.28709e-5 = 1.2913e-7
    new = eye.step(state, tau, dt)
    th, w = closed_form(*state, tau, 1.0, 20.0, dt)
    assert new.theta == pytest.approx(th, abs=1e-15)
    assert new.omega == pytest.approx(w, abs=1e-14)
    th_rk, w_rk = rk4(*state, tau, 1.0, 20.0, dt, 2000)
    assert abs(new.theta - th_rk) < 1e-12 and abs(new.omega - w_rk) < 1e-12
    if state == EyeState(0.0, 0.0) and tau == 0.26:
        assert new.omega == pytest.approx(2.5742e-4, rel=1e-4)
        assert new.theta == pytest.approx(1.2913e-7, rel=1e-3)


def test_exact_step_without_damping():
    eye = EyePlant(EyeParams(damping=0.0))
    # free inertia: θ = θ0 + ω0 dt + τ dt²/(2J) = 0.1 + 1·0.1 + 0.5·2·0.01 = 0.21, ω = 1 + 2·0.1 = 1.2
    new = eye.step(EyeState(0.1, 1.0), 2.0, 0.1)
    assert new.theta == pytest.approx(0.21, abs=1e-15) and new.omega == pytest.approx(1.2, abs=1e-15)


def test_steps_compose(eye):
    """With constant torque, two half steps equal one full step (exact ZOH)."""
    s = EyeState(0.03, -0.4)
    one = eye.step(s, 0.8, 0.04)
    two = eye.step(eye.step(s, 0.8, 0.02), 0.8, 0.02)
    assert one.theta == pytest.approx(two.theta, abs=1e-15)
    assert one.omega == pytest.approx(two.omega, abs=1e-14)


def test_lengths(eye):
    # L1 = L10 − Rθ, L2 = L20 + Rθ (Eq. 11, L_i = L_i0 + (−1)^i R θ)
    L1, L2 = eye.lengths(0.03)
    assert L1 == pytest.approx(0.47, abs=1e-15) and L2 == pytest.approx(0.53, abs=1e-15)
    big = EyePlant(EyeParams(radius=2.0, neutral_lengths=(0.6, 0.55)))
    L1, L2 = big.lengths(0.05)
    assert L1 == pytest.approx(0.5, abs=1e-15) and L2 == pytest.approx(0.65, abs=1e-15)
    th = np.linspace(-0.1, 0.1, 5)
    L1, L2 = eye.lengths(th)
    np.testing.assert_allclose(L1 + L2, 1.0, atol=1e-15)


@pytest.mark.parametrize('alpha', [70.0, 84.0, 100.0, 120.0])
def test_equal_activations_equilibrium_zero(eye, alpha):
    # at θ = 0, L1 = L2 = 0.5 > L0(α) for α ≳ 56 pps: both muscles taut, torque odd in θ
    assert float(eye.total_torque(alpha, alpha, 0.0)) == 0.0
    assert abs(eye.equilibrium(alpha, alpha)) < 1e-12
    # restoring: positive θ stretches muscle 2, shortens muscle 1 → negative torque
    assert float(eye.total_torque(alpha, alpha, 0.02)) < 0.0 < float(eye.total_torque(alpha, alpha, -0.02))


def test_table_7_equilibrium_towards_muscle_1(eye):
    a1, a2 = TABLE_7_ALPHA
    L0 = ControlModel().rest_length
    # muscle 2 (24 pps) is slack: L2 = 0.5 + θ < L0(24) ≈ 0.73, so muscle 1 pulls until it
    # reaches its own rest length: θ* = L10 − L0(84) ≈ 0.5 − 0.412 = 0.088 rad
    theta_star = 0.5 - L0(a1)
    assert 0.08 < theta_star < 0.095
    eq = eye.equilibrium(a1, a2)
    assert eq > 0.0
    assert float(eye.total_torque(a1, a2, eq)) == 0.0
    # both muscles are slack beyond θ*, so every θ ∈ [θ*, L0(24) − 0.5] is an equilibrium;
    # equilibrium() returns a point of that set within one scan cell (5e-4 rad) of θ*
    assert theta_star <= eq < theta_star + 5e-4
    assert float(eye.total_torque(a1, a2, 0.0)) > 0.0          # initially pulled towards muscle 1


def test_simulate_approaches_table_7_equilibrium(eye):
    a1, a2 = TABLE_7_ALPHA
    theta_star = 0.5 - ControlModel().rest_length(a1)
    t = np.linspace(0.0, 30.0, 601)
    theta, omega = eye.simulate(t, a1, a2)
    assert np.all(np.diff(theta) >= -1e-12)                    # monotone, overdamped
    assert theta[-1] == pytest.approx(theta_star, abs=0.005)
    assert np.all(theta <= theta_star + 1e-9)
    # discrete ZOH stepping with dt = 1 ms follows the continuous reference
    s, dt = EyeState(0.0, 0.0), 1e-3
    for _ in range(int(round(5.0 / dt))):
        s = eye.step(s, float(eye.total_torque(a1, a2, s.theta)), dt)
    assert s.theta == pytest.approx(float(np.interp(5.0, t, theta)), abs=2e-4)


def test_pull_only_forces_nonnegative():
    a1, a2 = TABLE_7_ALPHA
    th = np.linspace(-0.1, 0.1, 201)
    pull = EyePlant()
    L1, L2 = pull.lengths(th)
    F1, F2 = pull.muscle_force(0, a1, L1), pull.muscle_force(1, a2, L2)
    assert np.all(F1 >= 0.0) and np.all(F2 >= 0.0)
    push = EyePlant(pull_only=False)
    assert np.any(push.muscle_force(1, a2, L2) < 0.0)           # a slack muscle would push
    np.testing.assert_array_equal(push.muscle_force(0, a1, L1).clip(min=0.0), F1)


@pytest.mark.parametrize('params', [
    EyeParams(inertia=0.0), EyeParams(inertia=-1.0), EyeParams(radius=0.0),
    EyeParams(damping=-1.0),
])
def test_invalid_params_raise(params):
    with pytest.raises(ValueError):
        EyePlant(params)
