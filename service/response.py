"""A model's frequency response on a log grid, as JSON and as a Bode plot PNG."""
from __future__ import annotations

import io
import json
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
    """The model's response matrix on ``f``, [frequency, output, input]."""
    try:
        return doc.response_matrix(f)
    except np.linalg.LinAlgError:
        raise AntidError("the model has a pole on the unit circle inside the requested band") from None


def _finite(x: np.ndarray) -> list[float | None]:
    return [float(v) if np.isfinite(v) else None for v in x]


def frf_payload(doc: ModelDocument, model_id: str, f: np.ndarray) -> dict:
    """``/frf``: a 1 × 1 model's ``real``/``imag``/``magnitude_db``/``phase_deg`` (the response of
    ``antid.model/1`` days), or, for several inputs or outputs, every element as ``H[output][input]``
    of ``{"re", "im"}`` with the channels' selectors."""
    H = frequency_response(doc, f)
    if doc.shape == (1, 1):
        h = H[:, 0, 0]
        with np.errstate(divide="ignore"):
            mag_db = 20 * np.log10(np.abs(h))
        return {"model": model_id, "frequency_hz": f.tolist(), "real": _finite(h.real), "imag": _finite(h.imag),
                "magnitude_db": _finite(mag_db), "phase_deg": _finite(np.degrees(np.unwrap(np.angle(h))))}
    p, m = doc.shape
    return {"model": model_id, "f": f.tolist(), "frequency_hz": f.tolist(),
            "inputs": doc.selectors("inputs"), "outputs": doc.selectors("outputs"),
            "H": [[{"re": _finite(H[:, o, i].real), "im": _finite(H[:, o, i].imag)} for i in range(m)]
                  for o in range(p)]}


def bode_figure(doc: ModelDocument, model_id: str, f: np.ndarray):
    """The Bode plot of the model as a matplotlib ``Figure`` (object API, no pyplot state): for
    p outputs × m inputs a grid of 2p rows (magnitude above phase for each output) by m columns,
    outputs down, inputs across; each element drawn by ``antid.plots.plot_bode_overlay`` without
    a measured FRF, the modes marked. Call under ``_plot_lock``."""
    from matplotlib.figure import Figure

    from antid.plots import plot_bode_overlay

    H = frequency_response(doc, f)
    p, m = doc.shape
    modes = [x.frequency_hz for x in doc.modes if x.kind != "rigid"]
    fig = Figure(figsize=(8, 6) if (p, m) == (1, 1) else (1 + 4.5 * m, 1 + 4.5 * p), dpi=100,
                 layout=None if (p, m) == (1, 1) else "constrained")
    axes = fig.subplots(2 * p, m, sharex=True, squeeze=False)
    for o, out in enumerate(doc.outputs):
        for i, inp in enumerate(doc.inputs):
            ax_mag, ax_ph = axes[2 * o, i], axes[2 * o + 1, i]
            plot_bode_overlay(ax_mag, ax_ph, f, [("model", H[:, o, i])], modes=modes)
            ax_mag.set_ylabel(f"|H| [dB {out.unit or 'output'}/{inp.unit or 'input'}]")
            if (p, m) != (1, 1):
                ax_mag.set_title(f"{inp.selector} -> {out.selector}", fontsize="medium")
                if ax_mag.get_legend() is not None and (o, i) != (0, 0):
                    ax_mag.get_legend().remove()   # one legend for the grid
    title = " ".join(x for x in (doc.antenna, doc.axis, doc.kind, "model", model_id[:8]) if x)
    if (p, m) == (1, 1):
        axes[0, 0].set_title(f"{title}: {doc.inputs[0].selector} -> {doc.outputs[0].selector}")
    else:
        fig.suptitle(f"{title}: {m} inputs × {p} outputs")
    return fig


def bode_png(doc: ModelDocument, model_id: str, f: np.ndarray) -> bytes:
    """``bode.png``: :func:`bode_figure` as a PNG."""
    with _plot_lock:
        buf = io.BytesIO()
        bode_figure(doc, model_id, f).savefig(buf, format="png")
    return buf.getvalue()


def render_bode(document: bytes, model_id: str, fmin: float | None, fmax: float | None, n: int) -> bytes:
    """``bode.png`` of an ``antid.model/2`` document (its JSON), in a helper process
    (``service.offload``): the arguments and the PNG are all that cross between the processes."""
    doc = ModelDocument.from_dict(json.loads(document))
    return bode_png(doc, model_id, frequency_grid(doc, fmin, fmax, n))
