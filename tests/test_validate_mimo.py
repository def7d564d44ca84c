"""Validation of a 2 × 2 model: a known simulated system, both inputs excited at once and one at a time."""
from __future__ import annotations

import json

import numpy as np
import pytest
import scipy.linalg
import scipy.signal
import scipy.stats

from antid.errors import AntidError
from antid.identification.frf import estimate_frf
from antid.lti import StateSpaceMatrices
from antid.modeldoc import Mode, ModelDocument, channels
from antid.validation.frfmatrix import estimate_frf_matrix
from antid.validation.kalman import SteadyStateKalman, filter_filterpy
from antid.validation.verdict import (
    CONSISTENT,
    NOT_CONSISTENT,
    MeasuredModes,
    hosking,
    ljung_box,
    mac,
    validate,
    validate_arrays,
)

FS = 50.0
#: (frequency Hz, damping, shape over the outputs, participation over the inputs)
MODES = [(2.0, 0.04, (1.0, 0.6), (1.0, 0.5)), (5.0, 0.03, (1.0, -0.8), (0.3, 1.0))]
STATIC = (1.0, 0.8)      # each output's first-order path from its own input (10 Hz corner)
Q_W, R_V = 1e-3, (1e-4, 4e-4)   # input-referred process noise, measurement noise per output
INPUTS, OUTPUTS = ["/u0", "/u1"], ["/y0", "/y1"]


def _continuous(modes=MODES):
    """Modal form: per mode q̈ = −ω²q − 2ζω q̇ + ω² ψᵀu, y += φ q; per output x' = −a x + a k u_o, y_o += x."""
    blocks_A, blocks_B, blocks_C = [], [], []
    for f, z, phi, psi in modes:
        w = 2 * np.pi * f
        blocks_A.append(np.array([[0.0, 1.0], [-w * w, -2 * z * w]]))
        blocks_B.append(np.vstack([np.zeros(2), w * w * np.array(psi)]))
        blocks_C.append(np.column_stack([np.array(phi), np.zeros(2)]))
    a = 2 * np.pi * 10.0
    blocks_A.append(-a * np.eye(2))
    blocks_B.append(a * np.diag(STATIC))
    blocks_C.append(np.eye(2))
    return scipy.linalg.block_diag(*blocks_A), np.vstack(blocks_B), np.hstack(blocks_C), np.zeros((2, 2))


def _discrete(A, B, C, D) -> StateSpaceMatrices:
    # scipy's ZOH, independent of antid.lti.c2d
    Ad, Bd, Cd, Dd, _ = scipy.signal.cont2discrete((A, B, C, D), 1 / FS, method="zoh")
    return StateSpaceMatrices(Ad, Bd, Cd, Dd)


def _document(ss: StateSpaceMatrices, modes=MODES) -> ModelDocument:
    return ModelDocument(kind="analytical", inputs=channels(INPUTS), outputs=channels(OUTPUTS),
                         sample_time_s=1 / FS, discrete=ss,
                         modes=[Mode(f, z, shape=tuple(complex(x) for x in phi)) for f, z, phi, _ in modes])


def _gain_off(ss: StateSpaceMatrices, o: int, i: int, factor: float) -> StateSpaceMatrices:
    """ss plus (factor − 1) times its element (o, i) alone, in parallel: only that element changes."""
    n, p, m = ss.A.shape[0], ss.C.shape[0], ss.B.shape[1]
    B2 = np.zeros((n, m))
    B2[:, i] = (factor - 1) * ss.B[:, i]
    C2 = np.zeros((p, n))
    C2[o] = ss.C[o]
    return StateSpaceMatrices(scipy.linalg.block_diag(ss.A, ss.A), np.vstack([ss.B, B2]), np.hstack([ss.C, C2]), ss.D)


TRUE = _discrete(*_continuous())


def _simulate(u: np.ndarray, seed: int) -> np.ndarray:
    """y of the true system, process noise w added to u (through B, as the filter's model) and white
    measurement noise; scipy's dlsim, independent of antid's simulator."""
    rng = np.random.default_rng(seed)
    w = np.sqrt(Q_W) * rng.standard_normal(u.shape)
    _, y, _ = scipy.signal.dlsim((TRUE.A, TRUE.B, TRUE.C, TRUE.D, 1 / FS), u + w)
    return y + rng.standard_normal(y.shape) * np.sqrt(R_V)


