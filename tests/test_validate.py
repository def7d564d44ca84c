"""Validation metrics and verdict on simulated field tests of two antennas (antid.simulate)."""
from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest

from antid.antennas import load_antenna
from antid.cli import main
from antid.errors import AntidError
from antid.loop import analytical_document
from antid.simulate import SensorNoise, simulate_test, write_test
from antid.validate import ljung_box, nrmse_fit, split_pieces, validate_arrays

RATE = 200.0


def _dsn34():
    return load_antenna("dsn34")


def _other():
    """A different antenna: stiffer, heavier structure, modes 30 % up, more damping."""
    cfg = _dsn34()
    modes = tuple(dataclasses.replace(m, frequency_hz=1.3 * m.frequency_hz, damping=0.03) for m in cfg.modes)
    return cfg.replace(name="other", modes=modes, inertia=1.5 * cfg.inertia)


def _moved(cfg, factor=1.05):
    """``cfg`` with its first structural mode moved by ``factor``."""
    modes = list(cfg.modes)
    modes[0] = dataclasses.replace(modes[0], frequency_hz=factor * modes[0].frequency_hz)
    return cfg.replace(modes=tuple(modes))


def _split(test, mode="tail"):
    return split_pieces([(test.signals["rate_cmd"], test.signals["encoder"])], 0.7, mode)


@pytest.mark.parametrize("excitation", ["white_noise", "multisine"])
@pytest.mark.parametrize("antenna", ["dsn34", "other"])
def test_true_model_passes_moved_mode_and_other_antenna_fail(antenna, excitation):
    cfgs = {"dsn34": _dsn34(), "other": _other()}
    cfg = cfgs[antenna]
    wrong = cfgs["other" if antenna == "dsn34" else "dsn34"]
    test = simulate_test(cfg, excitation=excitation, duration_s=240, amplitude=0.05, wind=2000, seed=7)
    train, val, desc = _split(test)
    verdicts = {name: validate_arrays(analytical_document(c), train, val, RATE, split=desc)
                for name, c in (("true", cfg), ("moved", _moved(cfg)), ("wrong", wrong))}
    assert verdicts["true"].consistent, verdicts["true"].table()
    assert not verdicts["moved"].consistent, verdicts["moved"].table()
    assert not verdicts["wrong"].consistent, verdicts["wrong"].table()
    # the moved mode fails where it lives (2.1 -> 2.2 Hz for dsn34, 2.7 -> 2.9 Hz for the other)
    failed = [b for b in verdicts["moved"].bands if not b.passed]
    assert any(b.f_lo <= 1.05 * 1.3 ** (antenna == "other") * 2.1 <= b.f_hi for b in failed)


@pytest.fixture(scope="module")
def output_error_test():
    """No wind: white encoder noise of known σ is all that separates y from the true model."""
    return simulate_test(_dsn34(), excitation="white_noise", duration_s=200, amplitude=0.05, wind=0.0,
                         encoder_bits=None, noise=SensorNoise(encoder_rad=2e-4), seed=11)


def test_fit_of_true_model_is_the_noise_limited_value(output_error_test):
    train, val, desc = _split(output_error_test)
    report = validate_arrays(analytical_document(_dsn34()), train, val, RATE, split=desc)
    y = val[0][1]
    expected = 100 * (1 - 2e-4 / np.std(y))        # closed form for y = y_true + e
    assert report.fit_percent == pytest.approx(expected, abs=0.3)
    # noise model right (white measurement noise only): innovations white, NIS ~ χ²₁
    assert report.nis_mean == pytest.approx(1.0, abs=0.05)
    assert report.innovation_whiteness_p > 1e-3
    assert report.consistent


def test_nrmse_fit_closed_form_and_ljung_box_on_known_sequences():
    rng = np.random.default_rng(0)
    y = np.sin(np.linspace(0, 20, 5000))
    e = 0.1 * rng.standard_normal(5000)
    assert nrmse_fit([y + e], [y]) == pytest.approx(100 * (1 - np.linalg.norm(e) / np.linalg.norm(y + e - np.mean(y + e))))
    assert ljung_box([rng.standard_normal(5000)]) > 1e-3
    ar = np.zeros(5000)
    for k in range(1, 5000):             # AR(1), clearly coloured
        ar[k] = 0.5 * ar[k - 1] + e[k]
    assert ljung_box([ar]) < 1e-10


def test_split_tail_and_interleaved():
    u = np.arange(10000.0)
    train, val, desc = split_pieces([(u, u)], 0.7, "tail")
    assert [len(p[0]) for p in train] == [7000] and val[0][0][0] == 7000 and "last 30 %" in desc
    train, val, desc = split_pieces([(u, u)], 0.7, "interleaved")
    assert len(train) == len(val) == 10 and all(len(v[0]) == 300 for v in val)
    assert np.array_equal(np.sort(np.concatenate([p[0] for p in train + val])), u)
    with pytest.raises(AntidError, match="split"):
        split_pieces([(u, u)], 1.5, "tail")


def test_report_goes_into_a_model_document(output_error_test, validate_model_document):
    train, val, desc = _split(output_error_test, "interleaved")
    doc = analytical_document(_dsn34())
    doc.validation = validate_arrays(doc, train, val, RATE, split=desc).to_dict()
    d = json.loads(doc.to_json())
    validate_model_document(d)
    v = d["validation"]
    assert {"fit_percent", "prediction_fit_percent", "innovation_whiteness_p", "nis_mean", "frf_bands",
            "modes", "consistent"} <= set(v)
    assert "interleaved" in v["split"]


@pytest.fixture(scope="module")
def logs(tmp_path_factory):
    d = tmp_path_factory.mktemp("validate_cli")
    test = simulate_test(_dsn34(), excitation="white_noise", duration_s=200, amplitude=0.05, wind=2000, seed=5)
    write_test(test, d / "dsn34.mcap")
    analytical_document(_dsn34()).save(d / "dsn34.json")
    analytical_document(_other()).save(d / "other.json")
    return d


def test_cli_exit_codes(logs, capsys, tmp_path):
    png = tmp_path / "v.png"
    assert main(["validate", str(logs / "dsn34.mcap"), str(logs / "dsn34.json"), "--plot", str(png)]) == 0
    out = capsys.readouterr().out
    assert "verdict: CONSISTENT" in out and "FRF error per band" in out
    assert png.stat().st_size > 10_000
    assert main(["validate", str(logs / "dsn34.mcap"), str(logs / "other.json"), "--json"]) == 1
    assert json.loads(capsys.readouterr().out)["consistent"] is False
    assert main(["validate", str(logs / "dsn34.mcap"), str(logs / "dsn34.json"), "--input", "/az/nope"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("error: ") and "/az/nope" in err and len(err.strip().splitlines()) == 1
