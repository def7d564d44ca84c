"""antid.identification.levmar against scipy.optimize.least_squares on problems with known minima."""
import numpy as np
import pytest
import scipy.optimize

from antid.identification.levmar import levenberg_marquardt

T = np.linspace(0, 4, 200)
RNG = np.random.default_rng(3)
# two decaying exponentials: y = a1 e^{-k1 t} + a2 e^{-k2 t} + noise, parameters (a1, k1, a2, k2)
TRUE = np.array([2.0, 0.7, -1.0, 3.0])
Y = TRUE[0] * np.exp(-TRUE[1] * T) + TRUE[2] * np.exp(-TRUE[3] * T) + 0.01 * RNG.standard_normal(len(T))


def resid(x):
    return x[0] * np.exp(-x[1] * T) + x[2] * np.exp(-x[3] * T) - Y


def jac(x):
    e1, e2 = np.exp(-x[1] * T), np.exp(-x[3] * T)
    return np.column_stack([e1, -x[0] * T * e1, e2, -x[2] * T * e2])


X0 = np.array([1.0, 0.3, -0.5, 5.0])
INF = np.full(4, np.inf)


def test_unconstrained_minimum_is_scipys():
    ref = scipy.optimize.least_squares(resid, X0, jac=jac, xtol=1e-15, ftol=1e-15, gtol=1e-15)
    res = levenberg_marquardt(resid, jac, X0, -INF, INF, ftol=1e-12)
    assert res.converged
    np.testing.assert_allclose(res.x, ref.x, rtol=1e-6)
    assert res.cost == pytest.approx(2 * ref.cost, rel=1e-10)
    np.testing.assert_allclose(res.jac, jac(res.x))


def test_an_active_bound_gives_scipys_constrained_minimum():
    # k2 held below its unconstrained optimum (~3): the minimum sits on the bound
    lo, hi = np.array([-10, 0, -10, 0]), np.array([10, 10, 10, 2.0])
    ref = scipy.optimize.least_squares(resid, np.minimum(X0, 1.9), jac=jac, bounds=(lo, hi),
                                       xtol=1e-15, ftol=1e-15, gtol=1e-15)
    res = levenberg_marquardt(resid, jac, X0, lo, hi, ftol=1e-12)
    assert res.x[3] == 2.0 and ref.x[3] == pytest.approx(2.0, abs=1e-8)
    np.testing.assert_allclose(res.x, ref.x, rtol=1e-5, atol=1e-8)
    assert res.cost == pytest.approx(2 * ref.cost, rel=1e-8)


def test_a_start_at_the_minimum_costs_one_evaluation():
    best = levenberg_marquardt(resid, jac, X0, -INF, INF, ftol=1e-12).x
    calls = []
    res = levenberg_marquardt(lambda x: calls.append(1) or resid(x), jac, best, -INF, INF, ftol=1e-9)
    assert res.converged and res.nfev == 1 and len(calls) == 1
    np.testing.assert_array_equal(res.x, best)


def test_stops_unconverged_at_max_nfev():
    res = levenberg_marquardt(resid, jac, X0, -INF, INF, ftol=1e-12, max_nfev=2)
    assert not res.converged and res.nfev == 2
    assert res.cost < float(resid(X0) @ resid(X0))       # the best point so far, with its Jacobian
    np.testing.assert_allclose(res.jac, jac(res.x))


def test_a_hopeless_fit_stops_where_its_caller_says():
    seen = []

    def hopeless(F, gain, nfev):
        seen.append((F, gain, nfev))
        return nfev >= 2

    res = levenberg_marquardt(resid, jac, X0, -INF, INF, ftol=1e-12, hopeless=hopeless)
    assert not res.converged and res.nfev == 2
    # asked at each accepted point with its cost and the Gauss–Newton step's predicted gain
    F, gain, nfev = seen[-1]
    assert F == res.cost and nfev == 2
    J, r = jac(res.x), resid(res.x)
    d = np.linalg.lstsq(J, -r, rcond=None)[0]
    assert gain == pytest.approx(float(r @ r - np.sum((r + J @ d) ** 2)), rel=1e-6)


@pytest.mark.parametrize("options", [{"max_nfev": 2}, {"ftol": 1e-3}, {"ftol": 1e-12}])
def test_the_gain_left_is_the_gauss_newton_reduction_at_the_result(options):
    # at whatever point the fit stops (evaluations spent, converged loosely or tightly), ``gain`` is
    # what a Gauss–Newton step from x predicts: ‖r‖² − ‖r + J d‖², d the linear least squares (numpy)
    res = levenberg_marquardt(resid, jac, X0, -INF, INF, **options)
    J, r = jac(res.x), resid(res.x)
    d = np.linalg.lstsq(J, -r, rcond=None)[0]
    assert res.gain == pytest.approx(float(r @ r - np.sum((r + J @ d) ** 2)), rel=1e-6, abs=1e-14)
