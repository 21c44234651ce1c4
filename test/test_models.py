"""Muscle force models: evaluation (Eqs. 8–10), control (Eq. 7, Tables 3–4), identification,
bad-input policy and the literature models of §3.

Reference values are derived by hand from the paper's tables (the arithmetic is in the
comments), not copied from running the code.
"""
import json
import math
import warnings
from pathlib import Path

import numpy as np
import pytest

from muscle_ros.models import (BrownModel, ControlModel, DomainWarning, EvaluationModel,
                               WintersModel)
from muscle_ros.models.control import CHUNK, TABLE_3, TABLE_4
from muscle_ros.models.identify import evaluation_rest_lengths, identify, residuals

JSON = Path(__file__).resolve().parents[1] / 'muscle_ros' / 'models' / 'data' / 'control_identified.json'
ALPHAS = np.linspace(0.0, 120.0, 121)          # pps
LENGTHS = np.linspace(0.4, 1.5, 221)           # L/L_o


@pytest.fixture(scope='module')
def evaluation():
    return EvaluationModel()


@pytest.fixture(scope='module')
def identified():
    return ControlModel()


@pytest.fixture(scope='module')
def published():
    return ControlModel.published()


@pytest.fixture(scope='module')
def extracted_rest():
    """Rest lengths of the evaluation model (roots of F_L + F_p) on α = 0, 1, …, 120 pps."""
    return evaluation_rest_lengths(EvaluationModel(policy='extrapolate'), ALPHAS)


# --------------------------------------------------------------------------- evaluation

def test_amplitude_at_120_is_one(evaluation):
    # A(120) = (1.134·14400 + 0.723·120 + 0.0504) / (14400 + 11.3297·120 + 643.259)
    #        = (16329.6 + 86.76 + 0.0504) / (14400 + 1359.564 + 643.259)
    #        = 16416.4104 / 16402.823 = 1.0008284
    A = float(evaluation.amplitude(120.0))
    assert A == pytest.approx(16416.4104 / 16402.823, rel=1e-12)
    assert abs(A - 1.0) < 0.025


def test_amplitude_at_zero_is_tiny_and_nonnegative(evaluation):
    # A(0) = c13 / c15 = 0.0504 / 643.259 = 7.835e-5 (c13 > 0: activation never negative)
    assert float(evaluation.amplitude(0.0)) == pytest.approx(0.0504 / 643.259, rel=1e-12)
    assert np.all(evaluation.amplitude(np.linspace(0, 120, 2401)) >= 0.0)


def test_optimal_length_at_120_and_0(evaluation):
    # μ(120) = 0.574 e^(−0.0211·120) + 0.8477 e^(0.0008·120)
    #        = 0.574·e^(−2.532) + 0.8477·e^(0.096) = 0.574·0.079500 + 0.8477·1.100759
    #        = 0.045633 + 0.933113 = 0.978746
    mu = float(evaluation.optimal_length(120.0))
    assert mu == pytest.approx(0.978746, abs=2e-6)
    assert abs(mu - 1.0) < 0.025
    # μ(0) = 0.574 + 0.8477 = 1.4217: the optimum moves to longer lengths at low rates
    assert float(evaluation.optimal_length(0.0)) == pytest.approx(1.4217, abs=1e-12)


def test_width_at_120_and_0(evaluation):
    # σ(120) = 0.4518 − 0.01704 cos(5.8776) − 0.1235 sin(5.8776)
    #        = 0.4518 − 0.01704·0.918872 + 0.1235·0.394557 = 0.4518 − 0.015658 + 0.048728 = 0.484870
    assert float(evaluation.width(120.0)) == pytest.approx(0.484870, abs=2e-6)
    # σ(0) = 0.4518 − 0.01704 = 0.43476
    assert float(evaluation.width(0.0)) == pytest.approx(0.43476, abs=1e-12)


