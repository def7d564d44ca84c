"""End-to-end identification on the project's simulator (antid.simulate), against the true loop.

Accuracy target: every mode that shapes the FRF in 0.1–15 Hz (oscillatory, ζ < 0.3)
within 1 % in frequency and 30 % in damping, model FRF within 0.5 dB median of the true one,
the close pair resolved. The simulator's default wind (20 kN·m RMS against a 0.01 rad/s
excitation) leaves coherence ~0.02: antid still finds every mode (worst 0.5 % in frequency)
but a damping can miss by ~35 %, so these tests use a 150 N·m gust (coherence 0.7–0.97),
still dominant below 0.2 Hz; test_default_wind_still_finds_the_modes covers the default.
"""
import dataclasses
import json

import numpy as np
import pytest

from antid.analytical.antennas import load_antenna
from antid.analytical.loop import oscillatory_modes, rate_to_encoder
from antid.analytical.modal import discretize
from antid.errors import IdentificationError
from antid.identification.pipeline import identify, identify_logs
from antid.simulate import simulate_test, write_test
from antid_cli import main

WIND = 150.0


def _true_modes(cfg):
    """The loop's lightly damped modes (f, zeta) in 0.1-15 Hz: what identification must find."""
    modes = oscillatory_modes(rate_to_encoder(cfg).poles(), 15.0)
    return [(m.frequency_hz, m.damping) for m in modes if m.frequency_hz > 0.1 and m.damping < 0.3]


def check_accuracy(doc: dict, cfg) -> None:
    flex = [(m["frequency_hz"], m["damping"]) for m in doc["modes"] if m["kind"] == "flexible"]
    assert [m["kind"] for m in doc["modes"]].count("rigid") == 1
    for f0, z0 in _true_modes(cfg):
        f, z = min(flex, key=lambda m: abs(m[0] - f0))
        assert abs(f - f0) <= 0.01 * f0, (f0, f)
        assert abs(z - z0) <= 0.3 * z0, (f0, z0, z)
    dt = doc["sample_time_s"]
    d = doc["discrete"]
    from antid.lti import StateSpaceMatrices
    f = np.linspace(0.1, 15, 800)
    H = StateSpaceMatrices.from_dict(d).frequency_response(f, dt)
    Ht = discretize(rate_to_encoder(cfg), dt)(np.exp(2j * np.pi * f * dt))
    assert np.median(np.abs(20 * np.log10(np.abs(H / Ht)))) < 0.5
    # the continuous model is the same system
    Hc = StateSpaceMatrices.from_dict(doc["continuous"]).frequency_response(f, None)
    Htc = rate_to_encoder(cfg)(2j * np.pi * f)
    assert np.median(np.abs(20 * np.log10(np.abs(Hc / Htc)))) < 0.5


def _log(tmp_path, name="dsn34", excitation="white_noise", ros2=False, seed=3, duration=300.0):
    cfg = load_antenna(name)
    test = simulate_test(cfg, excitation=excitation, duration_s=duration, rate_hz=200.0, seed=seed, wind=WIND)
    path = tmp_path / f"{name}_{excitation}{'_ros2' if ros2 else ''}_{seed}.mcap"
    write_test(test, path, ros2=ros2)
    return cfg, path


@pytest.fixture(scope="module")
def dsn34_log(tmp_path_factory):
    return _log(tmp_path_factory.mktemp("dsn34"))


