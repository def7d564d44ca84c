"""Grey-box drive-parameter fit (antid.identification.drivefit) on simulated dsn34 field tests.

Truth: the project's simulator run on a configuration whose parameters were moved away
from the analytical (nominal) dsn34 values; every fit starts from the nominal values.
"""
from __future__ import annotations

import control
import numpy as np
import pytest

from antid.analytical.antennas import load_antenna
from antid.analytical.loop import rate_to_encoder
from antid.errors import IdentificationError
from antid.identification.drivefit import fit_drive, loop_response, parameter_values, with_parameters
from antid.identification.frf import estimate_frf
from antid.lti import StateSpaceMatrices
from antid.modeldoc import ModelDocument, channels
from antid.simulate import simulate_test, write_test
from fieldlogs import read_signals

RATE = 200.0


@pytest.fixture(scope="module")
def nominal():
    return load_antenna("dsn34")


def _moved(cfg, k_g: float, J_m: float, **more: float):
    return with_parameters(cfg, {"k_g": cfg.drive.k_g * k_g, "J_m": cfg.drive.J_m * J_m, **more})


def _logged_frf(truth, tmp_path, seed: int):
    """5 min white-noise test with sensor noise and wind, through the field log, Welch H1."""
    test = simulate_test(truth, duration_s=300.0, rate_hz=RATE, seed=seed)
    path = tmp_path / "test.mcap"
    write_test(test, path)
    rec = read_signals(path, ["/az/rate_cmd", "/az/encoder"])
    u, y = (rec.signals[k] for k in rec.signals)
    return estimate_frf(u, y, rec.rate_hz)


@pytest.mark.parametrize("k_g, J_m", [(1.3, 0.7), (0.7, 1.3)])
def test_recovers_k_g_and_J_m_moved_30_percent(nominal, tmp_path, k_g, J_m):
    truth = _moved(nominal, k_g, J_m)
    fit = fit_drive(_logged_frf(truth, tmp_path, seed=7), nominal)
    for name, true in (("k_g", truth.drive.k_g), ("J_m", truth.drive.J_m)):
        p = fit.params[name]
        assert p.identifiable
        assert p.value == pytest.approx(true, rel=0.05), name
        assert p.analytical == getattr(nominal.drive, name)
        assert p.ci95[0] < p.value < p.ci95[1]
    assert fit.cfg.drive.k_g == fit.params["k_g"].value
    assert fit.fit.s2 < 3  # the truth's structure: residuals at the noise level


def test_parameter_without_effect_is_flagged_and_kept_analytical(nominal, tmp_path):
    # k_f scales only the tachometer voltage (antid.analytical.drive, connection 1): rate_cmd -> encoder
    # does not depend on it, so the data cannot say anything about it
    truth = _moved(nominal, 1.3, 0.7)
    fit = fit_drive(_logged_frf(truth, tmp_path, seed=8), nominal, ("k_g", "J_m", "k_f"))
    kf = fit.params["k_f"]
    assert kf.identifiable is False
    assert kf.ci95 is None
    assert kf.value == kf.analytical == nominal.drive.k_f
    assert fit.params["k_g"].value == pytest.approx(truth.drive.k_g, rel=0.05)
    assert fit.params["J_m"].value == pytest.approx(truth.drive.J_m, rel=0.05)


def test_structural_mode_and_drive_from_a_multisine(nominal):
    # periodic excitation, period-synchronous FRF: no leakage, so damping is unbiased
    truth = _moved(nominal, 1.3, 0.7, **{"mode1.frequency_hz": 2.2, "mode1.damping": 0.02})
    test = simulate_test(truth, duration_s=300.0, rate_hz=RATE, seed=3, excitation="multisine")
    frf = estimate_frf(test.signals["rate_cmd"], test.signals["encoder"], RATE, period=test.excitation_period)
    names = ("k_g", "J_m", "mode1.frequency_hz", "mode1.damping")
    fit = fit_drive(frf, nominal, names)
    want = parameter_values(truth)
    for n in names:
        p = fit.params[n]
        assert p.identifiable, n
        assert p.value == pytest.approx(want[n], rel=0.02), n
        # interval from the Jacobian covariance: holds the truth (allow 1.5x its half-width)
        lo, hi = p.ci95
        half = (hi - lo) / 2
        assert lo - 0.5 * half <= want[n] <= hi + 0.5 * half, (n, want[n], p.ci95)
    assert fit.params["mode1.frequency_hz"].unit == "Hz"
    # ready for the model document
    doc = ModelDocument(kind="identified", inputs=channels("/az/rate_cmd"), outputs=channels("/az/encoder"),
                        sample_time_s=1 / RATE, discrete=StateSpaceMatrices(np.eye(1), [[1.0]], [[1.0]], [[0.0]]),
                        modes=[], drive=fit.params)
    assert doc.to_dict()["drive"]["k_g"]["analytical"] == nominal.drive.k_g


