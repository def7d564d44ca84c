"""Identification on real measured data nobody on the project wrote (shared/realdata).

Each test imports the legacy file into the field-log format (``fieldlogs.import_legacy``,
what ``antid import`` runs) and reads it back with ``fieldlogs.read_signals``, so the
whole chain legacy file -> MCAP -> aligned arrays -> antid is exercised; the numbers are
checked against the published ones (shared/realdata/README.md).
"""
from __future__ import annotations

import dataclasses

import numpy as np
import pytest
import scipy.signal

from antid.identification import subspace
from antid.identification.frf import estimate_frf
from antid.identification.inverse_dynamics import fit_inverse_dynamics
from antid.identification.pipeline import identify
from antid.identification.twomass import fit_two_mass
from antid.validation.verdict import count_integrators
from fieldlogs import import_legacy, read_signals


def _imported(src, tmp_path, rate_hz: float, input: str, output: str, columns=None):
    """Legacy file -> field log -> Recording; returns (recording, input array, output array)."""
    dest = tmp_path / (src.stem + ".mcap")
    import_legacy(src, dest, rate_hz=rate_hz, input=input, output=output, columns=columns)
    rec = read_signals(dest, [f"/{input}", f"/{output}"])
    assert rec.rate_hz == pytest.approx(rate_hz)
    assert rec.segments == [(0, len(rec.signals[f"/{input}"]))]  # a clean legacy record: no gaps
    return rec, rec.signals[f"/{input}"], rec.signals[f"/{output}"]


# --- two-mass motor bench (HoriFujimotoLab FdiTools, MultisineTypeA.mat) -------------------

TWOMASS_FS = 2500.0
TWOMASS_PERIOD = 2500  # samples: 1 Hz grid, excited lines 11-250 Hz


@pytest.fixture(scope="module")
def twomass(realdata_dir, tmp_path_factory):
    src = realdata_dir / "twomass-motorbench" / "MultisineTypeA.mat"
    return _imported(src, tmp_path_factory.mktemp("twomass"), TWOMASS_FS, "iq_adx", "theta_mx")


@pytest.fixture(scope="module")
def twomass_frf(twomass):
    _, u, y = twomass
    frf = estimate_frf(u, y, TWOMASS_FS, period=TWOMASS_PERIOD)  # first period dropped
    keep = (frf.f >= 11) & (frf.f <= 250)
    return frf.f[keep], frf.H[keep], frf.H_std[keep]


def _extremum(f: np.ndarray, v: np.ndarray, i: int) -> float:
    """Vertex of the parabola through the three lines around index i (sub-line location)."""
    a, b, _ = np.polyfit(f[i - 1:i + 2], v[i - 1:i + 2], 2)
    return float(-b / (2 * a))


def test_twomass_resonance_antiresonance_inertias_stiffness(twomass_frf):
    f, H, _ = twomass_frf
    assert f.size == 240 and np.all(np.diff(f) == 1.0)
    # the real bench's model error dominates its noise (19 averaged periods), so the
    # lines are weighed alike in log-magnitude and phase (antid.identification.twomass.fit_two_mass)
    fit = fit_two_mass(f, H)
    p = fit.params
    assert 75.0 <= p["f_res"].value <= 77.0
    assert 53.0 <= p["f_antires"].value <= 55.0
    for name in ("J_M", "J_L", "k", "c", "f_res", "f_antires", "J_L/J_M"):
        assert p[name].identifiable, name
        assert p[name].ci95[0] < p[name].value < p[name].ci95[1]
    # independent of the fit: peak and dip of the measured |H| w^2 (double integrator
    # flattened), located between the 1 Hz lines
    lm = np.log(np.abs(H) * (2 * np.pi * f) ** 2)
    f_ar = _extremum(f, lm, int(np.argmin(lm)))
    f_r = _extremum(f, -lm, int(np.argmax(lm)))
    assert p["f_antires"].value == pytest.approx(f_ar, abs=1.0)
    assert p["f_res"].value == pytest.approx(f_r, abs=1.0)
    # two-mass relations (TM4) with the measured frequencies: J_L/J_M = (f_r/f_ar)^2 - 1 and
    # k = J_L (2 pi f_ar)^2; 7 %: the 1 Hz grid locates a 1.7 Hz-wide dip to ~0.5 Hz
    assert p["J_L/J_M"].value == pytest.approx((f_r / f_ar) ** 2 - 1, rel=0.07)
    assert p["k"].value == pytest.approx(p["J_L"].value * (2 * np.pi * f_ar) ** 2, rel=0.07)
    # the fitted model follows the measurement: rms log-magnitude error below 1 dB
    err_db = 20 * np.log10(np.abs(fit.response(f) / H))
    assert np.sqrt(np.mean(err_db**2)) < 1.0