def test_force_at_60_pps_optimal_region(evaluation):
    # A(60) = (1.134·3600 + 0.723·60 + 0.0504)/(3600 + 11.3297·60 + 643.259) = 4125.8304/4923.041
    #       = 0.838065;  μ(60) = 0.574 e^(−1.266) + 0.8477 e^(0.048) = 0.161843 + 0.889382 = 1.051225
    # σ(60) = 0.4518 − 0.01704 cos(2.9388) − 0.1235 sin(2.9388) = 0.4518 + 0.016691 − 0.024874 = 0.443617
    # F_L(60, 1) = 0.838065·exp(−((1 − 1.051225)/0.443617)²) = 0.838065·exp(−0.013333) = 0.826965
    # F_p(1) = −0.000240 (below) → F_ISO(60, 1) = 0.826725
    assert float(evaluation.active(60.0, 1.0)) == pytest.approx(0.826965, abs=5e-6)
    assert float(evaluation.force(60.0, 1.0)) == pytest.approx(0.826725, abs=5e-6)


def test_passive_zero_at_optimal_length(evaluation):
    # F_p(1) = 0.00381 + (2.16582 − 0.00381)/(1 + 10^(8.16634·0.45388)) − 7.32 e^(−7.4)
    #        = 0.00381 + 2.16201/(1 + 10^3.706538) − 7.32·6.1125e-4
    #        = 0.00381 + 2.16201/5088.898 − 0.0044744 = 0.00381 + 0.00042485 − 0.0044744 = −0.00023955
    Fp = float(evaluation.passive(1.0))
    assert Fp == pytest.approx(-0.00023955, abs=1e-7)
    assert abs(Fp) < 1e-3


def test_passive_negative_at_short_lengths(evaluation):
    # F_p(0.4) = 0.00381 + 2.16201/(1 + 10^(8.16634·1.05388)) − 7.32 e^(−2.96)
    #          ≈ 0.00381 + 5e-9 − 7.32·0.0518189 = 0.00381 − 0.379315 = −0.375505
    assert float(evaluation.passive(0.4)) == pytest.approx(-0.375505, abs=2e-6)
    L = np.linspace(0.4, 0.95, 111)
    assert np.all(evaluation.passive(L) < 0.0)
    # F_p(1.5) = 0.00381 + 2.16201/(1 + 10^(−0.376632)) − 7.32 e^(−11.1)
    #          = 0.00381 + 2.16201/1.420115 − 1.1e-4 = 1.526118
    assert float(evaluation.passive(1.5)) == pytest.approx(1.526118, abs=2e-6)


def test_passive_rest_length_is_near_one(extracted_rest):
    # α = 0: A(0) ≈ 8e-5, so the rest length is the root of F_p alone: 1.005 (Table 3: L0(0) = 1)
    assert extracted_rest[0] == pytest.approx(1.0, abs=0.01)


@pytest.mark.parametrize('name', ['evaluation', 'identified', 'published', 'brown', 'winters'])
def test_force_nonnegative_everywhere(name):
    model = {'evaluation': EvaluationModel, 'identified': ControlModel,
             'published': ControlModel.published, 'brown': BrownModel,
             'winters': WintersModel}[name](policy='extrapolate')
    a, L = np.meshgrid(np.linspace(0, 120, 61), np.linspace(0.3, 1.6, 131), indexing='ij')
    F = model.force(a, L)
    assert np.all(np.isfinite(F)) and np.all(F >= 0.0)


@pytest.mark.parametrize('name', ['evaluation', 'identified', 'published'])
def test_force_continuous_in_length_and_rate(name):
    """No jumps: neighbour differences shrink with the grid step (Lipschitz-like bound)."""
    model = {'evaluation': EvaluationModel(), 'identified': ControlModel(),
             'published': ControlModel.published()}[name]
    for alpha in (0.0, 7.5, 30.0, 60.0, 93.5, 120.0):
        for n in (2001, 20001):
            L = np.linspace(0.4, 1.5, n)
            dF = np.abs(np.diff(model.force(np.full_like(L, alpha), L)))
            h = L[1] - L[0]
            # |∂F/∂L| ≤ ~10 for the evaluation model (the logistic slope at f4 is
            # (f2 − f1) ln10 f3 / 4 = 10.2) and ≤ ~60 for the published polynomials
            assert dF.max() < 100.0 * h, (alpha, n, dF.max())
    for L0 in (0.45, 0.7, 1.0, 1.3):
        a = np.linspace(0.0, 120.0, 24001)
        dF = np.abs(np.diff(model.force(a, np.full_like(a, L0))))
        assert dF.max() < 0.5 * (a[1] - a[0]), (L0, dF.max())


# --------------------------------------------------------------------------- control model

