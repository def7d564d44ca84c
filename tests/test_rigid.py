"""Rigid antenna (2.1-2.3) against python-control and the closed forms."""
import control
import numpy as np
import pytest
from scipy.optimize import brentq

from antid.analytical.rigid import bandwidth, gain_for_bandwidth, rigid_plant, rigid_velocity_loop, time_constant
from antid.errors import AntidError


def test_reference_example_gain():
    # B = 20 rad/s with J = 1 N·m·s²/rad needs k_o = 20 N·m·s (reference example)
    assert gain_for_bandwidth(1.0, 20.0) == pytest.approx(20.0)


@pytest.mark.parametrize("J,k_o", [(1.0, 20.0), (3.5e4, 7.0e5), (0.2, 0.05)])
def test_loop_is_first_order_with_bandwidth_k_over_J(J, k_o):
    loop = rigid_velocity_loop(J, k_o)
    T = time_constant(J, k_o)
    np.testing.assert_allclose(loop.poles(), [-1.0 / T])
    assert control.dcgain(loop) == pytest.approx(1.0)
    # the -3 dB frequency of python-control's loop response is 1/T = k_o/J
    w3 = brentq(lambda w: abs(loop(1j * w)) - 2**-0.5, 1e-3 / T, 1e3 / T, xtol=1e-14 / T)
    assert w3 == pytest.approx(bandwidth(J, k_o), rel=1e-9)
    w = np.logspace(-2, 2, 7) / T
    np.testing.assert_allclose(loop(1j * w), 1.0 / (1.0 + 1j * w * T), rtol=1e-12)
    np.testing.assert_allclose(rigid_plant(J)(1j * w), 1.0 / (J * 1j * w), rtol=1e-12)


def test_bad_parameters():
    with pytest.raises(AntidError, match="J must be > 0"):
        rigid_plant(0.0)
    with pytest.raises(AntidError, match="k_o"):
        rigid_velocity_loop(1.0, -1.0)
