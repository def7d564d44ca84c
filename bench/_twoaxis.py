r"""The coupled two-axis antenna test of ``bench_mimo.py``: the project's own simulator.

``antid.simulate_test(load_antenna("dsn34-2axis"), excite=...)``: azimuth and elevation of a
34-m antenna on one structure (8 structural modes 1.3-5.1 Hz, coupled 13-86 %), both velocity
loops closed, default wind and sensor noise, 200 Hz. The truth is the simulator's own loop
(``antid.coupled_velocity_loops``), rate commands → encoders: its modes with ζ < 0.3 in the
band, their shapes over the two encoders (``antid.mode_shapes``) and its discrete response.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from _metrics import Modes, frf_matrix

from antid import coupled_velocity_loops, load_antenna, mode_shapes, simulate_test
from antid.analytical.modal import discretize

BAND = (0.1, 8.0)                 # Hz: the modes' band, where the FRF error is taken


@dataclass(frozen=True)
class TwoAxisTruth:
    """What the two-axis test is judged against.

    Attributes
    ----------
    modes : Modes
        The flexible modes (f, ζ, real shapes over the outputs).
    discrete : tuple of numpy.ndarray
        (A, B, C, D) at 1/fs (the response the data follow).
    fs : float
        Sample rate, Hz.
    band : (float, float)
        The modes' band, Hz.
    integrators : int
        Rigid-body integrators (one per axis).
    """

    modes: Modes
    discrete: tuple
    fs: float
    band: tuple[float, float]
    integrators: int = 2

    def frf(self, f_hz: np.ndarray) -> np.ndarray:
        """The true p × m response at ``f_hz`` (Hz), (F, p, m)."""
        return frf_matrix(*self.discrete, f_hz, 1 / self.fs)


def make_two_axis_case(seed: int, excite: str = "both", duration_s: float = 300.0
                       ) -> tuple[np.ndarray, np.ndarray, float, TwoAxisTruth]:
    """One simulated two-axis test of ``dsn34-2axis``, (u N × 2, y N × 2, fs, truth).

    Parameters
    ----------
    seed : int
        The simulator's seed.
    excite : str
        ``"both"``, ``"azimuth"`` or ``"elevation"`` (the other command held at zero).
    duration_s : float
        Length of the test, s.

    Returns
    -------
    u, y : numpy.ndarray
        Commands (rad/s) and encoder angles (rad), N × 2.
    fs : float
        Sample rate, Hz.
    truth : TwoAxisTruth
    """
    cfg = load_antenna("dsn34-2axis")
    test = simulate_test(cfg, excite=excite, duration_s=duration_s, seed=seed)
    fs = float(cfg.sample_rate_hz)
    u = np.column_stack([test.signals["az_rate_cmd"], test.signals["el_rate_cmd"]])
    y = np.column_stack([test.signals["az_encoder"], test.signals["el_encoder"]])
    loops = coupled_velocity_loops(cfg)
    ins = [loops.input_labels.index(f"{a}_rate_cmd") for a in ("az", "el")]
    outs = [loops.output_labels.index(f"{a}_encoder") for a in ("az", "el")]
    sub = loops[outs, ins]
    d = discretize(sub, 1 / fs)
    ms = [m for m in mode_shapes(sub.A, sub.B, sub.C) if m.damping < 0.3 and BAND[0] <= m.frequency_hz <= BAND[1]]
    modes = Modes(np.array([m.frequency_hz for m in ms]), np.array([m.damping for m in ms]),
                  np.array([m.shape for m in ms]))
    return u, y, fs, TwoAxisTruth(modes, (d.A, d.B, d.C, d.D), fs, BAND)
