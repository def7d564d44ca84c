"""Velocity loop, antenna configs and the analytical document."""
import control
import numpy as np
import pytest
import scipy.signal

from antid.analytical.antennas import load_antenna
from antid.analytical.loop import analytical_document, rate_to_encoder, velocity_loop
from antid.analytical.modal import modal_state_space
from antid.analytical.study import rate_response
from antid.errors import AntidError


@pytest.fixture(scope="module", params=["dsn34", "dsn70", "examples/antennas/small12m.toml"])
def cfg(request):
    from conftest import REPO
    name = request.param
    return load_antenna(REPO / name if name.endswith(".toml") else name)


def test_dsn34_structure_is_the_reference():
    st = load_antenna("dsn34").structure_model()
    np.testing.assert_allclose(st.omega[1:], [13.2, 18.1, 18.8, 24.3], rtol=0.003)
    assert st.omega[0] == 0.0 and np.all((0.01 <= st.zeta[1:]) & (st.zeta[1:] <= 0.02))


def test_contract_signals_and_exact_integrator(cfg):
    loop = velocity_loop(cfg)
    assert isinstance(loop, control.StateSpace) and loop.isctime()
    assert loop.input_labels == ["rate_cmd", "wind_torque"]
    assert loop.output_labels == ["encoder", "tachometer", "current"]
    p = loop.poles()
    assert np.sum(p == 0) == 1                       # exactly one integrator, exactly at 0
    assert np.all(p[p != 0].real < 0)                # everything else stable
    enc = rate_to_encoder(cfg)
    assert abs(rate_response(enc, 1e-6) - 1.0) < 1e-6   # DC gain rate_cmd -> encoder rate = 1
    # the tachometer also reads the commanded rate at DC, in rad/s at the axis
    tach = loop[1, 0]
    assert abs(tach(2e-6j * np.pi) - 1.0) < 1e-6


def test_structure_modal_transfer_is_independent_sum(cfg):
    st = cfg.structure_model()
    sys = modal_state_space(st)
    s = 2j * np.pi * 1.37
    enc = sum(st.Cmq[1, i] * st.Bm[i, 0] / (s**2 + 2 * st.zeta[i] * st.omega[i] * s + st.omega[i] ** 2)
              for i in range(st.omega.size))
    assert sys(s)[1, 0] == pytest.approx(enc, rel=1e-12)


def test_analytical_document(cfg, validate_model_document):
    doc = analytical_document(cfg)
    validate_model_document(doc.to_dict())
    assert doc.kind == "analytical" and doc.sample_time_s == pytest.approx(1 / cfg.sample_rate_hz)
    assert doc.input_selector == f"/{cfg.prefix}/rate_cmd" and doc.output_selector == f"/{cfg.prefix}/encoder"
    assert cfg.prefix == {"azimuth": "az", "elevation": "el"}[cfg.axis]
    # discrete = exact ZOH of continuous (scipy, independently) and has the pole at z = 1
    c = doc.continuous
    ref = scipy.signal.cont2discrete((c.A, c.B, c.C, c.D), doc.sample_time_s, method="zoh")
    np.testing.assert_allclose(doc.discrete.A, ref[0], atol=1e-10)
    np.testing.assert_allclose(doc.discrete.B, ref[1], atol=1e-12)
    assert np.min(np.abs(np.linalg.eigvals(doc.discrete.A) - 1.0)) < 1e-12
    f = np.array([0.05, 0.7, 2.0, 6.0])
    enc = rate_to_encoder(cfg)
    np.testing.assert_allclose(c.frequency_response(f, None), enc(2j * np.pi * f), rtol=1e-9)
    # modes: the rigid mode, then each oscillatory loop pole pair once, below Nyquist
    assert doc.modes[0].kind == "rigid" and doc.modes[0].frequency_hz == 0
    flex = [m for m in doc.modes if m.kind == "flexible"]
    p = enc.poles()
    pairs = p[(p.imag > 0) & (np.abs(p) / (2 * np.pi) < 0.5 / doc.sample_time_s)]
    assert len(flex) == len(pairs)
    np.testing.assert_allclose(sorted(m.frequency_hz for m in flex), np.sort(np.abs(pairs)) / (2 * np.pi))
    assert doc.drive["k_g"].value == doc.drive["k_g"].analytical == cfg.drive.k_g
    assert doc.drive["k_g"].unit == "N·m/rad"


def test_sampling_too_slow_for_the_structure():
    with pytest.raises(AntidError, match="sample time"):
        analytical_document(load_antenna("dsn34"), 0.2)


@pytest.mark.parametrize("text,match", [
    ("name='x'\n", r"bad\.toml: missing table \[structure\]"),
    ("[structure]\nmodes=[]\n", r"bad\.toml: missing key structure\.inertia"),
    ("[structure]\ninertia='big'\n", r"structure\.inertia must be a number"),
    ("[structure]\ninertia=1e4\n[[structure.modes]]\nfrequency_hz=2\n", r"missing key structure\.modes\[0\]\.damping"),
    ("[structure]\ninertia=1e4\nmass=3\n", r"unknown key structure\.mass"),
    ("axis='roll'\n[structure]\ninertia=1e4\n", "axis must be one of"),
    ("[structure]\ninertia=1e4\n[drive]\nk_x=1\n", "unknown drive parameter 'k_x'"),
    ("[structure\n", "bad TOML"),
])
def test_config_errors_name_file_and_key(tmp_path, text, match):
    path = tmp_path / "bad.toml"
    path.write_text(text)
    with pytest.raises(AntidError, match=match):
        load_antenna(path)


def test_missing_antenna():
    with pytest.raises(AntidError, match="no such antenna"):
        load_antenna("nowhere.toml")


def test_fe_config_uses_the_lumped_example():
    from conftest import REPO
    cfg = load_antenna(REPO / "examples/antennas/lumped_fe.toml")
    st = cfg.structure_model()
    assert st.omega.size == 8 and st.omega[0] == 0.0 and st.outputs == ["encoder", "pinion_rate"]
    assert abs(rate_response(rate_to_encoder(cfg), 1e-6) - 1.0) < 1e-6
