"""The antid.model/1 document: round trip, schema, frequency response against python-control."""
import json

import control
import numpy as np
import pytest

from antid.errors import AntidError
from antid.lti import StateSpaceMatrices
from antid.modeldoc import Mode, ModelDocument, Param, channels


def _doc() -> ModelDocument:
    A = np.array([[1.0, 0.01], [-0.2, 0.97]])
    return ModelDocument(
        kind="identified", inputs=channels("/az/rate_cmd"), outputs=channels("/az/encoder"),
        sample_time_s=0.005, discrete=StateSpaceMatrices(A, [[0.0], [0.01]], [[1.0, 0.0]], [[0.0]]),
        modes=[Mode(2.1, 0.02, hankel_singular_value=0.4, ci95={"frequency_hz": [2.0, 2.2], "damping": [0.01, 0.03]})],
        drive={"k_g": Param(1.6e6, [1.5e6, 1.7e6], 1.7e6, True, "N m/rad")},
        validation={"fit_percent": np.float64(93.0), "bad": float("nan")}, antenna="DSS-26", axis="azimuth")


def test_round_trip_and_schema(validate_model_document, tmp_path):
    doc = _doc()
    d = doc.to_dict()
    validate_model_document(d)
    path = tmp_path / "m.json"
    doc.save(path)
    back = ModelDocument.load(path)
    assert back.to_dict() == json.loads(path.read_text())
    assert back.validation["bad"] is None  # NaN is not JSON
    np.testing.assert_array_equal(back.discrete.A, doc.discrete.A)


def test_frequency_response_matches_scipy():
    doc = _doc()
    f = np.linspace(0.1, 50, 200)
    sys = control.ss(doc.discrete.A, doc.discrete.B, doc.discrete.C, doc.discrete.D, doc.sample_time_s)
    h = sys(np.exp(2j * np.pi * f * doc.sample_time_s))
    np.testing.assert_allclose(doc.frequency_response(f), np.ravel(h), rtol=1e-10)


@pytest.mark.parametrize("which", ["dsn34 loop", "double integrator"])
def test_frequency_response_both_paths_match_python_control(which):
    # the partial fractions (the 17-state loop, well-conditioned eigenvectors) and the
    # per-frequency solve (a Jordan block: z = 1 twice) against python-control
    from antid.analytical.antennas import load_antenna
    from antid.analytical.loop import rate_to_encoder
    from antid.analytical.modal import discretize
    from antid.lti import EIG_MAX_COND, StateSpaceMatrices
    dt = 0.005
    if which == "dsn34 loop":
        d = discretize(rate_to_encoder(load_antenna("dsn34")), dt)
        A, B, C, D = d.A, d.B, d.C, d.D
    else:
        A = np.array([[1.0, 0.0, 0.0], [1.0, 1.0, 0.0], [0.0, 0.0, 0.9]])
        B, C, D = np.array([[1.0], [0.0], [1.0]]), np.array([[0.0, dt ** 2, 0.3]]), np.zeros((1, 1))
    assert (np.linalg.cond(np.linalg.eig(A)[1]) <= EIG_MAX_COND) == (which == "dsn34 loop")
    f = np.geomspace(0.01, 99, 300)
    h = control.ss(A, B, C, D, dt)(np.exp(2j * np.pi * f * dt))
    np.testing.assert_allclose(StateSpaceMatrices(A, B, C, D).frequency_response(f, dt), np.ravel(h), rtol=1e-9)


@pytest.mark.parametrize("text", ["{}", "[1]", '{"schema": "antid.model/1", "kind": "identified"}', "nope"])
def test_bad_documents_raise_one_line_errors(tmp_path, text):
    path = tmp_path / "bad.json"
    path.write_text(text)
    with pytest.raises(AntidError) as err:
        ModelDocument.load(path)
    assert "\n" not in str(err.value) and str(path) in str(err.value)


def _analytical(dt: float = 0.005) -> dict:
    from antid.analytical.antennas import load_antenna
    from antid.analytical.loop import analytical_document
    return analytical_document(load_antenna("dsn34"), dt).to_dict()


@pytest.mark.parametrize("break_it, message", [
    (lambda d: d.update(sample_time_s=0.0), "sample_time_s must be positive"),
    (lambda d: d["discrete"]["A"][0].__setitem__(0, float("nan")), "discrete matrices hold NaN"),
    # the discrete matrices of 0.005 s under a document that says 0.01 s: a wrong sample time
    (lambda d: d.update(sample_time_s=0.01), "is not the discrete one"),
    (lambda d: d["discrete"].update(A=[[1.0, 2.0]]), "state-space matrices do not fit"),
])
def test_inconsistent_documents_are_refused(tmp_path, break_it, message):
    d = _analytical()
    assert ModelDocument.from_dict(json.loads(json.dumps(d))).sample_time_s == 0.005   # intact: loads
    break_it(d)
    path = tmp_path / "bad.json"
    path.write_text(json.dumps(d))
    with pytest.raises(AntidError, match=message) as err:
        ModelDocument.load(path)
    assert "\n" not in str(err.value) and str(path) in str(err.value)


def test_anti_resonances_of_the_analytical_model_are_python_control_s_zeros():
    # the discrete model's oscillatory transmission zeros (QZ of the Rosenbrock matrix) against
    # python-control's zeros of the continuous loop: the ZOH moves them by far less than 0.1 %
    import control

    from antid import analytical_document, load_antenna
    from antid.analytical.loop import rate_to_encoder
    from antid.lti import pole_frequency_damping

    cfg = load_antenna("dsn34")
    z = control.zeros(rate_to_encoder(cfg))
    f, zeta = pole_frequency_damping(z[(z.imag > 0)])
    light = sorted((fk, zk) for fk, zk in zip(f, zeta) if zk < 0.3)
    doc = analytical_document(cfg)
    got = [(q.frequency_hz, q.damping) for q in doc.zeros]
    assert len(got) == len(light) == 4
    np.testing.assert_allclose(got, light, rtol=1e-3)
    again = ModelDocument.from_dict(doc.to_dict())
    assert [q.to_dict() for q in again.zeros] == doc.to_dict()["zeros"]


def test_transmission_zeros_agree_with_scipy():
    import scipy.signal

    from antid.lti import transmission_zeros

    num, den = np.polymul([1, 0.2, 4.0], [1, 3.0]), np.polymul([1, 0.1, 9.0], np.polymul([1, 0.3, 1.0], [1, 5.0]))
    A, B, C, D = scipy.signal.tf2ss(num, den)
    np.testing.assert_allclose(np.sort_complex(transmission_zeros(A, B, C, D)), np.sort_complex(np.roots(num)),
                               rtol=1e-9)