def test_table_3_rest_length(published):
    # L0(α) = 6.794e-5 α² − 0.01271 α + 1
    # L0(0) = 1;  L0(120) = 6.794e-5·14400 − 0.01271·120 + 1 = 0.978336 − 1.5252 + 1 = 0.453136
    assert published.rest_length(0.0) == pytest.approx(1.0, abs=1e-15)
    assert published.rest_length(120.0) == pytest.approx(0.453136, abs=1e-12)
    # minimum at α* = 0.01271/(2·6.794e-5) = 93.538 pps, L0(α*) = 1 − 0.01271²/(4·6.794e-5) = 0.405563
    a = np.linspace(0.0, 90.0, 901)
    assert np.all(np.diff(published.rest_length(a)) < 0.0)
    a_star = 0.01271 / (2 * 6.794e-5)
    assert published.rest_length(a_star) == pytest.approx(0.405563, abs=1e-6)
    assert published.rest_length(120.0) > published.rest_length(a_star)


def test_published_stiffness_is_table_4_polynomial(published):
    """The scaled representation is an exact re-expression of Table 4 (α in pps, L)."""
    # Σ_j k_ij at L = 1 (row sums of Table 4): k1 = −0.00004, k2 = −0.0008, k3 = 0.06356,
    # k4 = 0.1097, so K(60, 1) = −0.00004·216000 − 0.0008·3600 + 0.06356·60 + 0.1097
    #                        = −8.64 − 2.88 + 3.8136 + 0.1097 = −7.5967
    assert float(published.stiffness(60.0, 1.0)) == pytest.approx(-7.5967, abs=1e-9)
    # ... so the published model exerts no force at α = 60, L = 1: K·(1 − L0(60)) with
    # L0(60) = 0.244584 − 0.7626 + 1 = 0.481984 gives −3.935 → saturated to 0,
    # where the evaluation model gives 0.827 (one of the reasons Table 4 does not reproduce)
    assert float(published.net_force(60.0, 1.0)) == pytest.approx(-7.5967 * 0.518016, abs=1e-9)
    assert float(published.force(60.0, 1.0)) == 0.0
    rng = np.random.default_rng(3)
    for alpha, L in zip(rng.uniform(0, 120, 20), rng.uniform(0.4, 1.5, 20)):
        raw = sum(TABLE_4[i][j] * alpha ** (3 - i) * L ** (6 - j) for i in range(4) for j in range(7))
        assert float(published.stiffness(alpha, L)) == pytest.approx(raw, rel=1e-9, abs=1e-9)
        l0 = TABLE_3[0] * alpha**2 + TABLE_3[1] * alpha + TABLE_3[2]
        assert float(published.rest_length(alpha)) == pytest.approx(l0, abs=1e-12)


def test_identified_rest_length_matches_extracted(identified, extracted_rest):
    gap = np.abs(identified.rest_length(ALPHAS) - extracted_rest)
    assert gap.max() < 0.11           # documented: 0.1015, at the steep low-rate drop
    assert np.sqrt(np.mean(gap**2)) < 0.04
    assert identified.rest_length(0.0) == pytest.approx(extracted_rest[0], abs=1e-12)  # pinned


def test_identified_residuals_vs_evaluation(identified, evaluation):
    r = residuals(identified, evaluation, ALPHAS, LENGTHS)
    assert r.points == 121 * 221
    assert r.max_abs < 0.11
    assert r.rms < 0.03


def test_published_residuals_do_not_reproduce(published, evaluation):
    r = residuals(published, evaluation, ALPHAS, LENGTHS)
    assert r.rms > 0.5                # documented: RMS 0.697, max 1.97


U = np.finfo(float).eps / 2                      # unit roundoff
BACKWARD = 10 * U
"""Normwise backward error allowed to one least-squares solve (numpy's lstsq, LAPACK gelsd, is
backward stable: a small multiple of u; the worst-case constants p(m, n) are pessimistic)."""


def _lstsq_allowance(A, x, b, dA, db):
    """First-order bound on ‖δx‖ of min ‖Ax − b‖ (A of full column rank, r = b − Ax) when A and b
    move by ‖δA‖ ≤ dA, ‖δb‖ ≤ db (Wedin; Higham 2002, Thm 20.1):
    ‖δx‖ ≤ ‖A⁺‖ (dA ‖x‖ + db) + ‖A⁺‖² dA ‖r‖; ‖A⁺‖ = 1/σ_min, so it grows like κ(A)²·‖r‖."""
    pinv = 1.0 / np.linalg.svd(A, compute_uv=False)[-1]
    r = np.linalg.norm(b - A @ x)
    return pinv * (dA * np.linalg.norm(x) + db) + pinv**2 * dA * r