def test_cli_identify_dsn34_white_noise(dsn34_log, tmp_path, capsys, validate_model_document):
    cfg, log = dsn34_log
    out, png = tmp_path / "model.json", tmp_path / "stab.png"
    assert main(["identify", str(log), "-o", str(out), "--plot-stabilisation", str(png)]) == 0
    text = capsys.readouterr().out
    assert "flexible" in text and "fit to the measured FRF" in text
    doc = json.loads(out.read_text())
    validate_model_document(doc)
    assert doc["kind"] == "identified" and doc["inputs"][0]["selector"] == "/az/rate_cmd"
    assert doc["provenance"]["software"] == "antid 0.1.0" and len(doc["provenance"]["log_sha256"]) == 64
    check_accuracy(doc, cfg)
    # the close pair of the structure (2.88/2.99 Hz -> 2.44/2.93 Hz in the loop) is two modes
    assert all("ci95" in m for m in doc["modes"] if m["kind"] == "flexible")
    assert png.stat().st_size > 10_000
    # held-out validation: the model estimated on the first 70 % checked on the last 30 %
    v = doc["validation"]
    assert v["split"] == "last 30 % of the log" and v["consistent"] is True and v["n_validation_samples"] == 18000
    assert "estimated on the estimation part only" in v["model"] and "refitted on all the data" in v["model"]
    assert v["fit_percent"] > 90 and all(b["passed"] for b in v["frf_bands"])
    assert "held-out (last 30 % of the log) H1 FRF" in doc["provenance"]["method"]
    assert "held-out validation (last 30 % of the log" in text
    # the order selection on the estimation part, then the refit of its structure on all the data
    sel = doc["provenance"]["selection"]
    assert sel[0].startswith("start:") and sel[-1].startswith("refitted on all the data")


def test_cli_holdout_none_or_another_fraction(dsn34_log, tmp_path, capsys):
    # --holdout none: one estimate on all the data, no held-out check (validation empty); the
    # modes as accurate; --holdout 0.2: the last 20 % judged; anything else: exit 2
    cfg, log = dsn34_log
    out = tmp_path / "m.json"
    assert main(["identify", str(log), "--holdout", "none", "-o", str(out)]) == 0
    doc = json.loads(out.read_text())
    assert "validation" not in doc and "held-out" not in capsys.readouterr().out   # none: omitted
    assert doc["provenance"]["selection"][-1].startswith("refitted on all the data")
    check_accuracy(doc, cfg)
    assert main(["identify", str(log), "--holdout", "0.2", "-o", str(out)]) == 0
    v = json.loads(out.read_text())["validation"]
    assert v["split"] == "last 20 % of the log" and v["n_validation_samples"] == 12000
    capsys.readouterr()
    for bad in ("1.5", "0", "all"):
        with pytest.raises(SystemExit) as exc:
            main(["identify", str(log), "--holdout", bad, "-o", str(out)])
        assert exc.value.code == 2 and "--holdout" in capsys.readouterr().err


def test_forced_order(dsn34_log):
    cfg, log = dsn34_log
    p = rate_to_encoder(cfg).poles()
    n = int(np.sum((p.imag > 0) & (np.abs(p) / (2 * np.pi) < 15)))   # all pairs, the heavily damped one too
    doc = identify_logs([log], order=n).model.to_dict()
    assert sum(m["kind"] == "flexible" for m in doc["modes"]) == n
    check_accuracy(doc, cfg)
    doc = identify_logs([log], order=2).model.to_dict()
    assert sum(m["kind"] == "flexible" for m in doc["modes"]) == 2


def test_bad_logs_exit_2_with_one_line(tmp_path, capsys):
    from fieldlogs import write_log
    n = 4000
    rng = np.random.default_rng(0)
    meta = {"input": "/az/rate_cmd", "output": "/az/encoder", "sample_rate_hz": "200"}
    const = tmp_path / "const.mcap"
    write_log(const, {"/az/rate_cmd": (0, 5_000_000, np.zeros(n)),
                      "/az/encoder": (0, 5_000_000, np.cumsum(rng.standard_normal(n)))}, meta)
    short = tmp_path / "short.mcap"
    write_log(short, {"/az/rate_cmd": (0, 5_000_000, rng.standard_normal(300)),
                      "/az/encoder": (0, 5_000_000, rng.standard_normal(300))}, meta)
    for log, words in [(const, "constant"), (short, "too few samples"), (tmp_path / "none.mcap", "")]:
        assert main(["identify", str(log), "-o", str(tmp_path / "m.json")]) == 2
        err = capsys.readouterr().err
        assert err.startswith("error: ") and err.count("\n") == 1 and words in err
    assert not (tmp_path / "m.json").exists()


