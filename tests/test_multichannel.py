"""Multichannel identification (m inputs × p outputs) against a known coupled structure."""
from __future__ import annotations

import json
import warnings

import numpy as np
import pytest
from _coupled import FREQ, INPUTS, OUTPUTS, continuous, mac, recording

from antid import IdentificationError, identify, mode_shapes
from antid.lti import StateSpaceMatrices, c2d
from antid.validation.frfmatrix import estimate_frf_matrix
from fieldlogs import Recording


def _check_against_truth(doc, fs: float):
    truth = continuous()
    shapes = mode_shapes(*truth.matrices[:3])
    flexible = [m for m in doc.modes if m.kind == "flexible"]
    assert len(flexible) == len(FREQ), [round(m.frequency_hz, 3) for m in flexible]
    for (f, z, psi, _), m in zip(shapes, flexible):
        assert abs(m.frequency_hz / f - 1) < 0.01 and abs(m.damping / z - 1) < 0.3, (f, z, m)
        assert mac(m.shape, psi) >= 0.95, (f, m.shape, psi)
        lo, hi = m.ci95["frequency_hz"]
        assert lo < m.frequency_hz < hi
    f = np.linspace(0.2, 8.0, 400)
    H = doc.response_matrix(f)
    Ht = truth.response_matrix(f, None)
    err_db = np.abs(20 * np.log10(np.abs(H / Ht)))
    assert np.median(err_db) <= 0.05, np.median(err_db, axis=0)
    assert [o.integrators for o in doc.outputs] == [1, 1]
    return err_db


def test_frf_matrix_separates_inputs_excited_together():
    rec = recording(duration_s=300.0)
    U = np.column_stack([rec.signals[s] for s in INPUTS])
    Y = np.column_stack([rec.signals[s] for s in OUTPUTS])
    frf = estimate_frf_matrix([U], [Y], rec.rate_hz, nperseg=4096)
    k = (frf.f > 0.5) & (frf.f < 6)
    # the log's own truth: the ZOH-sampled structure (antenna-model.md 2.33-2.34)
    Ht = StateSpaceMatrices(*c2d(*continuous().matrices, 1 / rec.rate_hz)).response_matrix(frf.f[k], 1 / rec.rate_hz)
    assert np.median(np.abs(np.log(np.abs(frf.H[k] / Ht)))) < 0.03


@pytest.mark.slow   # the project's simulator's both-axes case runs by default (test_multichannel_antenna)
def test_both_axes_excited_together(validate_model_document):
    found = identify([recording()], INPUTS, OUTPUTS, holdout=None)
    doc = found.model
    _check_against_truth(doc, 200.0)
    d = doc.to_dict()
    validate_model_document(d)
    assert [c["selector"] for c in d["inputs"]] == INPUTS and d["outputs"][1]["integrators"] == 1
    assert doc.discrete.B.shape[1] == 2 and doc.discrete.C.shape[0] == 2
    json.dumps(d)


@pytest.mark.slow   # the project's simulator's merged case runs by default (test_multichannel_antenna)
def test_two_one_axis_tests_merged():
    az = recording(seed=2, excite=(0,), name="az")
    el = recording(seed=3, excite=(1,), name="el")
    with warnings.catch_warnings():
        warnings.simplefilter("error")          # an ill-conditioned covariance here once reached stderr
        found = identify([az, el], ",".join(INPUTS), ",".join(OUTPUTS))
    _check_against_truth(found.model, 200.0)
    assert "split" in found.model.provenance


def test_bad_input_one_line_errors():
    rec = recording(duration_s=60.0)
    with pytest.raises(IdentificationError, match="/az/encoder"):
        identify([rec], [INPUTS[0], OUTPUTS[0]], OUTPUTS)
    with pytest.raises(IdentificationError, match="twice"):
        identify([rec], [INPUTS[0], INPUTS[0]], OUTPUTS)
    still = recording(duration_s=60.0, excite=(0,))
    with pytest.raises(IdentificationError, match="/el/rate_cmd is not excited"):
        identify([still], INPUTS, OUTPUTS)
    other = recording(duration_s=60.0, fs=100.0)
    with pytest.raises(IdentificationError, match="different sample rates"):
        identify([rec, other], INPUTS, OUTPUTS)
    with pytest.raises(IdentificationError, match="/el/tachometer"):
        identify([rec], INPUTS, [OUTPUTS[0], "/el/tachometer"])