def test_identify_reproduces_shipped_json():
    """identify() solves identify.py's two least-squares problems again. OpenBLAS picks its
    kernels by CPU, so the result agrees with the shipped JSON to what the problems'
    conditioning allows (two solves, each with backward error ≤ BACKWARD, and the rest
    lengths' roots to brentq's xtol), not to the last digit: on this machine the kernels
    Haswell, Sandybridge, Prescott and Zen move the stiffness by ≤ 1e-11, the allowance is
    ≈ 3e-5 (‖x‖ = 87), set by κ(design)² ‖r‖ with κ ≈ 2.5e4."""
    from muscle_ros.models.control import ALPHA_SCALE
    from muscle_ros.models.identify import ALPHA_GRID, CENTER, LENGTH_GRID, SCALE
    coeffs, report = identify()
    shipped = json.loads(JSON.read_text())
    assert coeffs.length_center == shipped['length_center'] == CENTER   # constants, not fitted
    assert coeffs.length_scale == shipped['length_scale'] == SCALE
    evaluation = EvaluationModel(policy='extrapolate')
    a = ALPHA_GRID / ALPHA_SCALE
    rest = np.array(shipped['rest'])
    # rest[0]: brentq's root at α = 0, each run within xtol + 4u|L| (L ≤ 1.3) of the true one
    root = 1e-14 + 4 * U * 1.3
    assert abs(coeffs.rest[0] - rest[0]) <= 2 * root
    # rest[1:]: [a, a²] c = L0(α) − L0(0); each datum off by ≤ 2 roots per run
    B = np.stack([a, a * a], 1)
    y = evaluation_rest_lengths(evaluation, ALPHA_GRID) - coeffs.rest[0]
    d_rest = (_lstsq_allowance(B, rest[1:], y, 2 * BACKWARD * np.linalg.norm(B, 2),
                               2 * BACKWARD * np.linalg.norm(y))
              + np.sqrt(len(a)) * 4 * root / np.linalg.svd(B, compute_uv=False)[-1])
    assert np.linalg.norm(np.subtract(coeffs.rest[1:], rest[1:])) <= d_rest
    # stiffness: the design of identify.py (columns a^i ℓ^j (L − L0(a))), its stretch column
    # moved by the rest lengths' change (≤ |δc0| + √2 ‖δc[1:]‖ on a ∈ [0, 1])
    aa, LL = np.meshgrid(a, LENGTH_GRID, indexing='ij')
    ell = (LL - CENTER) / SCALE
    basis = np.stack([(aa**i * ell**j).ravel() for i in range(4) for j in range(7)], 1)
    stretch = (LL - np.polynomial.polynomial.polyval(aa, rest)).ravel()
    A = basis * stretch[:, None]
    b = evaluation.net_force(aa * ALPHA_SCALE, LL).ravel()
    x = np.ravel(shipped['stiffness'])
    d_L0 = 2 * root + np.sqrt(2) * d_rest
    dA = d_L0 * np.linalg.norm(basis, 2) + 2 * BACKWARD * np.linalg.norm(A, 2)
    d_stiffness = _lstsq_allowance(A, x, b, dA, 2 * BACKWARD * np.linalg.norm(b))
    assert d_stiffness < 1e-4 * np.linalg.norm(x)                # the allowance means something
    assert np.linalg.norm(np.ravel(coeffs.stiffness) - x) <= d_stiffness
    # κ = σ_max/σ_min and |δσ| ≤ ‖δA‖ (Weyl): δκ/κ ≤ ‖δA‖ (1/σ_min + 1/σ_max)
    sigma = np.linalg.svd(A, compute_uv=False)
    assert report['design_condition_number'] == pytest.approx(
        shipped['report']['design_condition_number'], rel=dA * (1 / sigma[-1] + 1 / sigma[0]))
    # the grid's force moves by ≤ ‖A‖ ‖δx‖ + ‖δA‖ ‖x‖ (sat₀ is 1-Lipschitz), its RMS by that / √N
    d_rms = (np.linalg.norm(A, 2) * d_stiffness + dA * np.linalg.norm(x)) / np.sqrt(len(b))
    assert abs(report['residuals_vs_evaluation']['rms']
               - shipped['report']['residuals_vs_evaluation']['rms']) <= d_rms