def _white(n: int, seed: int, excite=(True, True)) -> np.ndarray:
    u = 0.1 * np.random.default_rng(seed).standard_normal((n, 2))
    return u * np.array(excite, dtype=float)


@pytest.fixture(scope="module")
def together():
    """Both inputs excited at once: (train, val) records."""
    u = _white(40_000, 1)
    y = _simulate(u, 2)
    return [(u[:20_000], y[:20_000])], [(u[20_000:], y[20_000:])]


def test_true_model_is_consistent_with_nis_mean_p(together):
    train, val = together
    report = validate_arrays(_document(TRUE), train, val, FS)
    assert report.verdict == CONSISTENT, report.table()
    # the filter's noise model is the simulation's: NIS ~ χ²₂, mean 2 (± 3σ of a mean of 20 000 samples,
    # σ = √(2p/N) for independent ones)
    assert report.nis_mean == pytest.approx(2.0, abs=3 * np.sqrt(4 / 20_000) + 0.01)
    assert report.noise["R"] == pytest.approx(list(R_V), rel=0.1)
    assert report.noise["Q_w"] == pytest.approx([Q_W, Q_W], rel=0.1)
    assert [o.name for o in report.outputs] == OUTPUTS
    assert len(report.elements) == 4 and all(e.judged for e in report.elements)
    # per-output fit: the noise-limited closed form 100 (1 − σ_e/σ_y), σ_e the process and measurement
    # noise's share of y (simulated alone)
    yv = val[0][1]
    noise_only = _simulate(np.zeros_like(val[0][0]), 2)
    for o, metrics in enumerate(report.outputs):
        expected = 100 * (1 - np.std(noise_only[:, o]) / np.std(yv[:, o]))
        assert metrics.fit_percent == pytest.approx(expected, abs=3.0)
    assert report.fit_percent == pytest.approx(np.mean([o.fit_percent for o in report.outputs]))
    d = report.to_dict()
    assert d["consistent"] and len(d["outputs"]) == 2 and len(d["elements"]) == 4
    assert {e["element"] for e in d["elements"]} == {f"{y} <- {u}" for y in OUTPUTS for u in INPUTS}
    assert "per output" in report.table() and "FRF error per band of /y1 <- /u0" in report.table()


def test_one_elements_gain_off_by_30_percent_is_named(together):
    train, val = together
    report = validate_arrays(_document(_gain_off(TRUE, 1, 0, 1.3)), train, val, FS)
    assert report.verdict == NOT_CONSISTENT, report.table()
    failed = [k for k, ok in report.checks.items() if not ok]
    assert failed and all("/y1 <- /u0" in k for k in failed), failed
    assert "/y1 <- /u0" in report.verdict_text()


def test_a_mode_moved_by_5_percent_is_not_consistent(together):
    train, val = together
    moved = [(MODES[0][0] * 1.05, *MODES[0][1:]), MODES[1]]
    report = validate_arrays(_document(_discrete(*_continuous(moved)), moved), train, val, FS)
    assert report.verdict == NOT_CONSISTENT, report.table()
    failed = [b for e in report.elements for b in e.bands if b.judged and not b.passed]
    assert any(b.f_lo <= MODES[0][0] and b.f_hi >= MODES[0][0] * 1.05 for b in failed), report.table()


def test_inputs_excited_one_at_a_time_are_separated():
    # two records, each exciting one input: the pooled cross-spectrum is diagonal and H1 still
    # separates every element; the true model is consistent, the wrong gain is found
    u0, u1 = _white(16_000, 3, (True, False)), _white(16_000, 4, (False, True))
    y0, y1 = _simulate(u0, 5), _simulate(u1, 6)
    train = [(u0[:6000], y0[:6000]), (u1[:6000], y1[:6000])]
    val = [(u0[6000:], y0[6000:]), (u1[6000:], y1[6000:])]
    assert validate_arrays(_document(TRUE), train, val, FS).verdict == CONSISTENT
    report = validate_arrays(_document(_gain_off(TRUE, 0, 1, 0.7)), train, val, FS)
    failed = [k for k, ok in report.checks.items() if not ok]
    assert report.verdict == NOT_CONSISTENT and failed and all("/y0 <- /u1" in k for k in failed), report.table()