def test_unexcited_output_is_an_identification_error(tmp_path):
    from fieldlogs import write_log
    rng = np.random.default_rng(1)
    n = 20000
    log = tmp_path / "noise.mcap"    # output independent of the input: no coherent band
    write_log(log, {"/az/rate_cmd": (0, 5_000_000, rng.standard_normal(n)),
                    "/az/encoder": (0, 5_000_000, rng.standard_normal(n))},
              {"input": "/az/rate_cmd", "output": "/az/encoder"})
    with pytest.raises(IdentificationError, match="coheren"):
        identify_logs([log])


def test_holdout_split_tail_interleaved_for_chirp_or_none():
    from antid.identification.pipeline import MIN_SAMPLES, holdout_split
    u = np.arange(60000.0)
    est, val, desc = holdout_split([(u, u)], {"excitation": "white_noise"}, 0.3)
    assert len(est) == len(val) == 1 and len(est[0][0]) == 42000 and "last 30 %" in desc
    est, val, desc = holdout_split([(u, u)], {"excitation": "chirp"}, 0.3)
    assert len(est) == len(val) == 10 and "interleaved" in desc
    short = np.arange(2 * MIN_SAMPLES, dtype=float)    # interleaved estimation blocks too short to identify
    est, val, desc = holdout_split([(short, short)], {"excitation": "chirp"}, 0.3)
    assert val is None and est[0][0] is short and desc.startswith("none:")
    from antid.identification.pipeline import identify
    from fieldlogs import Recording
    rec = Recording("x", 200.0, 0, {"u": u, "y": u}, [(0, len(u))], {})
    with pytest.raises(IdentificationError, match="holdout"):
        identify([rec], "u", "y", holdout=1.5)


@pytest.mark.slow
@pytest.mark.parametrize("name", ["dsn34", "dsn70"])
@pytest.mark.parametrize("excitation", ["white_noise", "chirp", "multisine"])
@pytest.mark.parametrize("ros2", [False, True])
def test_accuracy_matrix(tmp_path, name, excitation, ros2, validate_model_document):
    cfg, log = _log(tmp_path, name, excitation, ros2, seed=7)
    doc = identify_logs([log]).model.to_dict()
    validate_model_document(doc)
    check_accuracy(doc, cfg)
    v = doc["validation"]
    assert v["consistent"] is True and ("interleaved" in v["split"]) == (excitation == "chirp")


@pytest.mark.slow
def test_two_logs_of_one_axis_merge(tmp_path):
    # a native log and a ROS 2 one: each log's own metadata names its signals (the ROS 2 log's
    # encoder is /joint_states:position[azimuth]); the model is named by the first log's
    cfg, a = _log(tmp_path, seed=1, duration=150.0)
    _, b = _log(tmp_path, seed=2, duration=150.0, ros2=True)
    doc = identify_logs([a, b]).model.to_dict()
    assert len(doc["provenance"]["segments_ns"]) == 2
    assert (doc["inputs"][0]["selector"], doc["outputs"][0]["selector"]) == ("/az/rate_cmd", "/az/encoder")
    check_accuracy(doc, cfg)


def test_the_same_log_twice_or_input_as_output_is_refused(dsn34_log, tmp_path):
    _, log = dsn34_log
    copy = tmp_path / "copy.mcap"
    copy.write_bytes(log.read_bytes())
    for logs in ([log, log], [log, copy]):
        with pytest.raises(IdentificationError, match=r"the same log as .*count its data twice"):
            identify_logs(logs)
    with pytest.raises(IdentificationError, match=r"input and output are the same signal /az/rate_cmd"):
        identify_logs([log], "/az/rate_cmd", "/az/rate_cmd")


@pytest.mark.slow
def test_default_wind_still_finds_the_modes(tmp_path):
    cfg = load_antenna("dsn34")
    test = simulate_test(cfg, excitation="white_noise", duration_s=300, rate_hz=200.0, seed=3)
    write_test(test, tmp_path / "wind.mcap")
    doc = identify_logs([tmp_path / "wind.mcap"]).model
    flex = [(m.frequency_hz, m.damping) for m in doc.modes if m.kind == "flexible"]
    for f0, z0 in _true_modes(cfg):
        f, z = min(flex, key=lambda m: abs(m[0] - f0))
        assert abs(f - f0) <= 0.01 * f0 and abs(z - z0) <= 0.5 * z0