def test_identified_rest_length_close_to_table_3(identified):
    """In pps form the identified quadratic is within ~4 % of Table 3's ℓ1, ℓ2."""
    r = identified.coefficients.rest
    assert r[2] / 120**2 == pytest.approx(6.794e-5, rel=0.05)
    assert r[1] / 120 == pytest.approx(-0.01271, rel=0.05)
    assert r[0] == pytest.approx(1.0, abs=0.01)


# --------------------------------------------------------------------------- vectorization

@pytest.mark.parametrize('model', [EvaluationModel(), ControlModel(), ControlModel.published()],
                         ids=['evaluation', 'identified', 'published'])
@pytest.mark.parametrize('method', ['force', 'net_force'])
def test_scalar_equals_vectorized(model, method):
    f = getattr(model, method)
    rng = np.random.default_rng(7)
    for alpha, L in zip(rng.uniform(0, 120, 50).tolist(), rng.uniform(0.4, 1.5, 50).tolist()):
        scalar = f(alpha, L)
        vector = f(np.array([alpha]), np.array([L]))
        assert vector.shape == (1,)
        assert float(scalar) == float(vector[0])          # bit-equal
    alpha = np.array([[0.0], [30.0], [120.0]])
    L = np.array([0.4, 0.8, 1.0, 1.5])
    out = f(alpha, L)
    assert out.shape == (3, 4)
    for i in range(3):
        for j in range(4):
            assert float(out[i, j]) == float(f(float(alpha[i, 0]), float(L[j])))


def test_control_scalar_returns_float(identified):
    """A float in, a float out (the nodes' step path), and the value of Eq. 7 summed term by
    term from the shipped coefficients: L0 = Σ rest_i a^i, K = Σ k_ij a^i ℓ^j, a = α/120,
    ℓ = (L − 0.95)/0.55 (another summation order than Horner's: rel 1e-12 covers the
    28 terms' rounding, ≤ 28u Σ|k_ij a^i ℓ^j| / |K| ≈ 1e-13 here)."""
    c = identified.coefficients
    for alpha, L in ((60.0, 1.0), (84.0, 0.47), (24.0, 0.53), (110.0, 1.4)):
        a, ell = alpha / 120.0, (L - c.length_center) / c.length_scale
        L0 = sum(r * a**i for i, r in enumerate(c.rest))
        terms = [k * a**i * ell**j for i, row in enumerate(c.stiffness) for j, k in enumerate(row)]
        K = sum(terms)
        assert 28 * U * sum(map(abs, terms)) / abs(K) < 1e-12
        rest, stiffness = identified.rest_length(alpha), identified.stiffness(alpha, L)
        force, net = identified.force(alpha, L), identified.net_force(alpha, L)
        assert all(type(v) is float for v in (rest, stiffness, force, net))
        assert rest == pytest.approx(L0, rel=1e-12)
        assert stiffness == pytest.approx(K, rel=1e-12)
        assert net == pytest.approx(K * (L - L0), rel=1e-12)
        assert force == max(net, 0.0)


def test_chunked_equals_unchunked(identified):
    rng = np.random.default_rng(11)
    shape = (150, 200)                                   # 30000 > CHUNK points
    assert np.prod(shape) > CHUNK
    a, L = rng.uniform(0, 120, shape), rng.uniform(0.4, 1.5, shape)
    chunked = identified.force(a, L)
    assert chunked.shape == shape
    whole = np.maximum(identified._net_force(a, L), 0.0)     # one unchunked pass
    np.testing.assert_array_equal(chunked, whole)
    pieces = np.concatenate([identified.force(a.ravel()[s:s + 1000], L.ravel()[s:s + 1000])
                             for s in range(0, a.size, 1000)])
    np.testing.assert_array_equal(chunked.ravel(), pieces)
    np.testing.assert_array_equal(identified.net_force(a, L), identified._net_force(a, L))


# --------------------------------------------------------------------------- bad input

MODELS = {'evaluation': EvaluationModel, 'control': ControlModel,
          'brown': BrownModel, 'winters': WintersModel}