def test_a_log_exciting_input_0_only_judges_column_0_only():
    u = _white(24_000, 7, (True, False))
    y = _simulate(u, 8)
    train, val = [(u[:8000], y[:8000])], [(u[8000:], y[8000:])]
    # column 1 wrong by 50 %: not seen, never a false verdict
    report = validate_arrays(_document(_gain_off(TRUE, 1, 1, 1.5)), train, val, FS)
    judged = {(e.output, e.input) for e in report.elements if e.judged}
    assert judged == {(0, 0), (1, 0)}
    assert all(e.excited is None and not e.bands and "not excited" in e.reason
               for e in report.elements if e.input == 1)
    assert all("<- /u0" in k for k in report.checks)
    assert report.verdict == CONSISTENT, report.table()
    assert any("/y1 <- /u1: not judged" in n for n in report.notes)
    # column 0 wrong: found
    bad = validate_arrays(_document(_gain_off(TRUE, 1, 0, 1.3)), train, val, FS)
    assert bad.verdict == NOT_CONSISTENT


def test_mode_shapes_are_compared_by_mac(together):
    train, val = together
    # measured modes: the true frequencies, the first with its true shape, the second's shape wrong
    measured = MeasuredModes([Mode(2.0, 0.04, shape=(1 + 0j, 0.6 + 0j)), Mode(5.0, 0.03, shape=(1 + 0j, 0.8 + 0j))],
                             "given", ok=True)
    report = validate_arrays(_document(TRUE), train, val, FS, measured_modes=measured)
    macs = {round(c.model_hz, 3): c.mac for c in report.modes}
    assert macs[2.0] == pytest.approx(1.0)
    assert macs[5.0] == pytest.approx((1 - 0.64) ** 2 / (1.64 * 1.64))   # |aᴴb|² / (aᴴa bᴴb)
    d = report.to_dict()["modes"][0]
    assert d["mac"] == pytest.approx(1.0) and d["measured_shape"] == {"re": [1.0, 0.6], "im": [0.0, 0.0]}
    assert "MAC" in report.table()


def test_mac_closed_forms():
    rng = np.random.default_rng(0)
    a = rng.standard_normal(3) + 1j * rng.standard_normal(3)
    assert mac(a, (0.3 - 2j) * a) == pytest.approx(1.0)
    b = np.cross(a.conj(), rng.standard_normal(3)).conj()      # b ⟂ a in the Hermitian product
    b -= np.vdot(a, b) / np.vdot(a, a) * a
    assert mac(a, b) == pytest.approx(0.0, abs=1e-12)
    with pytest.raises(AntidError):
        mac([1, 0], [1, 0, 0])


def test_p_output_kalman_innovations_match_filterpy():
    ss = TRUE
    kf = SteadyStateKalman.design(ss, Q_W * ss.B @ ss.B.T, np.diag(R_V))
    u = _white(3000, 9)
    y = _simulate(u, 10)
    fast = kf.filter(u, y)
    ref, K = filter_filterpy(kf, u, y)
    assert fast.innovations.shape == (3000, 2)
    assert np.allclose(K, kf.K, rtol=1e-8, atol=1e-12)
    assert np.allclose(fast.innovations, ref.innovations, rtol=1e-8, atol=1e-12 * np.max(np.abs(y)))
    assert np.allclose(fast.S, ref.S)