def _interval_coverage(tmp_path, excitation, seeds):
    """(modes found within 1 %/30 %, of them with f and with ζ inside their 95 % interval) over
    ``seeds`` of a 300-s dsn34 test at the simulator's default wind."""
    cfg = load_antenna("dsn34")
    found = cover_f = cover_z = 0
    for seed in seeds:
        test = simulate_test(cfg, excitation=excitation, duration_s=300, rate_hz=200.0, seed=seed)
        write_test(test, tmp_path / f"{seed}.mcap")
        flex = [m for m in identify_logs([tmp_path / f"{seed}.mcap"]).model.modes if m.kind == "flexible"]
        for f0, z0 in _true_modes(cfg):
            m = min(flex, key=lambda m: abs(m.frequency_hz - f0))
            if abs(m.frequency_hz / f0 - 1) > 0.01 or abs(m.damping / z0 - 1) > 0.3 or m.ci95 is None:
                continue
            found += 1
            cover_f += m.ci95["frequency_hz"][0] <= f0 <= m.ci95["frequency_hz"][1]
            cover_z += m.ci95["damping"][0] <= z0 <= m.ci95["damping"][1]
    return found, cover_f, cover_z


@pytest.mark.slow
@pytest.mark.parametrize("excitation", [
    "white_noise",
    "chirp",
    pytest.param("multisine", marks=pytest.mark.xfail(strict=True, reason=(
        "open in #19: over seeds 0-19, ζ covered on 86 of 100 modes: a damping bias of 0.3-0.65 σ "
        "(noise-free refits of the same structure) where the BIC leaves out the real poles at "
        "20.6 and 31.4 Hz, just above the band, and the pair at 173 Hz"))),
])
def test_intervals_cover_the_truth_over_seeds(tmp_path, excitation):
    # the 95 % intervals of the identified modes hold the true f and ζ on 90-98 % of them (#19)
    found, cover_f, cover_z = _interval_coverage(tmp_path, excitation, range(20))
    assert found >= 95
    assert 0.9 * found <= cover_f <= 0.98 * found and 0.9 * found <= cover_z <= 0.98 * found, (found, cover_f, cover_z)


@pytest.mark.slow
def test_drive_parameters_hook(dsn34_log, validate_model_document):
    cfg, log = dsn34_log
    doc = identify_logs([log], drive=cfg).model.to_dict()
    validate_model_document(doc)
    for name in ("k_g", "J_m"):
        p = doc["drive"][name]
        assert p["ci95"][0] <= p["analytical"] <= p["ci95"][1] or abs(p["value"] / p["analytical"] - 1) < 0.05
    assert "drive_warning" not in doc["provenance"]
    # the drive model of another axis is fitted (the user may mean it) but said to be so
    doc = identify_logs([log], drive=dataclasses.replace(cfg, axis="elevation")).model
    assert doc.provenance["drive_warning"] == "the log is of the azimuth axis, the drive model (dsn34) of the " \
                                              "elevation axis"


def _loop_log(tmp_path, integrators: int, seed: int = 11):
    """A 200 Hz, 120 s white-noise test of G(s) = (1/s^k) · ω²/(s² + 2ζωs + ω²) · 1/(1 + s/ω_l),
    3.0 Hz mode, ζ = 0.03, lag 8 Hz, built with python-control (exact ZOH)."""
    import control
    from scipy import signal as ss

    from fieldlogs import write_log
    w, wl = 2 * np.pi * 3.0, 2 * np.pi * 8.0
    G = control.tf([w**2], [1, 2 * 0.03 * w, w**2]) * control.tf([wl], [1, wl]) * control.tf([1], [1, 0]) ** integrators
    fs, n = 200.0, 24000
    d = control.c2d(control.ss(G), 1 / fs)
    rng = np.random.default_rng(seed)
    u = ss.sosfilt(ss.butter(4, 20, fs=fs, output="sos"), rng.standard_normal(n))
    y = ss.dlsim((d.A, d.B, d.C, d.D, 1 / fs), u)[1][:, 0]
    y = y + 1e-3 * np.std(np.diff(y, n=max(integrators, 1))) * rng.standard_normal(n)
    path = tmp_path / f"int{integrators}.mcap"
    write_log(path, {"/x/u": (0, 5_000_000, u), "/x/y": (0, 5_000_000, y)},
              {"input": "/x/u", "output": "/x/y", "sample_rate_hz": "200"})
    return path, G


