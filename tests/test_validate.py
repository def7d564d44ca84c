"""Validation metrics and verdict on simulated field tests of the built-in dsn34 and dsn70 (antid.simulate)."""
from __future__ import annotations

import dataclasses
import json
import re

import numpy as np
import pytest

from antid.analytical.antennas import load_antenna
from antid.analytical.loop import analytical_document
from antid.errors import AntidError
from antid.identification.multichannel import measure_modes
from antid.lti import StateSpaceMatrices
from antid.modeldoc import Mode, ModelDocument, channels
from antid.records import split_records
from antid.simulate import SensorNoise, simulate_test, write_test
from antid.validation.verdict import (
    BAND_FILTER_ORDER,
    CONSISTENT,
    INCONCLUSIVE,
    NOT_CONSISTENT,
    MeasuredModes,
    band_gain,
    band_pass,
    comparable,
    ljung_box,
    nrmse_fit,
    pair_modes,
    validate_arrays,
)
from antid_cli import main

RATE = 200.0
OTHER = {"dsn34": "dsn70", "dsn70": "dsn34"}


def _moved(cfg, factor=1.05):
    """``cfg`` with its first structural mode moved by ``factor``."""
    modes = list(cfg.modes)
    modes[0] = dataclasses.replace(modes[0], frequency_hz=factor * modes[0].frequency_hz)
    return cfg.replace(modes=tuple(modes))


def _split(test, mode="tail"):
    return split_records([(test.signals["rate_cmd"], test.signals["encoder"])], 0.7, mode)


def _recording(test):
    from fieldlogs import Recording

    n = len(test.signals["rate_cmd"])
    return Recording("simulated", RATE, 0, {"u": test.signals["rate_cmd"], "y": test.signals["encoder"]},
                     [(0, n)], {})


@pytest.mark.parametrize("excitation", ["white_noise", "multisine"])
@pytest.mark.parametrize("antenna", ["dsn34", "dsn70"])
def test_true_model_passes_moved_mode_and_other_antenna_fail(antenna, excitation):
    cfg = load_antenna(antenna)
    test = simulate_test(cfg, excitation=excitation, duration_s=240, amplitude=0.05, wind=2000, seed=7)
    train, val, desc = _split(test)
    models = {"true": analytical_document(cfg), "moved": analytical_document(_moved(cfg)),
              "other": analytical_document(load_antenna(OTHER[antenna]))}
    verdicts = {k: validate_arrays(m, train, val, RATE, split=desc) for k, m in models.items()}
    assert verdicts["true"].consistent, verdicts["true"].table()
    assert not verdicts["moved"].consistent, verdicts["moved"].table()
    assert not verdicts["other"].consistent, verdicts["other"].table()
    # the moved mode fails where it lives: a failed band holds the loop mode that moved most
    band = (0.1, 15.0)
    pairs = pair_modes(comparable(models["true"].modes, band), comparable(models["moved"].modes, band))
    shifted = max(pairs, key=lambda p: abs(p.frequency_error_percent or 0))
    failed = [b for b in verdicts["moved"].bands if not b.passed]
    assert any(b.f_lo <= shifted.measured_hz <= b.f_hi or b.f_lo <= shifted.model_hz <= b.f_hi for b in failed)


@pytest.mark.parametrize("antenna", ["dsn34", "dsn70"])
def test_fit_of_true_model_is_the_noise_limited_value(antenna):
    """No wind: white encoder noise of known σ is all that separates y from the true model."""
    sigma = 2e-4
    cfg = load_antenna(antenna)
    test = simulate_test(cfg, excitation="white_noise", duration_s=200, amplitude=0.05, wind=0.0,
                         encoder_bits=None, noise=SensorNoise(encoder_rad=sigma), seed=11)
    train, val, desc = _split(test)
    report = validate_arrays(analytical_document(cfg), train, val, RATE, split=desc)
    y = val[0][1]
    expected = 100 * (1 - sigma / np.std(y))        # closed form for y = y_true + e
    assert report.fit_percent == pytest.approx(expected, abs=0.3)
    # noise model right (white measurement noise only): innovations white, NIS ~ χ²₁
    assert report.nis_mean == pytest.approx(1.0, abs=0.05)
    assert report.innovation_whiteness_p > 1e-3 and not report.notes
    assert report.consistent


