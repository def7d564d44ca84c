"""A model's frequency response on a log grid, as JSON and as a Bode plot PNG."""
from __future__ import annotations

import io
import threading

import numpy as np

from antid.errors import AntidError
from antid.modeldoc import ModelDocument

MAX_POINTS = 20000
_plot_lock = threading.Lock()  # matplotlib's font and text caches are not thread-safe


def frequency_grid(doc: ModelDocument, fmin: float | None, fmax: float | None, n: int) -> np.ndarray:
    """``n`` log-spaced frequencies in [fmin, fmax] Hz; defaults span 3 decades below Nyquist.

    Above the Nyquist frequency a discrete model only repeats itself, so fmax is capped there.
    """
    nyquist = 0.5 / doc.sample_time_s
    fmax = 0.999 * nyquist if fmax is None else fmax
    fmin = fmax * 1e-3 if fmin is None else fmin
    if not 0 < fmin < fmax:
        raise AntidError(f"need 0 < fmin < fmax, got fmin={fmin:g} Hz, fmax={fmax:g} Hz")
    if fmax > nyquist:
        raise AntidError(f"fmax={fmax:g} Hz is above the model's Nyquist frequency {nyquist:g} Hz")
    if not 2 <= n <= MAX_POINTS:
        raise AntidError(f"n={n}: need 2..{MAX_POINTS} points")
    return np.geomspace(fmin, fmax, n)


def frequency_response(doc: ModelDocument, f: np.ndarray) -> np.ndarray:
    try:
        return doc.frequency_response(f)
    except np.linalg.LinAlgError:
        raise AntidError("the model has a pole on the unit circle inside the requested band") from None


def _finite(x: np.ndarray) -> list[float | None]:
    return [float(v) if np.isfinite(v) else None for v in x]


def frf_payload(doc: ModelDocument, model_id: str, f: np.ndarray) -> dict:
    h = frequency_response(doc, f)
    with np.errstate(divide="ignore"):
        mag_db = 20 * np.log10(np.abs(h))
    return {"model": model_id, "frequency_hz": f.tolist(), "real": _finite(h.real), "imag": _finite(h.imag),
            "magnitude_db": _finite(mag_db), "phase_deg": _finite(np.degrees(np.unwrap(np.angle(h))))}


def bode_png(doc: ModelDocument, model_id: str, f: np.ndarray) -> bytes:
    """Magnitude and phase of the model, its modes marked (``antid.plots.plot_bode_overlay``
    without a measured FRF; matplotlib's object API, no pyplot state)."""
    from matplotlib.figure import Figure

    from antid.plots import plot_bode_overlay

    h = frequency_response(doc, f)
    with _plot_lock:
        fig = Figure(figsize=(8, 6), dpi=100)
        ax_mag, ax_ph = fig.subplots(2, 1, sharex=True)
        plot_bode_overlay(ax_mag, ax_ph, f, [("model", h)],
                          modes=[m.frequency_hz for m in doc.modes if m.kind != "rigid"])
        unit_in, unit_out = doc.input_unit or "input", doc.output_unit or "output"
        ax_mag.set_ylabel(f"|H| [dB {unit_out}/{unit_in}]")
        title = " ".join(x for x in (doc.antenna, doc.axis, doc.kind, "model", model_id[:8]) if x)
        ax_mag.set_title(f"{title}: {doc.input_selector} -> {doc.output_selector}")
        buf = io.BytesIO()
        fig.savefig(buf, format="png")
    return buf.getvalue()