# nothing for the terminal: a double integrator's Kalman design once printed a LinAlgWarning
@pytest.mark.filterwarnings("error::scipy.linalg.LinAlgWarning")
@pytest.mark.parametrize("integrators", [0, 1, 2])
def test_integrator_count_detected_and_modes_accurate(tmp_path, integrators):
    path, G = _loop_log(tmp_path, integrators)
    doc = identify_logs([path]).model
    kinds = [m.kind for m in doc.modes]
    assert kinds.count("rigid") == (1 if integrators else 0), doc.modes
    assert doc.discrete.A.shape[0] >= integrators + 2
    flex = [m for m in doc.modes if m.kind == "flexible"]
    m = min(flex, key=lambda m: abs(m.frequency_hz - 3.0))
    assert m.frequency_hz == pytest.approx(3.0, rel=0.01) and m.damping == pytest.approx(0.03, rel=0.3)
    f = np.linspace(0.3, 15, 300)
    err = 20 * np.log10(np.abs(doc.frequency_response(f) / G(2j * np.pi * f)))
    assert np.median(np.abs(err)) < 0.5


def test_integrators_forced_and_rejected(tmp_path, capsys):
    path, _ = _loop_log(tmp_path, 1)
    with pytest.raises(IdentificationError, match="integrators"):
        identify_logs([path], integrators=3)
    out = tmp_path / "m.json"
    assert main(["identify", str(path), "--integrators", "1", "-o", str(out)]) == 0
    assert [m["kind"] for m in json.loads(out.read_text())["modes"]].count("rigid") == 1


def test_integrators_from_metadata(tmp_path):
    from antid.identification.frf import estimate_frf
    from antid.identification.pipeline import detect_integrators
    rng = np.random.default_rng(2)
    u = rng.standard_normal(4000)
    frf = estimate_frf(u, np.cumsum(u), 200.0)                 # one integrator by its FRF
    assert detect_integrators(frf, (0.5, 20.0)) == 1
    assert detect_integrators(frf, (0.5, 20.0), {"integrators": "2"}) == 2   # the log's word wins
    with pytest.raises(IdentificationError, match="integrators"):
        detect_integrators(frf, (0.5, 20.0), {"integrators": "x"})


@pytest.mark.parametrize("mode_hz,seed", [(1.75, 101), (3.75, 109), (4.25, 111)])
def test_no_spurious_mode_at_the_top_of_the_band(tmp_path, mode_hz, seed):
    # service-test loops (one 3 % mode, white noise to 20 Hz, 60 s) on which identification
    # used to add a ζ ≈ 0.002 "mode" at 19.0–19.6 Hz: the Welch noise floor S_yy/n_avg made the
    # weighting signal-proportional, so the low-output lines at the band top dominated
    from _service_server import DAMPING, make_log

    doc = identify_logs([make_log(tmp_path / "l.mcap", mode_hz=mode_hz, seed=seed)]).model
    flex = [(m.frequency_hz, m.damping) for m in doc.modes if m.kind == "flexible"]
    assert len(flex) == 1, flex
    assert abs(flex[0][0] - mode_hz) <= 0.01 * mode_hz and abs(flex[0][1] - DAMPING) <= 0.3 * DAMPING


@pytest.mark.parametrize("excitation", ["white_noise", "chirp"])
def test_a_heavily_damped_mode_seen_only_by_a_finer_rung_is_a_candidate(excitation):
    # dsn70's velocity-loop pair (3.35 Hz, ζ 0.46) lies in the coarsest rung's band, which does
    # not resolve it; the next rung's diagram does: it must be a starting pole (else the ML fit
    # starts a mode short and crawls), once, and no lightly damped mode gets a duplicate. With
    # the whole chirp record the coarsest rung (f_top 3.2 Hz, fs_d/4 4.2 Hz) has it in its stable
    # set between f_top and fs_d/4 only, where its model at the automatic order has no pole
    from antid.identification.pipeline import HEAVY_SEPARATION, pole_candidates, pole_distance
    cfg = load_antenna("dsn70")
    test = simulate_test(cfg, excitation=excitation, duration_s=300, rate_hz=200.0, seed=5, wind=WIND)
    truth = [(m.frequency_hz, m.damping) for m in oscillatory_modes(rate_to_encoder(cfg).poles(), 15.0)]
    cands, _ = pole_candidates([(test.signals["rate_cmd"], test.signals["encoder"])], 200.0, 20.0, None, "t")
    assert len(cands) == len(truth) == 6
    for t in truth:
        assert sum(pole_distance(t, c) < HEAVY_SEPARATION for c in cands) == 1, (t, cands)


