"""Spindle Ia / II hybrid filters (Spirito 2025, §5.1, Tables 5–6).

Units: stretch L [mm], L̇ [mm/s], γ [pps], rates [pps], poles [1/s].
"""
import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from muscle_ros.models import SpindleIa, SpindleII
from muscle_ros.models.spindle import SpindleState

IA, II = SpindleIa(), SpindleII()
DB = 0.05          # default dead-band [mm/s]


# --------------------------------------------------------------------------- jumps

@pytest.mark.parametrize('L_dot, expected', [
    (0.0, (0.0, 3.858)), (DB, (0.0, 3.858)), (-DB, (0.0, 3.858)), (0.03, (0.0, 3.858)),
    (0.0501, (7.15, 85.0)), (10.0, (7.15, 85.0)),
    (-0.0501, (0.0, 85.0)), (-10.0, (0.0, 85.0)),
])
def test_ia_jump_map(L_dot, expected):
    """D3: |L̇| ≤ dead-band → (K_L, p) = (0, p̲ = 3.858); D2: L̇ > dead-band → (K̄_L = 7.15,
    p̄ = 85); D1: L̇ < −dead-band → (0, p̄ = 85) (Table 5)."""
    for start in (SpindleState(1.7, 0.0, 3.858), SpindleState(1.7, 7.15, 85.0),
                  SpindleState(1.7, 0.0, 85.0)):
        new = IA.jump(start, L_dot)
        assert (new.gain, new.pole) == expected
        assert new.x == start.x                       # x⁺ = x


@pytest.mark.parametrize('L_dot, expected', [
    (0.0, (0.0, 2.858)), (DB, (0.0, 2.858)), (-DB, (0.0, 2.858)),
    (0.0501, (1.0, 85.0)), (25.0, (1.0, 85.0)),
    (-0.0501, (0.0, 85.0)), (-25.0, (0.0, 85.0)),
])
def test_ii_jump_map(L_dot, expected):
    """Table 6: (ξ, p) = (0, p̲ = 2.858) on hold, (1, p̄ = 85) lengthening, (0, p̄) shortening."""
    for start in (SpindleState(-3.0, 0.0, 2.858), SpindleState(-3.0, 1.0, 85.0),
                  SpindleState(-3.0, 0.0, 85.0)):
        new = II.jump(start, L_dot)
        assert (new.gain, new.pole) == expected
        assert new.x == start.x


@pytest.mark.parametrize('spindle', [IA, II], ids=['Ia', 'II'])
def test_no_jump_when_already_in_mode(spindle):
    for L_dot in (-5.0, 0.0, 5.0):
        inside = spindle.jump(SpindleState(2.5, -1.0, -1.0), L_dot)     # land in the mode
        again = spindle.jump(inside, L_dot)
        assert again == inside                                          # identity on C
    assert spindle.initial_state() == SpindleState(0.0, *spindle.jump_table[0])


def test_deadband_is_configurable():
    from muscle_ros.models import SpindleIaParams
    wide = SpindleIa(SpindleIaParams(deadband=1.0))
    assert wide.jump(wide.initial_state(), 0.9).pole == 3.858
    assert wide.jump(wide.initial_state(), 1.1).pole == 85.0


# --------------------------------------------------------------------------- flow

def ramp_closed_form(x0, G, p, L0, v, t):
    """ẋ = p (G (L0 + v t) − x): x(t) = G(L0 + vt) − Gv/p + (x0 − G L0 + Gv/p) e^(−pt)."""
    return G * (L0 + v * t) - G * v / p + (x0 - G * L0 + G * v / p) * math.exp(-p * t)


def test_ia_flow_closed_form_by_hand():
    # lengthening mode G = K̄_L = 7.15, p = 85, x0 = 0, L = 1 mm, L̇ = 10 mm/s, dt = 0.01 s:
    # Gv/p = 71.5/85 = 0.841176; x = 7.15·1.1 − 0.841176 + (0 − 7.15 + 0.841176)·e^(−0.85)
    #      = 7.865 − 0.841176 − 6.308824·0.427415 = 7.023824 − 2.696485 = 4.327339
    s = IA.flow(SpindleState(0.0, 7.15, 85.0), 1.0, 10.0, 0.01)
    assert s.x == pytest.approx(4.327339, abs=2e-6)
    assert (s.gain, s.pole) == (7.15, 85.0)


