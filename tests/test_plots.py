"""The validation plots: non-empty PNGs with the expected axes."""
from __future__ import annotations

import json

import matplotlib.pyplot as plt
import numpy as np
import pytest

from antid.analytical.antennas import load_antenna
from antid.analytical.loop import analytical_document
from antid.plots import plot_bode_overlay, plot_innovation_autocorr, plot_residuals, plot_validation
from antid.records import split_records
from antid.simulate import simulate_test
from antid.validation.verdict import validate_arrays


def test_plot_validation_writes_one_png_with_five_axes(tmp_path, monkeypatch):
    cfg = load_antenna("dsn34")
    test = simulate_test(cfg, excitation="white_noise", duration_s=120, amplitude=0.05, wind=2000, seed=2)
    train, val, desc = split_records([(test.signals["rate_cmd"], test.signals["encoder"])], 0.7, "tail")
    report = validate_arrays(analytical_document(cfg), train, val, 200.0, split=desc)
    closed = []
    monkeypatch.setattr(plt, "close", closed.append)   # keep the figure to count its axes
    path = tmp_path / "v.png"
    plot_validation(report, path)
    data = path.read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) > 20_000
    assert len(closed[0].axes) == 5      # magnitude + coherence twin, phase, correlations, residuals
    img = plt.imread(path)
    assert img.shape[0] > 500 and np.std(img[..., :3]) > 0.05  # drawn, not blank


def test_component_plots_draw_their_axes(tmp_path):
    f = np.linspace(0.1, 10, 200)
    H = 1 / (2j * np.pi * f * (1 + 1j * f / 3))
    fig, (a1, a2, a3, a4) = plt.subplots(4, 1)
    coh_ax = plot_bode_overlay(a1, a2, f, [("model", 1.1 * H)], measured=H, coherence=np.full(200, 0.9))
    assert len(a1.collections) == 1 and len(a1.lines) == 1 and len(coh_ax.lines) == 1
    plot_innovation_autocorr(a3, np.r_[1.0, np.zeros(25)], 1000, xcorr=np.zeros(51))
    plot_residuals(a4, np.arange(100.0), np.ones(100), np.zeros(100), np.zeros(100))
    assert len(a4.lines) == 4
    assert len(fig.axes) == 5          # four panels and the coherence twin axis
    fig.savefig(tmp_path / "c.png")
    plt.close(fig)
    assert (tmp_path / "c.png").stat().st_size > 5_000


def test_model_only_bode_marks_modes_and_keeps_the_models_phase():
    f = np.geomspace(0.1, 10, 300)
    H = 1 / (2j * np.pi * f * (1 + 1j * f / 3))
    fig, (a1, a2) = plt.subplots(2, 1)
    assert plot_bode_overlay(a1, a2, f, [("model", H)], modes=[2.0, 50.0]) is None
    assert not a1.collections and len(fig.axes) == 2                     # no measured curve, no coherence axis
    mag, ph = a1.lines[0].get_ydata(), a2.lines[0].get_ydata()
    assert np.allclose(mag, 20 * np.log10(np.abs(H))) and np.allclose(ph, np.degrees(np.unwrap(np.angle(H))))
    assert len(a1.lines) == 2 and a1.lines[1].get_xdata()[0] == 2.0      # the 50 Hz mode is off the axis
    assert a1.get_xscale() == "log"
    plt.close(fig)


def test_measured_phase_only_on_coherent_lines_on_the_models_branch():
    # above the band the "measured" FRF is noise of random phase: its phase is not drawn, the
    # coherent part is moved by 360° multiples onto the model's (unwrapped) phase, x limited to the band
    rng = np.random.default_rng(3)
    f = np.geomspace(0.1, 100, 400)
    H = np.exp(-2j * np.pi * f * 0.05) / (2j * np.pi * f) ** 2          # double integrator + delay
    coh = np.where(f <= 10, 0.95, 0.05)
    meas = H * np.exp(1j * (2 * np.pi * 7)) * np.where(f <= 10, 1.0, np.exp(2j * np.pi * rng.random(400)))
    fig, (a1, a2) = plt.subplots(2, 1)
    plot_bode_overlay(a1, a2, f, [("model", H)], measured=meas, coherence=coh, band=(0.2, 10.0))
    segs = a2.collections[0].get_segments()
    drawn_f = np.concatenate([s[:, 0] for s in segs])
    drawn_ph = np.concatenate([s[:, 1] for s in segs])
    assert drawn_f.min() >= 0.2 and drawn_f.max() <= 10.0
    model_ph = np.degrees(np.unwrap(np.angle(H)))
    assert np.allclose(drawn_ph, np.interp(drawn_f, f, model_ph), atol=1e-6)
    assert a1.get_xlim() == pytest.approx((0.2 / 1.5, 15.0))
    plt.close(fig)


def test_measured_phase_stays_on_the_model_s_branch_across_a_gap():
    # a delay rolls the phase through several turns across 1-5 Hz, where the measured lines are
    # not coherent: unwrapping the coherent lines alone jumps the gap by a wrong number of
    # turns; drawn against the model, the measured phase lies on its branch on both sides
    f = np.geomspace(0.2, 10, 300)
    H = np.exp(-2j * np.pi * f * 0.3) / (2j * np.pi * f)
    coh = np.where((f > 1) & (f < 5), 0.1, 0.95)
    meas = H * (1 + 0.02j)
    fig, (a1, a2) = plt.subplots(2, 1)
    plot_bode_overlay(a1, a2, f, [("model", H)], measured=meas, coherence=coh, band=(0.2, 10.0))
    segs = a2.collections[0].get_segments()
    drawn_f = np.concatenate([s[:, 0] for s in segs])
    drawn_ph = np.concatenate([s[:, 1] for s in segs])
    model_ph = np.interp(drawn_f, f, np.degrees(np.unwrap(np.angle(H))))
    assert drawn_f.max() > 5 and np.max(np.abs(drawn_ph - model_ph)) < 2.0
    naive = np.degrees(np.unwrap(np.angle(meas[coh > 0.5])))        # what unwrapping alone gives
    assert np.max(np.abs(naive - np.degrees(np.unwrap(np.angle(H)))[coh > 0.5])) > 300
    plt.close(fig)


def test_frf_matrix_and_mode_shape_plots_of_a_2x2_model(tmp_path, monkeypatch):
    # antid identify --plot-frf / --plot-shapes on a two-axis log: a grid of 2 x 2 elements, each
    # magnitude and phase (8 axes, plus each magnitude's coherence twin), and one shape panel per mode
    import matplotlib.figure

    from antid import load_antenna, simulate_test, write_test
    from antid_cli import main

    log = tmp_path / "both.mcap"
    write_test(simulate_test(load_antenna("dsn34-2axis"), excite="both", duration_s=60.0, seed=2), log)
    saved = []
    real = matplotlib.figure.Figure.savefig
    monkeypatch.setattr(matplotlib.figure.Figure, "savefig",
                        lambda self, *a, **k: (saved.append(len(self.axes)), real(self, *a, **k))[1])
    out = [tmp_path / n for n in ("m.json", "frf.png", "shapes.png")]
    assert main(["identify", str(log), "-o", str(out[0]), "--plot-frf", str(out[1]), "--plot-shapes",
                 str(out[2])]) == 0
    for png in out[1:]:
        assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    doc = json.loads(out[0].read_text())
    flexible = [m for m in doc["modes"] if "shape" in m]
    assert saved[0] == 8 + 4 and saved[1] == 2 * len(flexible)