def test_frf_matrix_is_welch_h1_with_the_input_cross_spectrum():
    # correlated inputs (u1 partly u0): H = S_yu S_uu⁻¹ from scipy.signal.csd recovers the true matrix,
    # and a 1 × 1 matrix estimate is the SISO estimate
    rng = np.random.default_rng(11)
    n = 40_000
    e = rng.standard_normal((n, 2))
    u = np.column_stack([e[:, 0], 0.7 * e[:, 0] + 0.5 * e[:, 1]]) * 0.1
    y = _simulate(u, 12)
    frf = estimate_frf_matrix([u], [y], FS, nperseg=1024)
    du, dy = u[1:], np.diff(y, axis=0)
    kw = dict(fs=FS, window="hann", nperseg=1024, noverlap=512, detrend="constant")
    f, _ = scipy.signal.csd(du[:, 0], du[:, 0], **kw)
    Suu = np.array([[scipy.signal.csd(du[:, j], du[:, i], **kw)[1] for j in range(2)] for i in range(2)])
    Syu = np.array([[scipy.signal.csd(du[:, i], dy[:, o], **kw)[1] for i in range(2)] for o in range(2)])
    H = np.moveaxis(Syu, -1, 0) @ np.linalg.inv(np.moveaxis(Suu, -1, 0))      # [f, o, i], of Δy
    H = H[1:] / (1 - np.exp(-2j * np.pi * f[1:] / FS))[:, None, None]
    assert np.allclose(frf.H, H, rtol=1e-9, atol=0)
    # its error is what the partial coherence says: |ΔH|² / (2 std²) of a complex Gaussian error is Exp(1)
    exact = TRUE.response_matrix(frf.f, 1 / FS)
    band = frf.f > 0.5                  # the first lines lose a window's mean of Δy
    for o in range(2):
        for i in range(2):
            el = frf.element(o, i)
            z = np.abs(el.H - exact[:, o, i]) ** 2 / (2 * el.H_std ** 2)
            assert np.mean(z[band]) == pytest.approx(1.0, abs=0.2), (o, i)
    one = estimate_frf_matrix([u[:, 0]], [y[:, 0]], FS, nperseg=1024).element(0, 0)
    siso = estimate_frf(u[:, 0], y[:, 0], FS, nperseg=1024)
    assert np.allclose(one.H, siso.H, rtol=1e-12) and np.allclose(one.coherence, siso.coherence, atol=1e-12)
    assert np.allclose(one.H_std, siso.H_std, rtol=1e-9) and one.n_averages == siso.n_averages


def test_hosking_is_ljung_box_scaled_for_one_channel_and_follows_its_definition():
    rng = np.random.default_rng(12)
    e = rng.standard_normal(3000)
    N, M = 3000, 25
    r = [np.sum((e[t:] - e.mean()) * (e[:N - t] - e.mean())) for t in range(M + 1)]
    lb = N * (N + 2) * sum((r[t] / r[0]) ** 2 / (N - t) for t in range(1, M + 1))
    assert ljung_box([e]) == pytest.approx(scipy.stats.chi2.sf(lb, M), rel=1e-9)
    assert hosking([e]) == pytest.approx(scipy.stats.chi2.sf(lb * N / (N + 2), M), rel=1e-9)
    # two channels, two records, by the definition (Hosking 1980, the modified statistic)
    recs = [rng.standard_normal((1500, 2)), rng.standard_normal((1200, 2))]
    cs = [x - x.mean(axis=0) for x in recs]
    Nt = 2700
    C = [sum(x[t:].T @ x[:len(x) - t] for x in cs) / Nt for t in range(M + 1)]
    C0i = np.linalg.inv(C[0])
    Q = Nt ** 2 * sum(np.trace(C[t].T @ C0i @ C[t] @ C0i) / (Nt - t) for t in range(1, M + 1))
    assert hosking(recs) == pytest.approx(scipy.stats.chi2.sf(Q, 4 * M), rel=1e-9)


def test_hosking_p_values_of_white_noise_are_uniform():
    rng = np.random.default_rng(13)
    p = [hosking([rng.standard_normal((2000, 2))]) for _ in range(200)]
    assert scipy.stats.kstest(p, "uniform").pvalue > 0.01


def _recording(u: np.ndarray, y: np.ndarray):
    from fieldlogs import Recording

    signals = {**{s: u[:, i] for i, s in enumerate(INPUTS)}, **{s: y[:, o] for o, s in enumerate(OUTPUTS)}}
    return Recording("simulated", FS, 0, signals, [(0, len(u))], {})