@pytest.mark.parametrize('spindle, state', [
    (IA, SpindleState(3.0, 7.15, 85.0)), (IA, SpindleState(3.0, 0.0, 3.858)),
    (II, SpindleState(-2.0, 1.0, 85.0)), (II, SpindleState(5.0, 0.0, 2.858)),
], ids=['Ia-lengthening', 'Ia-hold', 'II-lengthening', 'II-hold'])
def test_flow_exact_for_ramps(spindle, state):
    L0, v, dt = 1.3, 7.0, 0.05
    one = spindle.flow(state, L0, v, dt)
    G = spindle.flow_gain(state.gain)
    assert one.x == pytest.approx(ramp_closed_form(state.x, G, state.pole, L0, v, dt), abs=1e-12)
    # many small steps along the same ramp compose to the single step (semigroup property)
    s, n = state, 1000
    for k in range(n):
        s = spindle.flow(s, L0 + v * k * dt / n, v, dt / n)
    assert s.x == pytest.approx(one.x, abs=1e-11)
    # and a tight RK integration agrees
    sol = solve_ivp(lambda t, x: [state.pole * (G * (L0 + v * t) - x[0])], (0, dt), [state.x],
                    method='DOP853', rtol=1e-13, atol=1e-13)
    assert sol.y[0, -1] == pytest.approx(one.x, abs=1e-10)


# --------------------------------------------------------------------------- output

def test_ia_output_saturates_while_shortening():
    s = IA.jump(SpindleState(0.0, 0.0, 3.858), -20.0)       # D1
    # y = sat0(0 + 0 + 5.15·(−20)) = sat0(−103) = 0
    assert IA.output(s, 3.0, -20.0, 0.0) == 0.0
    # over a release ramp from a stretched state the Ia stays silent
    t = np.arange(0.0, 0.25, 1e-3)
    y = IA.response(t, 5.0 - 20.0 * t, -20.0)
    assert np.all(y == 0.0)


def test_gamma_adds_k_gamma():
    s = SpindleState(4.0, 7.15, 85.0)
    base = IA.output(s, 2.0, 1.0, 0.0)                       # 4 + 5.15 = 9.15
    assert base == pytest.approx(9.15, abs=1e-12)
    assert IA.output(s, 2.0, 1.0, 30.0) - base == pytest.approx(0.3514 * 30.0, abs=1e-12)
    s2 = SpindleState(4.0, 1.0, 85.0)
    base2 = II.output(s2, 2.0, 1.0, 0.0)                     # 4 + 0.9184 (ξ = 1: no L̄ term)
    assert base2 == pytest.approx(4.9184, abs=1e-12)
    assert II.output(s2, 2.0, 1.0, 30.0) - base2 == pytest.approx(0.343 * 30.0, abs=1e-12)
    # at rest (x = 0, hold) a γ drive alone makes the Ia fire at K_γ γ
    assert IA.output(IA.initial_state(), 0.0, 0.0, 50.0) == pytest.approx(17.57, abs=1e-12)


def test_ii_output_length_term_on_hold():
    # ξ = 0: y = sat0(x + K_L (L − L̄)) = 1 + 4.334·(4 − 2.5) = 7.501
    assert II.output(SpindleState(1.0, 0.0, 2.858), 4.0, 0.0, 0.0) == pytest.approx(7.501, abs=1e-12)
    # below the threshold the II is silent at rest
    assert II.output(SpindleState(0.0, 0.0, 2.858), 1.0, 0.0, 0.0) == 0.0


# --------------------------------------------------------------------------- ramp and hold

def ramp_and_hold(speed, amp=5.0, hold=1.0, dt=1e-4, pre=0.1, post=0.4):
    ramp = amp / speed
    t = np.arange(0.0, pre + 2 * ramp + hold + post, dt)
    knots = [0, pre, pre + ramp, pre + ramp + hold, pre + 2 * ramp + hold, t[-1] + 1]
    L = np.interp(t, knots, [0, 0, amp, amp, 0, 0])
    L_dot = np.select([(t >= pre) & (t < pre + ramp),
                       (t >= pre + ramp + hold) & (t < pre + 2 * ramp + hold)], [speed, -speed], 0.0)
    return t, L, L_dot, pre, pre + ramp


SPEEDS = (5.0, 10.0, 25.0, 50.0)