def test_too_short_record_says_how_many_samples_the_order_needs():
    from antid.identification.pipeline import MIN_SAMPLES, identify, min_samples
    from antid.identification.subspace import SAMPLES_PER_BLOCK_ROW
    from fieldlogs import Recording
    # 40 samples per block row, block rows > states: 7 states by default, 2 per mode + 2 real poles
    assert MIN_SAMPLES == min_samples() == SAMPLES_PER_BLOCK_ROW * 8
    assert min_samples(5) == SAMPLES_PER_BLOCK_ROW * 13
    u = np.random.default_rng(4).standard_normal(400)
    rec = Recording("short.mcap", 100.0, 0, {"u": u, "y": np.cumsum(u)}, [(0, 400)], {})
    with pytest.raises(IdentificationError, match=r"short\.mcap: too few samples: .* has the 520 samples a "
                                                  r"model of 12 states needs; the longest has 400"):
        identify([rec], "u", "y", order=5)


@pytest.mark.slow
def test_no_pole_at_the_output_error_stability_bound(tmp_path):
    # a 50 Hz, 120 s test (4 200 estimation samples: output-error candidates join): the
    # all-data output-error refit put a 0.08 Hz pair at ζ = 0 (|z| at refine.output_error's
    # bound), which models the wind's drift, not the axis, and it was delivered (the guard,
    # ``drifts``, is tested below; since the subspace step's ridge this log's refit no longer
    # reaches the bound). Slow: three output-error fits of a 21-state model, each residual a
    # simulation (~50 s)
    from antid.identification.pipeline import OE_POLE_BOUND
    from antid.validation.verdict import count_integrators
    cfg = load_antenna("dsn34")
    path = tmp_path / "r50.mcap"
    write_test(simulate_test(cfg, excitation="white_noise", duration_s=120, rate_hz=50.0, seed=5), path)
    doc = identify_logs([path]).model
    assert "output-error" in doc.provenance["method"]
    lam = np.abs(np.linalg.eigvals(doc.discrete.A))
    assert count_integrators(doc.discrete.A) == 1 and np.sum(lam > OE_POLE_BOUND) == 1


def test_an_output_error_pole_at_its_stability_bound_beyond_the_integrators_is_drift():
    from antid.identification.pipeline import OE_POLE_BOUND, drifts
    dt = 0.02
    # an integrator and a 0.08 Hz pair, refine.output_error's bound |z| = 1 − 1e-7 or well inside it
    for r, expected in ((1 - 1e-7, True), (0.99, False)):
        th = 2 * np.pi * 0.08 * dt
        A = np.zeros((3, 3))
        A[0, 0] = 1.0
        A[1:, 1:] = r * np.array([[np.cos(th), np.sin(th)], [-np.sin(th), np.cos(th)]])
        assert np.sum(np.abs(np.linalg.eigvals(A)) > OE_POLE_BOUND) == (3 if expected else 1)
        assert drifts(A, 1) == expected
        assert not drifts(A, 3)          # all three poles counted as integrators


def test_logs_in_other_units_are_not_merged(tmp_path):
    from fieldlogs import write_log
    u = np.random.default_rng(2).standard_normal(4000)
    paths = []
    for name, unit in (("a", "rad"), ("b", "deg")):
        paths.append(tmp_path / f"{name}.mcap")
        write_log(paths[-1], {"/u": (0, 5_000_000, u), "/y": (0, 5_000_000, np.cumsum(u) * 1e-3)},
                  {"input": "/u", "output": "/y", "unit:/u": "rad/s", "unit:/y": unit})
    with pytest.raises(IdentificationError, match=r"b\.mcap: its output is in deg, .*a\.mcap's in rad: convert"):
        identify_logs(paths)