def test_loop_response_is_the_zero_order_hold_model(nominal):
    # independent path: python-control's c2d and its evaluation of the discrete system at z
    dt = 1 / RATE
    cfg = _moved(nominal, 2.0, 0.5)
    f = np.array([0.1, 1.0, 2.5, 7.0, 40.0])
    disc = control.c2d(rate_to_encoder(cfg), dt, method="zoh")
    want = np.array([disc(np.exp(2j * np.pi * fk * dt)) for fk in f]).ravel()
    np.testing.assert_allclose(loop_response(cfg, f, dt), want, rtol=1e-8)


def test_with_parameters_changes_only_what_is_named(nominal):
    cfg = with_parameters(nominal, {"k_g": 2e6, "mode2.damping": 0.05, "inertia": 2e4})
    before, after = parameter_values(nominal), parameter_values(cfg)
    changed = {k for k in before if before[k] != after[k]}
    assert changed == {"k_g", "mode2.damping", "inertia"}
    assert after["mode2.damping"] == 0.05 and cfg.modes[0] == nominal.modes[0]


def test_bad_requests_are_one_line_errors(nominal):
    t = np.arange(4000) / RATE
    rng = np.random.default_rng(0)
    u = rng.standard_normal(t.size)
    frf = estimate_frf(u, np.cumsum(u) / RATE, RATE)
    with pytest.raises(IdentificationError, match="cannot fit 'k_x'"):
        fit_drive(frf, nominal, ("k_g", "k_x"))
    with pytest.raises(IdentificationError, match="too few"):
        fit_drive(frf, nominal, ("k_g",), f_range=(1.0, 1.01))


def test_tachometer_and_current_pin_the_drive_better_than_the_encoder_alone(nominal):
    # one rate command, its encoder, tachometer and current FRFs fitted at once: the motor side
    # the current sees pins R_a and J_m, which the encoder alone gets 57 % and 2 % wrong here;
    # every interval at least halves
    truth = with_parameters(nominal, {"k_g": nominal.drive.k_g * 0.75, "J_m": nominal.drive.J_m * 1.2,
                                      "R_a": nominal.drive.R_a * 1.15})
    test = simulate_test(truth, duration_s=300.0, rate_hz=RATE, seed=7)
    outs = ["encoder", "tachometer", "current"]
    frfs = [estimate_frf(test.signals["rate_cmd"], test.signals[o], RATE) for o in outs]
    names = ("k_g", "J_m", "R_a")
    alone = fit_drive(frfs[0], nominal, names)
    every = fit_drive(frfs, nominal, names, outputs=outs)
    for n in names:
        true = getattr(truth.drive, n)
        a, b = alone.params[n], every.params[n]
        assert b.identifiable and b.value == pytest.approx(true, rel=0.002), n
        assert abs(b.value / true - 1) <= abs(a.value / true - 1), n
        assert (b.ci95[1] - b.ci95[0]) < 0.5 * (a.ci95[1] - a.ci95[0]), n
    assert abs(alone.params["R_a"].value / truth.drive.R_a - 1) > 0.1
    assert set(every.f_hz) >= set(frfs[0].f[(frfs[0].f >= frfs[0].band[0]) & (frfs[0].f <= frfs[0].band[1])])


def test_identify_fits_the_drive_to_every_output_of_one_rate_command(nominal, tmp_path):
    # antid.identify with a drive and one input, three outputs: a 1 x 3 model and the drive fit of
    # all three FRFs; outputs named for none of the loop's are refused, as are several inputs
    import antid
    from fieldlogs import Recording
    truth = _moved(nominal, 0.75, 1.2)
    test = simulate_test(truth, duration_s=300.0, rate_hz=RATE, seed=3)
    sig = {k: test.signals[k] for k in ("rate_cmd", "encoder", "tachometer", "current")}
    rec = Recording("dss", RATE, 0, sig, [(0, len(sig["rate_cmd"]))], {}, [])
    doc = antid.identify([rec], "rate_cmd", ["encoder", "tachometer", "current"], drive=nominal, holdout=None).model
    assert doc.drive["k_g"].value == pytest.approx(truth.drive.k_g, rel=0.005)
    assert doc.drive["J_m"].value == pytest.approx(truth.drive.J_m, rel=0.005)
    sig["wheel"] = sig["current"]
    rec = Recording("dss", RATE, 0, sig, [(0, len(sig["rate_cmd"]))], {}, [])
    with pytest.raises(IdentificationError, match="wheel names none of them"):
        antid.identify([rec], "rate_cmd", ["encoder", "wheel"], drive=nominal, holdout=None)
    with pytest.raises(IdentificationError, match="takes one input"):
        antid.identify([rec], ["rate_cmd", "current"], ["encoder", "tachometer"], drive=nominal)