@pytest.fixture(scope='module')
def runs():
    out = {}
    for v in SPEEDS:
        t, L, L_dot, start, onset = ramp_and_hold(v)
        i_onset = int(np.flatnonzero((t > start) & (L_dot == 0.0))[0])   # first hold sample
        out[v] = dict(t=t, L=L, start=start, onset=t[i_onset], i_onset=i_onset,
                      ia=IA.response(t, L, L_dot), ii=II.response(t, L, L_dot))
    return out


def at(run, key, time):
    return run[key][np.searchsorted(run['t'], time - 1e-9)]


def ramp_phase(run):
    return np.arange(len(run['t'])) < run['i_onset']


def test_ia_ramp_peak_grows_with_speed(runs):
    peaks = [runs[v]['ia'][ramp_phase(runs[v])].max() for v in SPEEDS]
    assert np.all(np.diff(peaks) > 0), peaks
    # end of a 50 mm/s ramp: x ≈ K̄_L (5 − 50/85) = 7.15·4.412 = 31.5, plus K_L̇ L̇ = 257.5 → ≈ 289
    assert peaks[-1] == pytest.approx(7.15 * (5 - 50 / 85) + 5.15 * 50, rel=0.01)


def test_ia_decays_on_hold(runs):
    for v in SPEEDS:
        r = runs[v]
        onset, half = at(r, 'ia', r['onset']), at(r, 'ia', r['onset'] + 0.5)
        assert onset > 0 and half < 0.5 * onset, (v, onset, half)
        # p̲ = 3.858 /s: after 0.5 s the hold value is e^(−1.929) = 0.145 of the onset value
        assert half == pytest.approx(onset * math.exp(-3.858 * 0.5), rel=0.01)
        # Ia decays towards K_γ γ = 0 (no static length level on hold)
        assert at(r, 'ia', r['onset'] + 0.99) < 0.03 * onset


def test_ii_settles_to_length_level(runs):
    level = 4.334 * (5.0 - 2.5)                               # K_L (L − L̄) = 10.835 pps
    for v in SPEEDS:
        r = runs[v]
        end = at(r, 'ii', r['onset'] + 0.99)
        # x decays with p̲ = 2.858/s: after 0.99 s, e^(−2.829) = 0.059 of x ≈ 21.4 remains ≈ 1.3 pps
        assert end == pytest.approx(level, abs=1.6)
        assert end > level
    # long hold: converges to K_L (L − L̄)
    t = np.arange(0.0, 6.0, 1e-3)
    L = np.minimum(5.0 * t, 5.0)
    y = II.response(t, L, np.where(t < 1.0, 5.0, 0.0))
    assert y[-1] == pytest.approx(level, abs=1e-3)


def test_ii_velocity_sensitivity_much_smaller_than_ia(runs):
    def ramp_peak(r, key):
        return r[key][ramp_phase(r)].max()
    d_ia = ramp_peak(runs[50.0], 'ia') - ramp_peak(runs[5.0], 'ia')
    d_ii = ramp_peak(runs[50.0], 'ii') - ramp_peak(runs[5.0], 'ii')
    assert 0 < d_ii < 0.25 * d_ia, (d_ia, d_ii)


def test_ii_hold_onset_step(runs):
    """At hold onset ξ 1 → 0: the (1 − ξ) K_L (L − L̄) term appears while K_L̇ L̇ vanishes;
    for a slow ramp (5 mm/s) that is a step up: 26.0 → 32.25 pps."""
    r = runs[5.0]
    i = r['i_onset']
    before, after = r['ii'][i - 1], r['ii'][i]
    # before: x + K_L̇ v with x ≈ K_L (5 − 5/85) = 21.41 → 21.41 + 0.9184·5 = 26.0
    # after:  x + K_L (5 − 2.5) = 21.41 + 10.835 = 32.25
    assert before == pytest.approx(4.334 * (5 - 5 / 85) + 0.9184 * 5, rel=0.01)
    assert after == pytest.approx(4.334 * (5 - 5 / 85) + 4.334 * 2.5, rel=0.01)


def test_step_equals_response(runs):
    t, L, L_dot, *_ = ramp_and_hold(10.0, dt=1e-3)
    s, ys = IA.initial_state(), []
    for k in range(len(t) - 1):
        s, y = IA.step(s, L[k], L_dot[k], 0.0, t[k + 1] - t[k])
        ys.append(y)
    np.testing.assert_array_equal(np.array(ys), IA.response(t, L, L_dot)[:-1])
