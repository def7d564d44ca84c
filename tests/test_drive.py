"""Drive model (2.43-2.47, Table 2.1): closed forms and a rigid load."""
import control
import numpy as np
import pytest

from antid.analytical.antennas import AntennaConfig
from antid.analytical.drive import UNITS, DriveParams, current_loop, drive_natural_frequency, drive_system
from antid.analytical.loop import rate_to_encoder
from antid.analytical.study import bandwidth_hz, rate_response
from antid.errors import AntidError

TABLE = dict(k_1=716.2, k_f=54, tau_1=0.00637, k_m=1.787, k_g=1.7e6, tau_2=0.094, k_b=1.79, J_m=0.14,
             tau_3=0.002, k_s=0.8, R_a=0.456, tau_4=0.00484, k_t=0.0384, L_a=0.011, tau_5=0.0021,
             k_r=80, N=354, tau_6=0.7304, k_c=0.1266)


def test_defaults_are_table_2_1():
    assert DriveParams().as_dict() == pytest.approx(TABLE)
    assert set(UNITS) == set(TABLE)


def test_from_mapping_errors_name_the_key():
    assert DriveParams.from_mapping({"k_g": 3e6}).k_g == 3e6
    with pytest.raises(AntidError, match="cfg.toml: drive: unknown drive parameter 'kg'"):
        DriveParams.from_mapping({"kg": 1.0}, "cfg.toml: drive")
    with pytest.raises(AntidError, match="J_m must be a positive number"):
        DriveParams.from_mapping({"J_m": -1.0})


def test_current_loop_closed_form():
    p = DriveParams()
    cl = current_loop(p)
    assert np.all(cl.poles().real < 0)
    # DC: k_r / (R_a + k_r k_c) A/V (lead-lag and amplifier lag are 1 at DC)
    assert control.dcgain(cl) == pytest.approx(p.k_r / (p.R_a + p.k_r * p.k_c), rel=1e-12)
    assert control.bandwidth(cl) / (2 * np.pi) > 100.0


def test_drive_on_rigid_load_is_a_stable_unity_rate_loop():
    p = DriveParams()
    cfg = AntennaConfig("rigid", inertia=1e4, drive=p)
    enc = rate_to_encoder(cfg)
    poles = enc.poles()
    assert np.sum(np.abs(poles) < 1e-9) == 1 and np.all(poles[np.abs(poles) >= 1e-9].real < 0)
    assert abs(rate_response(enc, 1e-5)) == pytest.approx(1.0, abs=1e-6)
    assert 0.5 < bandwidth_hz(enc) < 5.0
    sys = drive_system(p)
    assert sys.input_labels == ["rate_cmd", "pinion_rate"]
    assert sys.output_labels == ["gear_torque", "tachometer", "current"]


def test_drive_natural_frequency_is_the_two_inertia_mode():
    p, J = DriveParams(), 1e4
    Jm = p.J_m * p.N**2  # motor inertia referred to the gear output
    M, K = np.diag([Jm, J]), p.k_g * np.array([[1.0, -1.0], [-1.0, 1.0]])
    w = np.sqrt(np.max(np.linalg.eigvals(np.linalg.solve(M, K)).real))
    assert drive_natural_frequency(p, J) == pytest.approx(w, rel=1e-12)
