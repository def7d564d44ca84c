"""The multichannel benchmark's figures of merit (bench/_metrics.py), its order-scan protocol
(bench/_peers.py) and its two-axis stand-in, against closed forms, python-control and scipy."""
from __future__ import annotations

import doctest
import sys
from pathlib import Path

import numpy as np
import pytest
import scipy.signal

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "bench"))

import _metrics  # noqa: E402
import _peers  # noqa: E402
from _metrics import (  # noqa: E402
    Modes,
    frf_error_db,
    frf_matrix,
    h1_matrix,
    mac,
    match_modes,
    model_modes,
    score_modes,
    vaf,
)


def test_docstring_examples_run():
    assert doctest.testmod(_metrics, optionflags=doctest.NORMALIZE_WHITESPACE).failed == 0


def _modal(f, zeta, shapes, parts, integrators=0):
    """Continuous modal system: q̈ + 2ζω q̇ + ω² q = γᵀu, y = Σ φ q (+ integrators of u0 into y0)."""
    k, p, m = len(f), shapes.shape[1], parts.shape[1]
    n = 2 * k + integrators
    A, B, C = np.zeros((n, n)), np.zeros((n, m)), np.zeros((p, n))
    for i, (fi, zi) in enumerate(zip(f, zeta)):
        w = 2 * np.pi * fi
        A[2 * i, 2 * i + 1] = 1.0
        A[2 * i + 1, 2 * i], A[2 * i + 1, 2 * i + 1] = -w * w, -2 * zi * w
        B[2 * i + 1], C[:, 2 * i] = parts[i], shapes[i]
    for j in range(integrators):
        B[2 * k + j, 0], C[0, 2 * k + j] = 1.0, 1.0
    return A, B, C, np.zeros((p, m))


F0, Z0 = np.array([1.5, 2.7, 4.0, 9.0]), np.array([0.02, 0.05, 0.5, 0.01])
SHAPES = np.array([[1.0, -0.4, 0.2], [0.3, 1.0, 0.7], [1.0, 1.0, 1.0], [0.0, 0.2, 1.0]])
PARTS = np.array([[1.0, 0.2], [0.1, 1.0], [1.0, 1.0], [0.5, 0.5]])


def test_model_modes_of_a_sampled_modal_system_in_any_basis():
    # scipy's ZOH of a known modal system, in a random state basis: the modes in 1-5 Hz with
    # ζ ≤ 0.3 (not 4 Hz at ζ = 0.5, not 9 Hz, not the integrator) at their exact f and ζ, and
    # C v proportional to the true real shape
    dt = 0.01
    A, B, C, D = _modal(F0, Z0, SHAPES, PARTS, integrators=1)
    Ad, Bd, Cd, _, _ = scipy.signal.cont2discrete((A, B, C, D), dt)
    T = np.random.default_rng(3).standard_normal(A.shape)
    found = model_modes(T @ Ad @ np.linalg.inv(T), Cd @ np.linalg.inv(T), dt, (1.0, 5.0))
    np.testing.assert_allclose(found.f, F0[:2], rtol=1e-9)
    np.testing.assert_allclose(found.zeta, Z0[:2], rtol=1e-7)
    assert [mac(s, t) for s, t in zip(found.shapes, SHAPES[:2])] == pytest.approx([1.0, 1.0], abs=1e-12)
    assert len(model_modes(Ad, Cd, dt, (1.0, 5.0), max_damping=0.6).f) == 3


def test_mac_closed_forms():
    a = np.array([1.0 + 2j, -0.5, 3j])
    assert mac(a, (0.3 - 2j) * a) == pytest.approx(1.0, abs=1e-14)
    assert mac([1.0, 0.0], [0.0, 1.0]) == 0.0
    assert mac([1.0, 1.0], [1.0, -1.0]) == pytest.approx(0.0, abs=1e-15)
    assert mac([1.0, 1j], [1.0, 1.0]) == pytest.approx(0.5)          # |1 - 1j|² / (2 · 2)
    b = np.array([0.2, 1.0 - 1j, 2.0])
    assert mac(a, b) == pytest.approx(mac(b, a))