def test_twomass_noise_weighted_fit_agrees(twomass_frf):
    # weights from the period-to-period scatter: same physics within a few percent
    f, H, H_std = twomass_frf
    a, b = fit_two_mass(f, H).params, fit_two_mass(f, H, H_std).params
    for name in ("f_res", "f_antires", "J_M", "J_L/J_M"):
        assert b[name].value == pytest.approx(a[name].value, rel=0.03), name


def test_twomass_general_identification_shows_both(twomass):
    # antid.identification.pipeline (FRF, subspace poles, ML refinement) knows nothing of two masses; its
    # model must still put the resonance and the anti-resonance where the bench has them.
    # Periods 2-6: the first period is the transient, and 5 periods keep the run short.
    rec, _, _ = twomass
    span = slice(TWOMASS_PERIOD, 6 * TWOMASS_PERIOD)
    rec = dataclasses.replace(rec, signals={k: v[span] for k, v in rec.signals.items()},
                              segments=[(0, 5 * TWOMASS_PERIOD)])
    doc = identify([rec], "/iq_adx", "/theta_mx").model
    # two poles at z = 1 (current -> angle), no third one from a real pole pinned at its rate
    # bound below the 10 Hz band (refine drops it: it left the Kalman filter's Riccati equation
    # without a solution, and the held-out validation without a filter)
    assert count_integrators(doc.discrete.A) == 2
    assert any(75.0 <= m.frequency_hz <= 77.0 for m in doc.modes), doc.modes
    f = np.arange(11.0, 251.0, 0.25)
    lm = np.log(np.abs(doc.frequency_response(f)) * (2 * np.pi * f) ** 2)
    assert 75.0 <= f[np.argmax(lm)] <= 77.0
    assert 53.0 <= f[np.argmin(lm)] <= 55.0
    # the anti-resonance as a reported zero, within 2 % of the published 53-55 Hz
    assert any(0.98 * 53.0 <= z.frequency_hz <= 1.02 * 55.0 and z.damping < 0.1 for z in doc.zeros), doc.zeros


# --- EMPS (Janot, Gautier, Brunot 2019) ------------------------------------------------------

EMPS_PUBLISHED = {"M": 95.1089, "Fv": 203.5034, "Fc": 20.3935, "offset": -3.1648}


def _emps(realdata_dir, tmp_path, name: str):
    rec, vir, qm = _imported(realdata_dir / "emps" / name, tmp_path, 1000.0, "vir", "qm")
    gtau = float(rec.metadata["mat:gtau"])  # the .mat's scalar, carried in the log's metadata
    assert gtau == pytest.approx(35.15, abs=0.01)
    return qm, gtau * vir


def test_emps_inverse_dynamic_model(realdata_dir, tmp_path):
    q, tau = _emps(realdata_dir, tmp_path, "DATA_EMPS.mat")
    fit = fit_inverse_dynamics(q, tau, 1000.0)
    for k in ("M", "Fv", "Fc"):
        assert fit.values[k] == pytest.approx(EMPS_PUBLISHED[k], rel=0.02), k
    assert fit.values["offset"] == pytest.approx(EMPS_PUBLISHED["offset"], rel=0.05)
    assert fit.relative_error == pytest.approx(0.0408, abs=0.003)
    # validation on the second experiment (force pulses added)
    qv, tauv = _emps(realdata_dir, tmp_path, "DATA_EMPS_PULSES.mat")
    assert fit.relative_error_on(qv, tauv) == pytest.approx(0.0598, abs=0.003)