def test_wind_colours_the_innovations_and_the_report_says_it_does_not_decide():
    cfg = load_antenna("dsn34")
    test = simulate_test(cfg, excitation="white_noise", duration_s=120, amplitude=0.05, wind=2000, seed=3)
    train, val, desc = _split(test)
    report = validate_arrays(analytical_document(cfg), train, val, RATE, split=desc)
    assert report.innovation_whiteness_p < 1e-3 and report.consistent
    text = report.table()
    assert "innovations coloured" in text and "not part of the verdict" in text
    assert any("coloured" in n for n in report.to_dict()["notes"])


def test_a_chirp_s_tail_cannot_judge_the_modes_and_says_so():
    # a chirp split at its tail validates on the top of its sweep only: the model's modes lie
    # where that part gives no evidence, so the verdict is inconclusive (exit 4) and says which
    # modes and how to judge more; interleaved blocks cover the sweep and judge every mode
    cfg = load_antenna("dsn34")
    doc = analytical_document(cfg)
    test = simulate_test(cfg, excitation="chirp", duration_s=120, seed=3)
    reports = {}
    for mode in ("tail", "interleaved"):
        train, val, desc = _split(test, mode)
        reports[mode] = validate_arrays(doc, train, val, RATE, split=desc)
    tail, inter = reports["tail"], reports["interleaved"]
    light = [m.frequency_hz for m in comparable(doc.modes, (0.0, RATE / 2))]
    assert tail.verdict == INCONCLUSIVE and not tail.consistent
    assert sorted(tail.unjudged_modes) == pytest.approx(sorted(light))
    assert tail.excited[0] > max(light)             # the tail's sweep is above every mode
    assert re.search(r"no evidence.*--split-mode interleaved", tail.table())
    assert tail.table().splitlines()[-1].startswith("verdict: INCONCLUSIVE")
    assert inter.verdict == CONSISTENT and not inter.unjudged_modes, inter.table()


def test_pair_modes_nearest_first_and_unmatched_on_both_sides():
    model = [Mode(1.0, 0.02), Mode(2.0, 0.03), Mode(7.0, 0.01)]
    measured = [Mode(2.15, 0.031, ci95={"frequency_hz": [2.0, 2.2], "damping": [0.02, 0.04]}),
                Mode(1.95, 0.029), Mode(4.0, 0.05)]
    pairs = pair_modes(model, measured)
    by_model = {p.model_hz: p for p in pairs}
    assert by_model[2.0].measured_hz == 1.95           # nearest wins, 2.15 is left over
    assert by_model[1.0].measured_hz is None and by_model[7.0].measured_hz is None   # > 20 % away
    unmatched = sorted(p.measured_hz for p in pairs if p.model_hz is None)
    assert unmatched == [2.15, 4.0]
    assert next(p for p in pairs if p.measured_hz == 2.15).measured_ci95["frequency_hz"] == [2.0, 2.2]
    assert [p.model_hz or p.measured_hz for p in pairs] == sorted(p.model_hz or p.measured_hz for p in pairs)


def test_measured_modes_come_from_identification_and_failure_is_reported(tmp_path):
    rng = np.random.default_rng(1)
    from fieldlogs import Recording
    n = 20000
    noise = Recording("noise", RATE, 0, {"u": rng.standard_normal(n), "y": rng.standard_normal(n)}, [(0, n)], {})
    mm = measure_modes([noise], "u", "y")
    assert not mm.ok and mm.modes == [] and "identification failed" in mm.source and "coheren" in mm.source
    test = simulate_test(load_antenna("dsn34"), excitation="white_noise", duration_s=120, amplitude=0.05,
                         wind=500, seed=2)
    train, val, desc = _split(test)
    report = validate_arrays(analytical_document(load_antenna("dsn34")), train, val, RATE, split=desc,
                             measured_modes=mm)
    assert report.modes == [] and "identification failed" in report.table()


def test_split_tail_and_interleaved():
    u = np.arange(10000.0)
    train, val, desc = split_records([(u, u)], 0.7, "tail")
    assert [len(p[0]) for p in train] == [7000] and val[0][0][0] == 7000 and "last 30 %" in desc
    train, val, desc = split_records([(u, u)], 0.7, "interleaved")
    assert len(train) == len(val) == 10 and all(len(v[0]) == 300 for v in val)
    assert np.array_equal(np.sort(np.concatenate([p[0] for p in train + val])), u)
    with pytest.raises(AntidError, match="split"):
        split_records([(u, u)], 1.5, "tail")