def test_validate_takes_lists_of_selectors_and_checks_their_count(together):
    (tu, ty), (vu, vy) = together[0][0], together[1][0]
    rec = _recording(np.vstack([tu, vu]), np.vstack([ty, vy]))
    report = validate(_document(TRUE), [rec], INPUTS, OUTPUTS, split=0.5)
    assert report.verdict == CONSISTENT and report.n_validation == 20_000
    with pytest.raises(AntidError, match=r"the model has 2 inputs .*1 input selector"):
        validate(_document(TRUE), [rec], "/u0", OUTPUTS)
    with pytest.raises(AntidError, match="^validation records have 1 input"):
        validate_arrays(_document(TRUE), together[0], [(vu[:, 0], vy)], FS)


def test_cli_validates_a_2x2_model_with_channels_from_flags_metadata_or_model(together, tmp_path, capsys):
    from antid_cli import main
    from fieldlogs import write_log

    u = np.vstack([together[0][0][0], together[1][0][0]])
    y = np.vstack([together[0][0][1], together[1][0][1]])
    period = int(round(1e9 / FS))
    chans = {**{s: (0, period, u[:, i]) for i, s in enumerate(INPUTS)},
             **{s: (0, period, y[:, o]) for o, s in enumerate(OUTPUTS)}}
    write_log(tmp_path / "meta.mcap", chans, {"input": ",".join(INPUTS), "output": ",".join(OUTPUTS)})
    write_log(tmp_path / "bare.mcap", chans)
    _document(TRUE).save(tmp_path / "true.json")
    _document(_gain_off(TRUE, 1, 0, 1.3)).save(tmp_path / "off.json")
    assert main(["validate", str(tmp_path / "meta.mcap"), str(tmp_path / "true.json"), "--split", "0.5"]) == 0
    assert "/u0,/u1 -> /y0,/y1" in capsys.readouterr().out
    assert main(["validate", str(tmp_path / "bare.mcap"), str(tmp_path / "off.json"), "--split", "0.5"]) == 1
    out = capsys.readouterr().out
    assert "verdict: NOT consistent (frf /y1 <- /u0" in out
    assert main(["validate", str(tmp_path / "bare.mcap"), str(tmp_path / "true.json"), "--split", "0.5",
                 "--input", "/u0,/u1", "--output", "/y0,/y1", "--json"]) == 0
    assert len(json.loads(capsys.readouterr().out)["elements"]) == 4
    assert main(["validate", str(tmp_path / "bare.mcap"), str(tmp_path / "true.json"), "--input", "/u0"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("error: ") and "2 inputs" in err and len(err.strip().splitlines()) == 1


def test_modes_measured_on_a_2x2_log_carry_shapes_that_mac_compares(together):
    # measure_modes of several inputs and outputs identifies the log as m x p: the true modes
    # with their true shapes, which validation then compares with the model's by MAC; a model
    # whose 5 Hz shape has the wrong sign on output 1 shows MAC (1 - 0.64)^2 / 1.64^2
    from antid import measure_modes
    (tu, ty), (vu, vy) = together[0][0], together[1][0]
    rec = _recording(np.vstack([tu, vu]), np.vstack([ty, vy]))
    measured = measure_modes([rec], INPUTS, OUTPUTS)
    assert measured.ok and "2 x 2" in measured.source
    found = sorted(measured.modes, key=lambda m: m.frequency_hz)
    np.testing.assert_allclose([m.frequency_hz for m in found], [2.0, 5.0], rtol=0.01)
    for m, (_, _, phi, _) in zip(found, MODES):
        assert mac(m.shape, phi) > 0.99
    report = validate(_document(TRUE), [rec], INPUTS, OUTPUTS, split=0.5, measured_modes=measured)
    assert [round(c.mac, 2) for c in report.modes] == [1.0, 1.0]
    wrong = [MODES[0], (5.0, 0.03, (1.0, 0.8), MODES[1][3])]
    report = validate(_document(TRUE, modes=wrong), [rec], INPUTS, OUTPUTS, split=0.5, measured_modes=measured)
    assert report.modes[1].mac == pytest.approx((1 - 0.8 * 0.8) ** 2 / (1.64 * 1.64), abs=0.02)