@pytest.mark.filterwarnings("error::RuntimeWarning")
def test_emps_modal_model_reports_no_undamped_ringing(realdata_dir, tmp_path):
    # the EMPS's position holds a line near 19.4 Hz that a pole pair can only follow undamped:
    # the fit pins its ζ at the bound, and it was reported as a flexible mode with ζ = 1e-5 and
    # a ζ interval of [2e-67, 4e56] (and an overflow warning); such ringing is not added (the
    # data do not resolve its ζ: refine._add_modes) or, fitted, dropped (refine._polish), and the
    # model then simulates the held-out pulses run far better (it was at -74 %)
    import dataclasses as dc

    from antid.identification.refine import ZETA_MIN
    from antid.validation.verdict import validate_arrays
    rec, vir, qm = _imported(realdata_dir / "emps" / "DATA_EMPS.mat", tmp_path, 1000.0, "vir", "qm")
    doc = identify([rec], "/vir", "/qm").model
    for m in (m for m in doc.modes if m.kind == "flexible"):
        assert m.damping > 10 * ZETA_MIN and m.ci95 is not None, m
        (f_lo, f_hi), (z_lo, z_hi) = m.ci95["frequency_hz"], m.ci95["damping"]
        assert 0 < f_lo <= m.frequency_hz <= f_hi < 2 * m.frequency_hz
        assert 0 < z_lo <= m.damping <= z_hi <= 1 and z_hi / z_lo < 100, m
    _, vir_v, qm_v = _imported(realdata_dir / "emps" / "DATA_EMPS_PULSES.mat", tmp_path, 1000.0, "vir", "qm")
    report = validate_arrays(dc.replace(doc), [(vir, qm)], [(vir_v, qm_v)], 1000.0, split="DATA_EMPS_PULSES")
    assert report.fit_percent > 70, report.table()


# --- DaISy 96-009 flexible robot arm ----------------------------------------------------------

def test_daisy_robot_arm_low_order_model_validates(realdata_dir, tmp_path):
    src = realdata_dir / "daisy-robot-arm" / "robot_arm.dat"
    dt = 0.01  # not given by DaISy; a discrete model does not depend on it
    _, u, y = _imported(src, tmp_path, 1 / dt, "torque", "accel", columns=["torque", "accel"])
    assert u.size == 1024
    half = u.size // 2

    def nrmse_fit(order: int) -> float:
        # first half estimates; the model is simulated over the whole record (no state
        # taken from the validation data) and scored on the second half
        r = subspace.po_moesp([(u[:half], y[:half])], 1 / dt, f_top=0.2 / dt, order=order,
                           n_max=order, integrators=False, block_rows=8)
        _, ys, _ = scipy.signal.dlsim((r.A, r.B, r.C, r.D, r.dt), u)
        yv, ys = y[half:], ys[half:, 0]
        return 100 * (1 - np.linalg.norm(yv - ys) / np.linalg.norm(yv - yv.mean()))

    fits = {n: nrmse_fit(n) for n in (4, 6)}
    assert fits[4] > 70.0, fits
    assert fits[6] > 70.0, fits


def test_twomass_double_integrator_detected(twomass):
    # current -> motor angle: the integrator count is detected (2), one rigid-body mode, and
    # the model shows the resonance and anti-resonance of the bench (periods 2-6): a two-mass
    # drive is a double integrator and one mode, at least 4 states
    from antid.identification.pipeline import detect_integrators, fit_band, identify
    rec, u, y = twomass
    span = slice(TWOMASS_PERIOD, 6 * TWOMASS_PERIOD)
    frf = estimate_frf(u[span], y[span], TWOMASS_FS)
    assert detect_integrators(frf, fit_band(frf, TWOMASS_FS, 5.0)) == 2
    rec = dataclasses.replace(rec, signals={k: v[span] for k, v in rec.signals.items()},
                              segments=[(0, 5 * TWOMASS_PERIOD)])
    doc = identify([rec], "/iq_adx", "/theta_mx", integrators=None, holdout=None).model
    assert doc.provenance["integrators"] == 2 and doc.discrete.A.shape[0] >= 4
    assert [m.kind for m in doc.modes].count("rigid") == 1
    assert any(75.0 <= m.frequency_hz <= 77.0 for m in doc.modes), doc.modes
    f = np.arange(11.0, 251.0, 0.25)
    H = doc.frequency_response(f)
    lm = np.log(np.abs(H) * (2 * np.pi * f) ** 2)
    assert 75.0 <= f[np.argmax(lm)] <= 77.0
    assert 53.0 <= f[np.argmin(lm)] <= 55.0
    # a double integrator: -40 dB/dec and -180 deg below the anti-resonance
    assert np.degrees(np.angle(-H[f < 30])) == pytest.approx(0, abs=25)