def test_match_modes_nearest_within_tolerance_one_to_one():
    assert match_modes([2.098], [2.0]) == [0]                             # 4.9 %
    assert match_modes([2.102], [2.0]) == [None]                          # 5.1 %
    # two true modes near one identified: the nearer takes it, the other is not found
    assert match_modes([3.0], [2.95, 3.02]) == [None, 0]
    assert match_modes([], [1.0]) == [None]


def test_score_modes_worst_errors_over_the_matches():
    truth = Modes(np.array([1.0, 2.0, 3.0]), np.array([0.02, 0.01, 0.04]),
                  np.array([[1.0, 0.0], [0.0, 1.0], [1.0, 1.0]]))
    got = Modes(np.array([2.06, 1.02, 9.0]), np.array([0.012, 0.02, 0.04]),
                np.array([[1.0, 1.0], [1.0, 0.0], [1.0, 0.0]]))
    s = score_modes(got, truth)
    assert (s.found, s.expected) == (2, 3)
    assert s.worst_df_pct == pytest.approx(3.0) and s.worst_dz_pct == pytest.approx(20.0)
    assert s.min_mac == pytest.approx(0.5)                                # [1, 1] against [0, 1]
    np.testing.assert_allclose(s.df_pct, [2.0, 3.0, np.nan])
    np.testing.assert_allclose(s.dz_pct, [0.0, 20.0, np.nan], atol=1e-12)
    assert (s.within(2.5, 30.0), s.within(3.5, 30.0), s.within(3.5, 19.0)) == (1, 2, 1)
    none = score_modes(Modes(np.array([]), np.array([]), np.zeros((0, 2))), truth)
    assert none.found == 0 and np.isnan(none.worst_df_pct)


def test_frf_matrix_is_python_controls():
    control = pytest.importorskip("control")
    rng = np.random.default_rng(1)
    A = np.diag([0.9, -0.5, 0.3, 0.95]) + 0.05 * rng.standard_normal((4, 4))
    B, C, D = rng.standard_normal((4, 3)), rng.standard_normal((2, 4)), rng.standard_normal((2, 3))
    f, dt = np.linspace(0.0, 5.0, 7), 0.1
    ref = control.ss(A, B, C, D, dt)(np.exp(2j * np.pi * f * dt))        # (p, m, F)
    np.testing.assert_allclose(frf_matrix(A, B, C, D, f, dt), np.moveaxis(ref, -1, 0), rtol=1e-10)


def test_frf_matrix_continuous_double_integrator():
    # a Jordan block: 1/s² exactly
    f = np.array([0.5, 2.0])
    H = frf_matrix([[0.0, 1.0], [0.0, 0.0]], [[0.0], [1.0]], [[1.0, 0.0]], [[0.0]], f, None)
    np.testing.assert_allclose(H[:, 0, 0], 1 / (2j * np.pi * f) ** 2, rtol=1e-12)


