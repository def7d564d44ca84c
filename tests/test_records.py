"""antid.records: the lagged sums by FFT against numpy.correlate, record by record."""
import numpy as np

from antid.records import lagged_products


def test_lagged_products_are_numpys_correlation_pooled_over_records():
    rng = np.random.default_rng(4)
    # records of two lengths, one shorter than the largest lag, two channels against three
    a = [rng.standard_normal((n, 2)) for n in (300, 300, 121, 5)]
    b = [rng.standard_normal((len(x), 3)) for x in a]
    M = 9
    got = lagged_products(a, b, M)
    want = np.zeros((2 * M + 1, 2, 3))
    for x, y in zip(a, b):
        N = len(x)
        for i in range(2):
            for j in range(3):
                c = np.correlate(x[:, i], y[:, j], "full")      # c[N − 1 + τ] = Σ_n x[n + τ] y[n]
                for t in range(-M, M + 1):
                    if abs(t) < N:
                        want[M + t, i, j] += c[N - 1 + t]
    np.testing.assert_allclose(got, want, rtol=0, atol=1e-12 * np.max(np.abs(want)))