def test_nrmse_fit_closed_form_and_ljung_box_on_known_sequences():
    rng = np.random.default_rng(0)
    y = np.sin(np.linspace(0, 20, 5000))
    e = 0.1 * rng.standard_normal(5000)
    nrmse = np.linalg.norm(e) / np.linalg.norm(y + e - np.mean(y + e))
    assert nrmse_fit([y + e], [y]) == pytest.approx(100 * (1 - nrmse))
    assert ljung_box([rng.standard_normal(5000)]) > 1e-3
    ar = np.zeros(5000)
    for k in range(1, 5000):             # AR(1), clearly coloured
        ar[k] = 0.5 * ar[k - 1] + e[k]
    assert ljung_box([ar]) < 1e-10


@pytest.mark.parametrize("fs, band", [(200.0, (0.05, 20.0)), (10.0, (0.1, 2.0)), (10_000.0, (50.0, 3000.0)),
                                      (2000.0, (5.0, 999.9))])
def test_band_pass_is_scipys_butterworth_forward_and_backward(fs, band):
    # the gain is butter's |H|² (sosfreqz); inside the record the filtered signal is sosfiltfilt's
    # (they differ only where sosfiltfilt's 27-sample padding leaves its edge transients)
    from scipy import signal
    if band[1] < 0.99 * fs / 2:
        sos = signal.butter(BAND_FILTER_ORDER, band, "bandpass", fs=fs, output="sos")
    else:
        sos = signal.butter(BAND_FILTER_ORDER, band[0], "highpass", fs=fs, output="sos")
    f = np.linspace(0, fs / 2, 1001)
    np.testing.assert_allclose(band_gain(f, fs, band), np.abs(signal.sosfreqz(sos, f, fs=fs)[1]) ** 2,
                               rtol=0, atol=1e-9)
    rng = np.random.default_rng(3)
    n = 120_000
    x = 0.01 * np.cumsum(rng.standard_normal(n)) + rng.standard_normal(n)     # a drift and noise
    inside = slice(n // 4, 3 * n // 4)
    ref = signal.sosfiltfilt(sos, x)
    got = band_pass([x, x[: n // 2]], fs, band)
    assert np.max(np.abs(got[0] - ref)[inside]) < 1e-6 * np.std(ref)
    assert got[1].shape == (n // 2,)


def test_report_goes_into_a_model_document(validate_model_document):
    cfg = load_antenna("dsn70")
    test = simulate_test(cfg, excitation="multisine", duration_s=120, amplitude=0.05, wind=500, seed=4)
    train, val, desc = _split(test, "interleaved")
    doc = analytical_document(cfg)
    doc.validation = validate_arrays(doc, train, val, RATE, split=desc,
                                     measured_modes=MeasuredModes([Mode(1.0, 0.05)], "given", ok=True)).to_dict()
    d = json.loads(doc.to_json())
    validate_model_document(d)
    v = d["validation"]
    assert {"fit_percent", "prediction_fit_percent", "innovation_whiteness_p", "nis_mean", "frf_bands",
            "modes", "modes_source", "notes", "consistent"} <= set(v)
    assert "interleaved" in v["split"]
    assert any(m["measured_hz"] == 1.0 and m["model_hz"] is not None for m in v["modes"])


@pytest.fixture(scope="module")
def logs(tmp_path_factory):
    d = tmp_path_factory.mktemp("validate_cli")
    test = simulate_test(load_antenna("dsn34"), excitation="white_noise", duration_s=150, amplitude=0.05,
                         wind=500, seed=5)
    write_test(test, d / "dsn34.mcap")
    analytical_document(load_antenna("dsn34")).save(d / "dsn34.json")
    analytical_document(load_antenna("dsn70")).save(d / "dsn70.json")
    return d


def test_cli_validate_measured_modes_and_exit_codes(logs, capsys, tmp_path):
    png = tmp_path / "v.png"
    assert main(["validate", str(logs / "dsn34.mcap"), str(logs / "dsn34.json"), "--plot", str(png), "--json"]) == 0
    v = json.loads(capsys.readouterr().out)
    assert v["consistent"] is True and "identified" in v["modes_source"]
    paired = [m for m in v["modes"] if m["model_hz"] is not None and m["measured_hz"] is not None]
    # the measured modes (identification on the log) agree with the true model's
    truth = comparable(analytical_document(load_antenna("dsn34")).modes, (0.1, 15.0))
    assert len(paired) == len(truth)
    for m in paired:
        assert abs(m["frequency_error_percent"]) < 1.0, m
        assert abs(m["measured_damping"] / m["model_damping"] - 1) < 0.3, m
        lo, hi = m["measured_ci95"]["frequency_hz"]
        assert lo < m["measured_hz"] < hi and hi - lo < 0.05 * m["measured_hz"]
    assert png.stat().st_size > 10_000
    assert main(["validate", str(logs / "dsn34.mcap"), str(logs / "dsn70.json")]) == 1
    out = capsys.readouterr().out
    assert "verdict: NOT consistent" in out and "measured = identified" in out and "[95 % CI]" in out
    assert main(["validate", str(logs / "dsn34.mcap"), str(logs / "dsn34.json"), "--input", "/az/nope"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("error: ") and "/az/nope" in err and len(err.strip().splitlines()) == 1


def _stable_document(dt: float) -> ModelDocument:
    """A 0-integrator plant: a 5 Hz mode (ζ = 0.1) and a real pole at 20 Hz, ZOH at dt."""
    import control

    w = 2 * np.pi * 5.0
    G = control.tf([w ** 2], [1, 2 * 0.1 * w, w ** 2]) * control.tf([2 * np.pi * 20], [1, 2 * np.pi * 20])
    d = control.c2d(control.ss(G), dt, method="zoh")
    return ModelDocument(kind="analytical", inputs=channels("u"), outputs=channels("y"), sample_time_s=dt,
                         discrete=StateSpaceMatrices(d.A, d.B, d.C, d.D), modes=[])


def test_zero_integrator_model_fit_offset_and_rate_fit():
    # no integrator: the output offset (an encoder zero) is fitted, the "rate" fit is the fit of y
    # itself (Δ⁰), and the fit of the true model is the noise-limited closed form
    from antid.lti import simulate_discrete
    doc = _stable_document(1 / RATE)
    ss = doc.discrete
    rng = np.random.default_rng(8)
    u = rng.standard_normal(40000)
    sigma = 0.05
    y = simulate_discrete(ss.A, ss.B, ss.C, ss.D, u[:, None])[:, 0] + 3.0 + sigma * rng.standard_normal(40000)
    train, val, desc = split_records([(u, y)], 0.7, "tail")
    report = validate_arrays(doc, train, val, RATE, split=desc)
    yv = val[0][1]
    expected = 100 * (1 - sigma / np.std(yv))
    assert report.integrators == 0
    assert report.fit_percent == pytest.approx(expected, abs=0.5)
    assert report.rate_fit_percent == report.fit_percent
    # a constant input and an output offset are one DC offset for a stable plant (DC gain 1 here)
    assert report.offsets["input"][0] + report.offsets["output"][0] == pytest.approx(3.0, abs=0.01)
    assert report.consistent and "output fit" in report.table()


@pytest.fixture(scope="module")
def twomass_split(realdata_dir, tmp_path_factory):
    """The two-mass bench (current -> motor angle, 2 integrators): model identified on periods
    2-11, validation data periods 12-20 (tests/test_realdata.py imports it the same way)."""
    from antid.identification.pipeline import identify
    from fieldlogs import import_legacy, read_signals
    P, fs = 2500, 2500.0
    dest = tmp_path_factory.mktemp("twomass_val") / "tm.mcap"
    import_legacy(realdata_dir / "twomass-motorbench" / "MultisineTypeA.mat", dest, rate_hz=fs,
                  input="iq_adx", output="theta_mx")
    rec = read_signals(dest, ["/iq_adx", "/theta_mx"])
    u, y = rec.signals["/iq_adx"], rec.signals["/theta_mx"]
    est = dataclasses.replace(rec, signals={k: v[P:11 * P] for k, v in rec.signals.items()},
                              segments=[(0, 10 * P)])
    doc = identify([est], "/iq_adx", "/theta_mx", holdout=None).model
    return doc, [(u[P:11 * P], y[P:11 * P])], [(u[11 * P:], y[11 * P:])], fs


def test_twomass_double_integrator_held_out_validation(twomass_split):
    from antid.lti import simulate_discrete
    from antid.validation.kalman import estimate_initial_state
    doc, train, val, fs = twomass_split
    assert doc.provenance["integrators"] == 2
    # the model is fitted where the multisine excites (11-250 Hz), not where the current holds
    # only its own loop's content (250-400 Hz, lines 18-27 dB down): judged on the log's own
    # excited band, in the bands its modes call for, it holds, and no mode is left unjudged
    # (fitted to 397 Hz it had a 265 Hz mode there, 6-8 dB off the loop-biased FRF: NOT consistent)
    report = validate_arrays(doc, train, val, fs, split="periods 12-20")
    assert report.integrators == 2 and report.verdict == CONSISTENT, report.table()
    assert 245 < report.bands[-1].f_hi < 260 and not report.unjudged_modes, report.table()
    assert max(m.frequency_hz for m in doc.modes) < 250
    # in the excited band (11-250 Hz) the model follows the held-out motor angle
    assert report.band_fit_percent > 70, report.table()
    # x0 alone leaves the t² drift of the current offset: offsets make the fit far better
    u, y = val[0]
    ss = doc.discrete
    x0 = estimate_initial_state(ss.A, ss.B, ss.C, ss.D, u, y, max_samples=len(u))
    x0_only = nrmse_fit([y], [simulate_discrete(ss.A, ss.B, ss.C, ss.D, u[:, None], x0)[:, 0]])
    assert report.fit_percent > x0_only + 1000
    assert report.offsets["input"][0] == pytest.approx(-np.mean(u), rel=0.2)   # the current's offset
    assert "Δ^2 y" in report.table()


def _pair_moved(doc, f_hz: float, factor: float = 1.05):
    """``doc`` with the pole pair of its mode at ``f_hz`` moved in frequency by ``factor``, ζ and the
    residues kept: s → factor·s in the pair's own 2 × 2 block of the modal A (z = e^{sΔt})."""
    A, dt = doc.discrete.A.copy(), doc.sample_time_s
    for i in range(len(A) - 1):
        rows, cols = np.abs(A[i:i + 2]).sum(), np.abs(A[:, i:i + 2]).sum()
        z, T = np.linalg.eig(A[i:i + 2, i:i + 2])
        alone = rows + cols == 2 * np.abs(A[i:i + 2, i:i + 2]).sum()
        s = np.log(z.astype(complex)) / dt
        if alone and z[0].imag != 0 and abs(abs(s[0]) / (2 * np.pi) / f_hz - 1) < 1e-3:
            A[i:i + 2, i:i + 2] = (T @ np.diag(np.exp(factor * s * dt)) @ np.linalg.inv(T)).real
            modes = [dataclasses.replace(m, frequency_hz=factor * m.frequency_hz) if m.frequency_hz == f_hz else m
                     for m in doc.modes]
            return dataclasses.replace(doc, discrete=dataclasses.replace(doc.discrete, A=A), modes=modes,
                                       continuous=None)
    raise AssertionError(f"no 2 x 2 block of its own holds the mode at {f_hz} Hz")


def test_twomass_verdicts_true_moved_other_and_unexcited(twomass_split):
    # the four answers on real data (#19): the bench's identified model on its held-out periods
    # consistent (0); its resonance moved 5 % not (1), and so another system's model (1); the
    # same bench log band-passed to 11-30 Hz (u and y alike: the same input-output relation, but
    # no evidence about any mode) inconclusive (4)
    from scipy import signal
    doc, train, val, fs = twomass_split
    light = min((m for m in doc.modes if m.kind == "flexible"), key=lambda m: m.damping)
    assert 75 < light.frequency_hz < 77                       # the published 75-77 Hz resonance
    models = {"true": doc, "moved": _pair_moved(doc, light.frequency_hz),
              "other": analytical_document(load_antenna("dsn34"), 1 / fs)}
    got = {k: validate_arrays(m, train, val, fs, split="periods 12-20") for k, m in models.items()}
    assert got["true"].verdict == CONSISTENT, got["true"].table()
    assert got["moved"].verdict == NOT_CONSISTENT, got["moved"].table()
    failed = [b for b in got["moved"].bands if b.judged and not b.passed]
    assert any(b.f_lo <= light.frequency_hz * 1.05 and b.f_hi >= light.frequency_hz for b in failed)
    assert got["other"].verdict == NOT_CONSISTENT, got["other"].table()
    sos = signal.butter(4, [11.0, 30.0], "bandpass", fs=fs, output="sos")
    narrow = [[(signal.sosfiltfilt(sos, u), signal.sosfiltfilt(sos, y)) for u, y in recs] for recs in (train, val)]
    unexcited = validate_arrays(doc, *narrow, fs, split="periods 12-20, 11-30 Hz")
    assert unexcited.verdict == INCONCLUSIVE and unexcited.excited[1] < 40, unexcited.table()
    assert light.frequency_hz in unexcited.unjudged_modes and "no evidence" in unexcited.table()


@pytest.mark.parametrize("rate", [20.0, 200.0, 2000.0])
def test_verdicts_at_any_rate(rate):
    # the same four answers at 20 Hz, 200 Hz and 2 kHz, the bands chosen from the log: the true
    # model consistent (0), one mode moved 5 % or another antenna's model not (1), and a log
    # excited only below the modes inconclusive (4): it holds no evidence about them
    cfg = load_antenna("dsn34")
    duration = 240.0      # at every rate: what resolves the modes is the record's length, not its samples
    test = simulate_test(cfg, rate_hz=rate, excitation="white_noise", duration_s=duration, amplitude=0.05,
                         band=(0.05, min(20.0, 0.4 * rate)), wind=2000, seed=5)
    low = simulate_test(cfg, rate_hz=rate, excitation="white_noise", duration_s=duration, amplitude=0.05,
                        band=(0.05, 0.3), wind=2000, seed=6)
    dt = 1 / rate
    models = {"true": analytical_document(cfg, dt), "moved": analytical_document(_moved(cfg), dt),
              "other": analytical_document(load_antenna("dsn70"), dt)}
    train, val, desc = _split(test)
    got = {k: validate_arrays(m, train, val, rate, split=desc) for k, m in models.items()}
    assert got["true"].verdict == CONSISTENT, got["true"].table()
    assert got["moved"].verdict == NOT_CONSISTENT, got["moved"].table()
    assert got["other"].verdict == NOT_CONSISTENT, got["other"].table()
    train, val, desc = _split(low)
    unexcited = validate_arrays(models["true"], train, val, rate, split=desc)
    assert unexcited.verdict == INCONCLUSIVE, unexcited.table()
    assert unexcited.unjudged_modes and "no evidence" in unexcited.table()


def test_cli_validate_bands_option_is_checked(tmp_path, capsys):
    cfg = load_antenna("dsn34")
    log = tmp_path / "t.mcap"
    write_test(simulate_test(cfg, duration_s=120, seed=2), log)
    model = tmp_path / "dsn34.json"
    analytical_document(cfg).save(model)
    with pytest.raises(SystemExit) as exc:
        main(["validate", str(log), str(model), "--bands", "0.05-0.3,x"])
    assert exc.value.code == 2 and "not a band" in capsys.readouterr().err
    assert main(["validate", str(log), str(model), "--bands", "1-3,3-6"]) == 0
    assert re.search(r"frf error per band.*\n  1-3 Hz .*\n  3-6 Hz ", capsys.readouterr().out, re.I | re.S)


def test_cli_validate_exit_4_when_the_log_cannot_judge(tmp_path, capsys):
    cfg = load_antenna("dsn34")
    log = tmp_path / "low.mcap"
    write_test(simulate_test(cfg, duration_s=120, band=(0.05, 0.3), seed=2), log)
    model = tmp_path / "dsn34.json"
    analytical_document(cfg).save(model)
    assert main(["validate", str(log), str(model)]) == 4
    assert "verdict: INCONCLUSIVE" in capsys.readouterr().out


def test_a_record_too_short_for_the_misfit_test_is_inconclusive(realdata_dir):
    # the DaISy robot arm: 512 held-out samples give the residual 2 windows of 256, where the
    # coherence test cannot tell a misfit from noise (Beta(1, 1)): the verdict says it cannot
    # judge (exit 4) rather than passing a model 5 % off or failing a 96 %-fit one
    from antid.identification.pipeline import identify
    from fieldlogs import Recording
    a = np.loadtxt(realdata_dir / "daisy-robot-arm" / "robot_arm.dat")
    u, y = a[:, 0], a[:, 1]
    rec = Recording("arm", 100.0, 0, {"u": u[:512], "y": y[:512]}, [(0, 512)], {}, [])
    doc = identify([rec], "u", "y", holdout=None).model
    report = validate_arrays(doc, [(u[:512], y[:512])], [(u[512:], y[512:])], 100.0, split="second half")
    assert report.fit_percent > 90
    assert report.verdict == INCONCLUSIVE and not report.checks
    assert "too short" in report.table()