@pytest.mark.parametrize('name', list(MODELS))
@pytest.mark.parametrize('policy', ['clip', 'raise', 'extrapolate'])
@pytest.mark.parametrize('bad', [math.nan, math.inf, -math.inf])
def test_nonfinite_input_raises(name, policy, bad):
    model = MODELS[name](policy=policy)
    for alpha, L in ((bad, 1.0), (60.0, bad)):
        with pytest.raises(ValueError):
            model.force(alpha, L)
        with pytest.raises(ValueError):
            model.force(np.array([60.0, alpha]), np.array([1.0, L]))


@pytest.mark.parametrize('name', ['evaluation', 'control'])
def test_out_of_range_policies(name):
    cls = MODELS[name]
    clip, strict, free = cls(policy='clip'), cls(policy='raise'), cls(policy='extrapolate')
    cases = [((130.0, 1.0), (120.0, 1.0)), ((-5.0, 1.0), (0.0, 1.0)),
             ((60.0, 1.6), (60.0, 1.5)), ((60.0, 0.3), (60.0, 0.4))]
    for (alpha, L), (alpha_c, L_c) in cases:
        with pytest.warns(DomainWarning):
            got = clip.net_force(alpha, L)
        assert got == free.net_force(alpha_c, L_c)
        with pytest.warns(DomainWarning):
            got_arr = clip.net_force(np.array([alpha, 60.0]), np.array([L, 1.0]))
        assert got_arr[0] == free.net_force(alpha_c, L_c)
        assert got_arr[1] == free.net_force(60.0, 1.0)
        with pytest.raises(ValueError):
            strict.net_force(alpha, L)
        with pytest.raises(ValueError):
            strict.net_force(np.array([alpha]), np.array([L]))
        with warnings.catch_warnings():
            warnings.simplefilter('error')                 # no warning when extrapolating
            value = free.net_force(alpha, L)
        assert np.isfinite(value) and value != free.net_force(alpha_c, L_c)
    with warnings.catch_warnings():
        warnings.simplefilter('error')                     # in range: silent under every policy
        for m in (clip, strict, free):
            m.force(np.array([0.0, 120.0]), np.array([0.4, 1.5]))
    with pytest.raises(ValueError):
        cls(policy='ignore')


def test_evaluation_extrapolate_is_the_formula():
    # F_p(1.6) = 0.00381 + 2.16201/(1 + 10^(8.16634·(−0.14612))) − 7.32 e^(−11.84)
    #          = 0.00381 + 2.16201/(1 + 10^(−1.193266)) − 7.32·7.21e-6
    #          = 0.00381 + 2.16201/1.064082 − 5.28e-5 = 2.035565  (the logistic saturates at f2)
    free = EvaluationModel(policy='extrapolate')
    assert float(free.passive(1.6)) == pytest.approx(2.035565, abs=2e-6)


# --------------------------------------------------------------------------- literature

def test_brown_force_velocity_isometric_is_one():
    brown = BrownModel()
    L = np.linspace(0.5, 1.5, 11)
    # shortening branch at L̇ = 0: (−5.72 − 0)/(−5.72 + 0) = 1;
    # lengthening branch at L̇ → 0⁺: (0.62 − 0)/(0.62 + 0) = 1
    np.testing.assert_allclose(brown.force_velocity(L, 0.0), 1.0, rtol=0, atol=1e-15)
    np.testing.assert_allclose(brown.force_velocity(L, 1e-9), 1.0, atol=1e-8)
    # shortening at L = 1, L̇ = −1: (−5.72 + 1)/(−5.72 − 3.47) = −4.72/−9.19 = 0.513602
    assert float(brown.force_velocity(1.0, -1.0)) == pytest.approx(4.72 / 9.19, rel=1e-12)
    # lengthening at L = 1, L̇ = 1: (0.62 − (−2.5 + 4.21 − 2.67))/(1.62) = 1.58/1.62 = 0.975309
    assert float(brown.force_velocity(1.0, 1.0)) == pytest.approx(1.58 / 1.62, rel=1e-12)


