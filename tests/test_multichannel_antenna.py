"""The coupled two-axis antenna (``dsn34-2axis``) identified from its simulated field logs.

Truth: the simulator's own coupled velocity loops (rate commands → encoders), their modes
and shapes (``antid.lti.mode_shapes``) and their exact response. The figures beaten are
SLICOT's (IB01 n4sid through GNU Octave, orders chosen on validation data) on the same kind
of test, measured for issue 18: worst frequency error 0.19 %, damping 12 %, median 2 × 2
FRF error 0.05 dB with both axes excited together; from two one-axis tests merged, a mode
6 % off and a shape MAC of 0.87.
"""
from __future__ import annotations

import numpy as np
import pytest
from _coupled import mac

from antid import coupled_velocity_loops, identify_logs, load_antenna, mode_shapes, simulate_test, write_test
from antid.analytical.modal import discretize

SLICOT_BOTH = {"df": 0.0019, "dz": 0.12, "frf_db": 0.05}
SLICOT_MERGED = {"df": 0.06, "mac": 0.87}


@pytest.fixture(scope="module")
def antenna():
    cfg = load_antenna("dsn34-2axis")
    loops = coupled_velocity_loops(cfg)
    ins = [loops.input_labels.index(f"{a}_rate_cmd") for a in ("az", "el")]
    outs = [loops.output_labels.index(f"{a}_encoder") for a in ("az", "el")]
    return cfg, loops[outs, ins]


def _logs(cfg, tmp_path, excite: list[str]) -> list:
    paths = []
    for k, ax in enumerate(excite):
        p = tmp_path / f"{ax}.mcap"
        write_test(simulate_test(cfg, excite=ax, duration_s=300.0, seed=1 + k), p)
        paths.append(p)
    return paths


def _figures(doc, truth_sys):
    """Worst relative frequency and damping error, least MAC over the true modes with ζ < 0.3
    in the band, and the median |dB| error of the 2 × 2 response against the truth."""
    band = doc.provenance["band_hz"]
    truth = [m for m in mode_shapes(truth_sys.A, truth_sys.B, truth_sys.C)
             if m.damping < 0.3 and band[0] <= m.frequency_hz <= band[1]]
    flex = [m for m in doc.modes if m.kind == "flexible"]
    df = dz = 0.0
    least = 1.0
    for t in truth:
        def distance(m, t=t):
            return abs(np.log(m.frequency_hz / t.frequency_hz)) + 0.1 * abs(np.log(m.damping / t.damping))

        near = min(flex, key=distance)
        df = max(df, abs(near.frequency_hz / t.frequency_hz - 1))
        dz = max(dz, abs(near.damping / t.damping - 1))
        least = min(least, mac(near.shape, t.shape))
    f = np.linspace(0.1, min(band[1], 10.0), 400)
    dt = doc.sample_time_s
    Ht = np.moveaxis(discretize(truth_sys, dt)(np.exp(2j * np.pi * f * dt)), -1, 0)
    err = np.abs(20 * np.log10(np.abs(doc.response_matrix(f) / Ht)))
    return len(truth), df, dz, least, float(np.median(err))


def test_both_axes_excited_together_beats_slicot(antenna, tmp_path, validate_model_document):
    cfg, truth = antenna
    doc = identify_logs(_logs(cfg, tmp_path, ["both"])).model
    validate_model_document(doc.to_dict())
    n, df, dz, least, frf_db = _figures(doc, truth)
    assert n >= 8
    assert df < min(0.01, SLICOT_BOTH["df"]) and dz < min(0.3, SLICOT_BOTH["dz"]), (df, dz)
    assert least >= 0.95 and frf_db <= SLICOT_BOTH["frf_db"], (least, frf_db)
    assert [c.integrators for c in doc.outputs] == [1, 1]
    # up to the band's top too, where the cross-couplings are 100 dB down and the heavily
    # damped loop poles' residues all matter (a realisation that dropped their second parts
    # was 4.9 dB off at 20 Hz, and its held-out verdict NOT consistent in 6.7-20 Hz)
    f = np.linspace(10.0, doc.provenance["band_hz"][1], 50)
    dt = doc.sample_time_s
    Ht = np.moveaxis(discretize(truth, dt)(np.exp(2j * np.pi * f * dt)), -1, 0)
    assert np.max(np.abs(20 * np.log10(np.abs(doc.response_matrix(f) / Ht)))) < 1.5
    assert doc.validation["verdict"] == "consistent", doc.validation.get("checks")
    # each axis's anti-resonances (its direct element) are the true ones, one for one, and no
    # pole of a state that element misses is reported as one (decoupling zeros of the realisation)
    from antid.lti import StateSpaceMatrices, c2d
    from antid.modeldoc import anti_resonances
    true_zeros = anti_resonances(StateSpaceMatrices(*c2d(truth.A, truth.B, truth.C, truth.D, dt)), dt, 6.0)
    for el in (0, 1):
        want = [(q.frequency_hz, q.damping) for q in true_zeros if q.input == q.output == el]
        got = [(q.frequency_hz, q.damping) for q in doc.zeros if q.input == q.output == el and q.frequency_hz <= 6.0]
        assert len(got) == len(want) >= 8, (el, got, want)
        np.testing.assert_allclose([f for f, _ in got], [f for f, _ in want], rtol=0.005)
        np.testing.assert_allclose([z for _, z in got], [z for _, z in want], rtol=0.15)


def test_two_one_axis_tests_merged_beat_slicot(antenna, tmp_path):
    cfg, truth = antenna
    doc = identify_logs(_logs(cfg, tmp_path, ["azimuth", "elevation"])).model
    n, df, dz, least, frf_db = _figures(doc, truth)
    assert n >= 8
    assert df < 0.01 and dz < 0.3 and df < SLICOT_MERGED["df"], (df, dz)
    assert least >= 0.95 and least > SLICOT_MERGED["mac"], least
    assert frf_db <= 0.05, frf_db