def test_a_chirp_finds_the_modes_owned_by_the_capped_rungs(tmp_path):
    # dsn34 with two more structural modes, 9 and 12.5 Hz, in the bands of the two finer subspace
    # rungs, whose records are capped: fed a chirp's first samples (the bottom of its sweep) they
    # never saw those bands, and the fit found 3 of the 7 modes; fed the stretch that sweeps
    # their band (subspace.excited_samples) every mode is a starting pole and all 7 are found
    from antid.analytical.antennas import DATA
    extra = "".join(f"[[structure.modes]]\nfrequency_hz = {f}\ndamping = {z}\nmodal_mass = 1.0e4\n"
                    f"pinion = 0.3\nencoder = {e}\n\n" for f, z, e in ((9.0, 0.02, 0.3), (12.5, 0.015, 0.25)))
    path = tmp_path / "high.toml"
    path.write_text((DATA / "dsn34.toml").read_text().replace("[drive]", extra + "[drive]", 1))
    cfg = load_antenna(str(path))
    assert len(_true_modes(cfg)) == 7
    test = simulate_test(cfg, excitation="chirp", duration_s=300, rate_hz=200.0, seed=5, wind=WIND)
    write_test(test, tmp_path / "high.mcap")
    check_accuracy(identify_logs([tmp_path / "high.mcap"]).model.to_dict(), cfg)


def _many_mode_fit(seed):
    from _identsys import MANY_DAMPING, MANY_MODES_HZ, many_mode_structure, match_modes

    from fieldlogs import Recording

    u, y = many_mode_structure(seed)
    doc = identify([Recording("gvt", 200.0, 0, {"u": u, "y": y}, [(0, len(u))], {}, [])], "u", "y").model
    flex = [m for m in doc.modes if m.kind == "flexible" and m.damping < 0.3]
    pairs = match_modes(MANY_MODES_HZ, [m.frequency_hz for m in flex])
    rows = [(MANY_MODES_HZ[i], MANY_DAMPING[i], flex[j]) for i, j in pairs]
    return doc, flex, rows


def test_a_many_mode_structure_without_integrator_automatically():
    # force -> acceleration of a 10-mode structure (2-12.5 Hz, two pairs 1 % apart): no
    # integrator is invented from the noise below the first mode, every mode is found within
    # 1 % / 30 % and nothing else, every interval finite and the damping in [0, 1]
    doc, flex, rows = _many_mode_fit(0)
    assert doc.provenance["integrators"] == 0 and not [m for m in doc.modes if m.kind == "rigid"]
    assert len(rows) == len(flex) == 10
    for f, z, m in rows:
        assert abs(m.frequency_hz / f - 1) < 0.01 and abs(m.damping / z - 1) < 0.3, (f, z, m)
        assert all(np.isfinite(v) for v in m.ci95["frequency_hz"] + m.ci95["damping"])
        assert 0 <= m.ci95["damping"][0] <= m.damping <= m.ci95["damping"][1] <= 1


def test_a_pole_the_thinned_lines_resolve_and_all_lines_do_not_is_removed():
    # seed 8 of the many-mode structure: the selection, on the thinned lines, adds a third pole
    # by the 12.4/12.52 Hz pair; refitted on all the lines neither it nor its neighbour is
    # resolved, and the BIC of all the lines removes it: the ten modes, each resolved
    doc, flex, rows = _many_mode_fit(8)
    assert any("not resolved by all the lines" in h for h in doc.provenance["selection"])
    assert len(rows) == len(flex) == 10 and all(m.resolved for m in flex)
    for f, z, m in rows:
        assert abs(m.frequency_hz / f - 1) < 0.01 and abs(m.damping / z - 1) < 0.3, (f, z, m)