def test_brown_force_length_and_activation():
    brown = BrownModel()
    # F_L(1) = exp(−|(1 − 1)/1.03|^1.87) = 1
    assert float(brown.force_length(1.0)) == 1.0
    L = np.linspace(0.4, 1.5, 111)
    assert np.all(brown.force_length(L) <= 1.0)
    for Lv in (0.6, 1.0, 1.3):
        Af = brown.activation(np.linspace(1.0, 120.0, 120), Lv)
        assert np.all(np.diff(Af) > 0.0) and np.all((Af > 0) & (Af <= 1))
    # A_f(f0.5, 1) with N_f(1) = 2.11: 1 − exp(−(1/(0.56·2.11))^2.11) = 1 − exp(−0.70321) = 0.50501
    assert float(brown.activation(29.3, 1.0)) == pytest.approx(
        1 - math.exp(-((1 / (0.56 * 2.11)) ** 2.11)), rel=1e-12)
    # F_p = −0.02 e^(13.8 − 18.7 L): at L = 1, −0.02 e^(−4.9) = −1.489e-4
    assert float(brown.passive(1.0)) == pytest.approx(-0.02 * math.exp(-4.9), rel=1e-12)
    assert np.all(brown.passive(L) < 0.0)


def test_winters_passive():
    winters = WintersModel()
    assert float(winters.passive(1.0)) == 0.0
    below = np.linspace(0.4, 0.999, 60)
    assert np.all(winters.passive(below) < 0.0)
    above = np.linspace(1.001, 1.5, 60)
    assert np.all(winters.passive(above) > 0.0)
    # L = 1.6: (e^(5·0.6) − 1)/(e³ − 1) = 1 (by construction of Eq. 6)
    assert float(WintersModel(policy='extrapolate').passive(1.6)) == pytest.approx(1.0, rel=1e-12)
    # L = 0.3: −(e^((6/0.7)·0.7) − 1)/(e⁶ − 1) = −1
    assert float(WintersModel(policy='extrapolate').passive(0.3)) == pytest.approx(-1.0, rel=1e-12)


def test_winters_active_optimum_moves_longer_at_low_activation():
    # mean = 1.05 + 0.2 (1 − a): a = 1 → 1.05, a = 0.25 → 1.2
    winters = WintersModel()
    L = np.linspace(0.4, 1.5, 2201)
    assert L[np.argmax(winters.active(120.0, L))] == pytest.approx(1.05, abs=1e-3)
    assert L[np.argmax(winters.active(30.0, L))] == pytest.approx(1.2, abs=1e-3)
    assert float(winters.active(120.0, 1.05)) == pytest.approx(1.0, abs=1e-12)


def test_identified_raw_monomials_share_table_4_signs(identified):
    """Converted back to Table 4's basis (α in pps, powers of L), the identified stiffness has
    the same sign in all 28 coefficients as the reconstructed Table 4 (docs/model.md)."""
    from numpy.polynomial import polynomial as P
    c = identified.coefficients
    S = np.array(c.stiffness)
    raw = np.zeros((4, 7))
    for i in range(4):                                   # a^i = (α/120)^i → Table 4 row 4 − i
        poly = np.zeros(7)
        for j in range(7):                               # ℓ^j = ((L − center)/scale)^j
            term = S[i, j] * P.polypow([-c.length_center / c.length_scale, 1 / c.length_scale], j)
            poly[:len(term)] += term
        raw[3 - i] = poly[::-1] / 120.0**i               # column j ↔ L^(6 − j)
    alpha, L = 47.0, 0.93
    K = sum(raw[i, j] * alpha ** (3 - i) * L ** (6 - j) for i in range(4) for j in range(7))
    assert K == pytest.approx(float(identified.stiffness(alpha, L)), rel=1e-9)
    np.testing.assert_array_equal(np.sign(raw), np.sign(np.array(TABLE_4)))


def test_figures_smoke(tmp_path):
    """Two of the documentation figures render through main() (the full set: make figures)."""
    from muscle_ros.tools.figures import FIGURES, main
    assert main(['--out', str(tmp_path), '--only', 'fig3_passive', 'residuals']) == 0
    for name in ('fig3_passive', 'residuals'):
        png = tmp_path / f'{name}.png'
        assert png.read_bytes()[:8] == b'\x89PNG\r\n\x1a\n'
        assert png.stat().st_size < 120_000
    assert set(FIGURES) == {'fig3_passive', 'fig4_stiffness', 'fig6_force_length',
                            'fig7_spindle_ia', 'fig8_spindle_ii', 'fig10_eye', 'residuals',
                            'spinal_pathologies', 'spinal_clonus'}