def test_daisy_robot_arm_output_error_beats_sippy(realdata_dir):
    # po_moesp (no integrator) then output-error refinement on the first half; simulated from
    # zero state over the whole record and scored on the second half, like SIPPY's MOESP
    import sippy_unipi as sippy  # the independent implementation compared with (dev extra)

    from antid.identification.refine import output_error
    from antid.identification.subspace import po_moesp
    d = np.loadtxt(realdata_dir / "daisy-robot-arm" / "robot_arm.dat")
    u, y, half, dt = d[:, 0], d[:, 1], 512, 0.01

    def fit(A, B, C, D):
        ys = scipy.signal.dlsim((A, B, C, D, dt), u)[1][half:, 0]
        return 100 * (1 - np.linalg.norm(y[half:] - ys) / np.linalg.norm(y[half:] - y[half:].mean()))

    ref = sippy.system_identification(y[:half], u[:half], "MOESP", SS_fixed_order=6)
    r = po_moesp([(u[:half], y[:half])], 1 / dt, f_top=0.2 / dt, order=4, n_max=4, integrators=0, block_rows=10)
    ours = fit(*output_error(r.A, r.B, r.C, r.D, [(u[:half], y[:half])], r.dt))
    assert ours >= fit(ref.A, ref.B, ref.C, ref.D) > 80.0


def test_daisy_robot_arm_short_record_through_antid_identify(realdata_dir, tmp_path, capsys):
    # 512 samples (the first half) through `antid import` + `antid identify`, integrators
    # detected: a 4-6 state model scored on the second half as in the test above (zero
    # state, whole record simulated), against SIPPY's MOESP order 6 on the same half
    import json

    import sippy_unipi as sippy  # the independent implementation compared with (dev extra)

    from antid.identification.pipeline import detect_integrators, fit_band
    from antid.lti import StateSpaceMatrices
    from antid_cli import main
    d = np.loadtxt(realdata_dir / "daisy-robot-arm" / "robot_arm.dat")
    u, y, half, dt = d[:, 0], d[:, 1], 512, 0.01
    first = tmp_path / "arm-first-half.dat"
    np.savetxt(first, d[:half])
    log, out = tmp_path / "arm-first-half.mcap", tmp_path / "arm.json"
    assert main(["import", str(first), "--columns", "u,y", "--rate", "100", "--input", "u", "--output", "y",
                 "-o", str(log)]) == 0
    assert main(["identify", str(log), "-o", str(out)]) == 0
    capsys.readouterr()
    doc = json.loads(out.read_text())
    ss = StateSpaceMatrices.from_dict(doc["discrete"])
    assert doc["provenance"]["integrators"] == 0 and 4 <= ss.A.shape[0] <= 6

    def fit(A, B, C, D):
        ys = scipy.signal.dlsim((A, B, C, D, dt), u)[1][half:, 0]
        return 100 * (1 - np.linalg.norm(y[half:] - ys) / np.linalg.norm(y[half:] - y[half:].mean()))

    ref = sippy.system_identification(y[:half], u[:half], "MOESP", SS_fixed_order=6)
    assert fit(ss.A, ss.B, ss.C, ss.D) >= max(90.0, fit(ref.A, ref.B, ref.C, ref.D))
    # torque -> acceleration has no integrator: the whole record's FRF falls at -18 dB/dec at its
    # low end but its phase (-165 deg) says 0 or 2, so none is detected
    frf = estimate_frf(u, y, 1 / dt)
    assert detect_integrators(frf, fit_band(frf, 1 / dt, u.size * dt)) == 0


# --- multichannel: the two-mass bench's two angles, the DaISy CD player arm (2 x 2) ----------