def test_a_log_without_the_other_axis_command_is_one_experiment(tmp_path):
    # a one-axis test that never recorded the other axis's command: that input is absent from
    # the log (design.md: allowed), the model's column for it comes from the other log
    from antid import identify_logs
    from fieldlogs import write_log

    paths = []
    for k, excite in enumerate(((0,), (1,))):
        rec = recording(duration_s=60.0, seed=5 + k, excite=excite)
        keep = [INPUTS[excite[0]], *OUTPUTS]
        period = int(round(1e9 / rec.rate_hz))
        path = tmp_path / f"axis{k}.mcap"
        write_log(path, {s: (0, period, rec.signals[s]) for s in keep}, {"sample_rate_hz": "200"})
        paths.append(path)
    doc = identify_logs(paths, INPUTS, OUTPUTS).model
    assert doc.shape == (2, 2)
    f = np.linspace(0.5, 6.0, 200)
    err = np.abs(20 * np.log10(np.abs(doc.response_matrix(f) / continuous().response_matrix(f, None))))
    assert np.median(err) < 0.1


def test_the_drive_fit_refuses_a_two_axis_design():
    from antid import load_antenna

    with pytest.raises(IdentificationError, match="one axis"):
        identify([recording(duration_s=60.0)], INPUTS[0], OUTPUTS[0], drive=load_antenna("dsn34-2axis"))


def test_one_force_28_accelerometers_short_log():
    # a beam-like structure at 1 kHz, 4 s: one force, 28 accelerometers (no integrator), six
    # modes with sine shapes over the sensors; every mode found with its shape. The short record
    # leaves the coarsest subspace rung too few samples for 29 channels: the finer rung below it
    # owns the low modes (12, 19 Hz)
    from antid.lti import c2d, simulate_discrete

    rng = np.random.default_rng(0)
    fs, N, p = 1000.0, 4000, 28
    f = np.array([12.0, 19.0, 27.0, 41.0, 55.0, 73.0])
    zeta = np.array([0.02, 0.015, 0.02, 0.01, 0.02, 0.015])
    shapes = np.array([np.sin((k + 1) * np.pi * np.linspace(0.03, 0.97, p)) for k in range(len(f))])
    n = 2 * len(f)
    A, B, C, D = np.zeros((n, n)), np.zeros((n, 1)), np.zeros((p, n)), np.zeros((p, 1))
    for k, (fk, zk) in enumerate(zip(f, zeta)):
        w = 2 * np.pi * fk
        A[2 * k:2 * k + 2, 2 * k:2 * k + 2] = [[0, 1], [-w * w, -2 * zk * w]]
        B[2 * k + 1, 0] = shapes[k, 3]                  # the force at sensor 3
        C[:, 2 * k], C[:, 2 * k + 1] = -w * w * shapes[k], -2 * zk * w * shapes[k]   # acceleration
        D[:, 0] += shapes[k] * shapes[k, 3]
    u = rng.standard_normal(N)
    y = simulate_discrete(*c2d(A, B, C, D, 1 / fs), u[:, None])
    y += 0.01 * y.std(axis=0) * rng.standard_normal(y.shape)
    names = [f"/acc{j}" for j in range(p)]
    rec = Recording("beam", fs, 0, {"/force": u, **dict(zip(names, y.T))}, [(0, N)], {}, [])
    doc = identify([rec], "/force", names, integrators=0).model
    flexible = [m for m in doc.modes if m.kind == "flexible"]
    for fk, zk, shape in zip(f, zeta, shapes):
        m = min(flexible, key=lambda m: abs(m.frequency_hz - fk))
        assert abs(m.frequency_hz / fk - 1) < 0.005 and abs(m.damping / zk - 1) < 0.1, (fk, m)
        assert mac(m.shape, shape) > 0.99