@pytest.mark.slow
def test_a_forced_order_above_the_structure_s_reports_the_surplus_unresolved():
    # the F-16 case of #19: asked for 16 or 24 modes on a 10-mode structure, the fit puts the
    # surplus on noise (ζ at its bound, fillers near the band's top at 80 Hz, narrow pairs
    # between the modes); those are reported resolved: false and printed "unresolved", and the
    # ten modes of the structure are the resolved ones, each within 1 % / 30 %
    from _identsys import MANY_DAMPING, MANY_MODES_HZ, many_mode_structure, match_modes

    from antid_cli.identify import format_summary
    from fieldlogs import Recording
    u, y = many_mode_structure(0)
    rec = Recording("gvt", 200.0, 0, {"u": u, "y": y}, [(0, len(u))], {}, [])
    for order in (16, 24):
        doc = identify([rec], "u", "y", order=order).model
        flex = [m for m in doc.modes if m.kind == "flexible"]
        resolved = [m for m in flex if m.resolved]
        assert len(flex) == order and len(resolved) == len(MANY_MODES_HZ), [(m.frequency_hz, m.resolved) for m in flex]
        pairs = match_modes(MANY_MODES_HZ, [m.frequency_hz for m in resolved])
        assert len(pairs) == len(MANY_MODES_HZ)
        for i, j in pairs:
            assert abs(resolved[j].frequency_hz / MANY_MODES_HZ[i] - 1) < 0.01
            assert abs(resolved[j].damping / MANY_DAMPING[i] - 1) < 0.3
        table = format_summary(doc, None)
        assert sum(line.lstrip().startswith("unresolved ") for line in table.splitlines()) == order - 10
        assert "unresolved: pole pairs the data do not pin" in table


@pytest.mark.slow
def test_a_many_mode_structure_over_seeds_none_spurious_intervals_cover():
    # over 20 seeds every mode is found within 1 % / 30 % and reported resolved, no other pole
    # pair with ζ < 0.3 is reported (not even as unresolved), and the intervals cover the truth
    found = spurious = cover_f = cover_z = 0
    for seed in range(20):
        _, flex, rows = _many_mode_fit(seed)
        spurious += len(flex) - len(rows)
        for f, z, m in rows:
            found += bool(m.resolved) and abs(m.frequency_hz / f - 1) < 0.01 and abs(m.damping / z - 1) < 0.3
            cover_f += m.ci95["frequency_hz"][0] <= f <= m.ci95["frequency_hz"][1]
            cover_z += m.ci95["damping"][0] <= z <= m.ci95["damping"][1]
    assert found == 200 and spurious == 0, (found, spurious)
    assert cover_f >= 0.9 * found and cover_z >= 0.9 * found, (cover_f, cover_z)


def test_a_response_without_dynamics_in_the_band_is_a_one_line_error(tmp_path, capsys):
    # y a delayed FIR of u (poles at z = 0): the fit keeps no mode, real pole or integrator,
    # for one channel and for 2 x 2 alike: a clear error, exit 2, never a traceback from a
    # model of no states further down
    import antid
    from antid_cli import main
    from fieldlogs import Recording, write_log
    rng = np.random.default_rng(0)
    u = rng.standard_normal((6000, 2))
    y = np.column_stack([np.convolve(u[:, 0], [0.0, 0.5, 0.3])[:6000] + 0.2 * u[:, 1],
                         np.convolve(u[:, 1], [0.0, 0.4, -0.2])[:6000]]) + 1e-3 * rng.standard_normal((6000, 2))
    sig = {"u0": u[:, 0], "u1": u[:, 1], "y0": y[:, 0], "y1": y[:, 1]}
    rec = Recording("fir", 100.0, 0, sig, [(0, 6000)], {}, [])
    for i, o in [("u0", "y0"), (["u0", "u1"], ["y0", "y1"])]:
        with pytest.raises(IdentificationError, match="^no mode, real pole or integrator found in .* Hz: "):
            antid.identify([rec], i, o)
    write_log(tmp_path / "fir.mcap", {f"/{k}": (0, 10_000_000, v) for k, v in sig.items()})
    assert main(["identify", str(tmp_path / "fir.mcap"), "--input", "/u0", "--output", "/y0",
                 "-o", str(tmp_path / "m.json")]) == 2
    err = capsys.readouterr().err
    assert err.startswith("error: ") and "static gain or a delay" in err and len(err.strip().splitlines()) == 1
    assert not (tmp_path / "m.json").exists()