def test_h1_matrix_separates_correlated_inputs():
    # y = G(z) u for a 2 × 2 FIR G, u2 correlated with u1: H1 recovers G's DTFT, γ² = 1
    rng = np.random.default_rng(2)
    n = 2 ** 16
    w = rng.standard_normal((n, 2))
    u = np.column_stack([w[:, 0], 0.8 * w[:, 0] + 0.6 * w[:, 1]])
    taps = {(0, 0): [1.0, 0.5], (0, 1): [0.0, -0.3], (1, 0): [0.2, 0.0, 0.1], (1, 1): [0.7]}
    y = np.zeros((n, 2))
    for (i, j), b in taps.items():
        y[:, i] += scipy.signal.lfilter(b, [1.0], u[:, j])
    frf = h1_matrix([(u[: n // 2], y[: n // 2]), (u[n // 2:], y[n // 2:])], 10.0, 512)
    for (i, j), b in taps.items():
        G = scipy.signal.freqz(b, worN=frf.f, fs=10.0)[1]
        np.testing.assert_allclose(frf.H[:, i, j], G, atol=0.02)
    assert frf.coherence.min() > 0.999


def test_h1_matrix_coherence_is_the_signal_share():
    # white inputs, static gains, white output noise: γ²_i = S_signal / (S_signal + σ²) per line
    rng = np.random.default_rng(4)
    n = 2 ** 16
    u = rng.standard_normal((n, 2))
    y = u @ np.array([[1.0, 1.0], [0.5, 0.0]]).T + rng.standard_normal((n, 2)) * np.sqrt([2.0, 0.25])
    frf = h1_matrix([(u, y)], 1.0, 256)
    assert np.median(frf.coherence, axis=0) == pytest.approx([2 / 4, 0.25 / 0.5], abs=0.02)
    np.testing.assert_allclose(np.median(frf.H.real, axis=0), [[1.0, 1.0], [0.5, 0.0]], atol=0.03)


def test_frf_error_db_known_offsets_and_masks():
    ref = np.exp(1j * np.linspace(0, 3, 5))[:, None, None] * np.ones((5, 2, 2))
    gains_db = np.array([[0.0, -6.0], [2.0, 1.0]])
    model = ref * 10 ** (gains_db / 20) * np.exp(0.3j)                   # phase ignored
    med, per = frf_error_db(model, ref)
    assert med == pytest.approx(1.5) and per == pytest.approx(np.abs(gains_db))
    lines = np.ones((5, 2), bool)
    lines[:, 1] = False                                                  # output 2 never coherent
    med, per = frf_error_db(model, ref, lines)
    assert med == pytest.approx(3.0) and np.isnan(per[1]).all()
    model[0] *= 100                                                      # a line left out (F,)
    assert frf_error_db(model, ref, np.arange(5) > 0)[0] == pytest.approx(1.5)


def _simulate(A, B, C, D, u, x0):
    return scipy.signal.dlsim((A, B, C, D, 1.0), u, x0=x0)[1]


def test_vaf_initial_state_by_least_squares():
    rng = np.random.default_rng(5)
    A = np.array([[0.95, 0.2], [-0.2, 0.95]])
    B, C, D = rng.standard_normal((2, 2)), rng.standard_normal((2, 2)), np.zeros((2, 2))
    recs = []
    for k in range(2):                                                   # each record its own x0
        u = rng.standard_normal((400, 2))
        recs.append((u, _simulate(A, B, C, D, u, [5.0 * (k + 1), -3.0])))
    assert vaf(A, B, C, D, recs) == pytest.approx([100.0, 100.0], abs=1e-8)
    # a model with no response explains nothing: VAF 0 exactly
    assert vaf(A, np.zeros((2, 2)), np.zeros((2, 2)), D, recs) == pytest.approx([0.0, 0.0], abs=1e-12)


def test_vaf_with_output_noise_is_one_minus_the_noise_share():
    rng = np.random.default_rng(6)
    A, B, C, D = np.array([[0.8]]), np.array([[1.0]]), np.array([[1.0], [0.5]]), np.zeros((2, 1))
    u = rng.standard_normal((40_000, 1))
    clean = _simulate(A, B, C, D, u, [0.0])
    sigma = np.array([0.5, 0.1])
    y = clean + sigma * rng.standard_normal(clean.shape)
    expected = 100 * (1 - sigma ** 2 / y.var(axis=0))
    assert vaf(A, B, C, D, [(u, y)]) == pytest.approx(expected, abs=0.3)


def test_vaf_of_a_diverging_model_is_minus_infinity():
    u = np.ones((5000, 1))
    assert vaf([[1.5]], [[1.0]], [[1.0]], [[0.0]], [(u, u)]).tolist() == [-np.inf]


def test_peer_scans_on_the_last_30_percent_and_refits_on_all(monkeypatch):
    # a fake peer: order 4 is the true model, the others a poorer one; the scan must keep 4 on
    # the validation slice (the last 30 %) and refit it on all the data it was given
    rng = np.random.default_rng(7)
    A, B = np.diag([0.9, 0.5, -0.3, 0.7]), rng.standard_normal((4, 2))
    C, D = rng.standard_normal((2, 4)), np.zeros((2, 2))
    u = rng.standard_normal((1000, 2))
    y = _simulate(A, B, C, D, u, np.zeros(4)) + 0.01 * rng.standard_normal((1000, 2))
    calls = []

    def fake(u_, y_, dt, orders, horizon=None):
        calls.append((len(u_), list(orders)))
        return [(A, B, C, D) if n == 4 else (0.5 * A, B, C, D) for n in orders]

    monkeypatch.setitem(_peers.FITTERS, "fake", fake)
    peer = _peers.Peer("fake", [2, 4, 6])
    model = peer(u, y, 10.0)
    assert peer.chosen == 4 and model[0] is A
    assert calls == [(700, [2, 4, 6]), (1000, [4])]
    assert peer.scan[4] > 99.9 > max(peer.scan[2], peer.scan[6])


def test_two_axis_truth_is_the_simulators_own_loop():
    from _twoaxis import make_two_axis_case
    u, y, fs, truth = make_two_axis_case(0, "azimuth", 2.0)
    assert u.shape == y.shape == (400, 2) and fs == 200.0 and not u[:, 1].any()
    A, B, C, D = truth.discrete
    found = model_modes(A, C, 1 / fs, truth.band)
    light = found.zeta < 0.3                 # the truth lists the modes with ζ < 0.3
    found = type(found)(found.f[light], found.zeta[light], found.shapes[light])
    np.testing.assert_allclose(found.f, truth.modes.f, rtol=1e-9)
    np.testing.assert_allclose(found.zeta, truth.modes.zeta, rtol=1e-6)
    assert min(mac(a, b) for a, b in zip(found.shapes, truth.modes.shapes)) > 1 - 1e-12
    assert np.sum(np.isclose(np.linalg.eigvals(A), 1.0)) == truth.integrators


def test_cdplayer_protocol_gives_the_identifier_the_first_70_percent(realdata_dir):
    import bench_mimo
    from bench_mimo import cdplayer_protocol
    seen = []

    def nothing(u, y, fs):                # a model with no response: VAF 0 on every output
        seen.append((u.shape, y.shape, fs))
        return np.eye(1), np.zeros((1, 2)), np.zeros((2, 1)), np.zeros((2, 2))

    res = cdplayer_protocol(nothing, realdata_dir / "daisy-cdplayer" / "CD_player_arm.dat")
    assert seen == [((1434, 2), (1434, 2), bench_mimo.CD_FS)]
    assert res.vaf == pytest.approx([0.0, 0.0], abs=1e-12)


def test_bench_scores_the_true_model_perfectly(monkeypatch):
    # antid's slot fed the simulator's own model and modes: every mode found with no error, MAC 1,
    # FRF error 0
    import types

    import bench_mimo
    from _twoaxis import make_two_axis_case
    u, y, fs, truth = make_two_axis_case(3, "both", 60.0)
    (ue, ye), (uv, yv) = bench_mimo._split(u, y)
    judge = bench_mimo._sim_judge([(ue, ye)], [(uv, yv)], fs, truth)
    A, B, C, D = truth.discrete
    modes = [types.SimpleNamespace(kind="flexible", frequency_hz=f, damping=z, shape=s)
             for f, z, s in zip(truth.modes.f, truth.modes.zeta, truth.modes.shapes)]
    doc = types.SimpleNamespace(discrete=types.SimpleNamespace(A=A, B=B, C=C, D=D), sample_time_s=1 / fs,
                                modes=modes)
    monkeypatch.setattr(bench_mimo, "antid_identify", lambda us, ys, fs_: doc)
    row = bench_mimo.run_antid(judge, [ue], [ye], fs)
    n = len(truth.modes.f)
    assert n >= 8 and (row.modes.found, row.modes.within(1e-9, 1e-9)) == (n, n)
    assert row.modes.min_mac == pytest.approx(1.0)
    assert row.frf_db == pytest.approx(0.0, abs=1e-9) and np.nanmax(row.frf_elements) < 1e-9