@pytest.fixture(scope="module")
def twomass_both_angles(realdata_dir, tmp_path_factory):
    """current -> motor angle and load angle identified as one 1 x 2 model (periods 2-6)."""
    from antid import identify as identify_any

    src = realdata_dir / "twomass-motorbench" / "MultisineTypeA.mat"
    dest = tmp_path_factory.mktemp("twomass2") / "tm.mcap"
    import_legacy(src, dest, rate_hz=TWOMASS_FS, input="iq_adx", output="theta_mx,theta_my")
    rec = read_signals(dest, ["/iq_adx", "/theta_mx", "/theta_my"])
    span = slice(TWOMASS_PERIOD, 6 * TWOMASS_PERIOD)
    rec = dataclasses.replace(rec, signals={k: v[span] for k, v in rec.signals.items()},
                              segments=[(0, 5 * TWOMASS_PERIOD)])
    return identify_any([rec], "/iq_adx", ["/theta_mx", "/theta_my"]).model


def _frf_checks(doc, output: str) -> list[tuple[float, bool]]:
    """(band's upper edge Hz, consistent) of each FRF band check of one output's element."""
    out = []
    for name, ok in doc.validation["checks"].items():
        if name.startswith(f"frf {output} <- "):
            out.append((float(name.rsplit(" ", 2)[-2].split("-")[1]), ok))
    return out


def test_twomass_one_model_of_both_angles(twomass_both_angles):
    # one rigid body (a double integrator seen by both angles), the published resonance and
    # anti-resonance on the motor side, and both FRFs within their noise in every band
    doc = twomass_both_angles
    assert [c.integrators for c in doc.outputs] == [2, 2] and count_integrators(doc.discrete.A) == 2
    f = np.arange(11.0, 251.0, 0.25)
    lm = np.log(np.abs(doc.response_matrix(f)[:, 0, 0]) * (2 * np.pi * f) ** 2)
    assert 75.0 <= f[np.argmax(lm)] <= 77.0 and 53.0 <= f[np.argmin(lm)] <= 55.0
    assert any(z.output == 0 and 0.98 * 53.0 <= z.frequency_hz <= 1.02 * 55.0 for z in doc.zeros)
    for o in ("/theta_mx", "/theta_my"):
        bands = _frf_checks(doc, o)
        assert len(bands) >= 3 and all(ok for _, ok in bands), (o, doc.validation["checks"])


def _vaf(A, B, C, D, u, y) -> np.ndarray:
    """Variance accounted for per output, 100 (1 − var(y − ŷ)/var(y)), the initial state by least
    squares (the README's protocol)."""
    from antid.lti import simulate_discrete
    from antid.validation.kalman import free_response

    forced = simulate_discrete(A, B, C, D, u)
    obs = free_response(A, C, len(u)).reshape(-1, A.shape[0])     # C A^k: each initial state's response
    x0 = np.linalg.lstsq(obs, (y - forced).ravel(), rcond=None)[0]
    yhat = forced + (obs @ x0).reshape(y.shape)
    return 100 * (1 - np.var(y - yhat, axis=0) / np.var(y, axis=0))


def test_cd_player_arm_held_out_vaf_beats_slicot(realdata_dir):
    # ../shared/realdata/README.md: the first 70 % estimate (antid holds out its own 30 % of
    # them to choose, as a user must), the last 30 % judge; SLICOT 92.7 % mean (min 89.8 %),
    # SIPPY 88.5 %, nfoursid 86.4 %. Any nominal rate: 1 kHz.
    from antid import identify as identify_any
    from fieldlogs import Recording

    d = np.loadtxt(realdata_dir / "daisy-cdplayer" / "CD_player_arm.dat")
    u, y = d[:, :2], d[:, 2:]
    ne = int(0.7 * len(u))
    sig = {"u1": u[:ne, 0], "u2": u[:ne, 1], "y1": y[:ne, 0], "y2": y[:ne, 1]}
    doc = identify_any([Recording("cd", 1000.0, 0, sig, [(0, ne)], {}, [])], "u1,u2", "y1,y2").model
    vaf = _vaf(*doc.discrete.matrices, u[ne:], y[ne:])
    assert vaf.mean() >= 92.7 and vaf.min() >= 89.8, vaf
