"""Multichannel peers of antid, each used as a user without the truth must use it.

A peer is a callable ``(u, y, fs) -> (A, B, C, D)``: u N × m, y N × p, a discrete model at
q/fs when it decimates the data q times first (:class:`Peer`). Each one scans orders and
keeps the one whose simulation best fits a validation slice of the data it was given (the
last ``VALIDATION`` of it, initial state by least squares: :func:`_metrics.vaf`), then refits
that order on all of it — the protocol of ../shared/realdata/README.md (CD player section).

- ``slicot``: SLICOT IB01 through GNU Octave's control package, ``n4sid(iddata(y, u, Ts), n)``
  in one ``octave-cli`` process per call (the data in a temporary .mat file; the defaults of
  ``n4sid``: block rows s = min(2n, n + 10), Cholesky algorithm, no noise inputs in the
  model). Needs ``octave`` and ``octave-control`` (bench/setup.sh).
- ``sippy-n4sid``, ``sippy-moesp``: SIPPY's ``system_identification`` with MIMO arrays,
  ``SS_fixed_order`` per order, its default horizons (``SS_f`` = ``SS_p`` = 20).
- ``nfoursid``: nfoursid's PO-MOESP, one decomposition and a model per rank.
"""
from __future__ import annotations

import contextlib
import io
import shutil
import subprocess
import tempfile
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import scipy.io
from _metrics import vaf

from antid.identification.subspace import decimate

Matrices = tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]
#: fit(u, y, dt, orders, horizon) -> one model per order, or the exception that order raised;
#: horizon: the peer's block rows / past-future horizon, None for its default
Fitter = Callable[[np.ndarray, np.ndarray, float, Sequence[int], int | None], list]

VALIDATION = 0.3           # the last fraction of the data a peer is given, to choose its order on
DECIMATION_TRIM = 30       # decimated samples dropped at each end (the filter's edge transients)
OCTAVE_TIMEOUT_S = 600
#: seconds each octave_n4sid call spent inside Octave on n4sid itself (tic/toc round the order
#: loop): the SLICOT time a user of a warm Octave or MATLAB session would see, without the
#: interpreter's start-up, ``pkg load control`` and the .mat round trip
OCTAVE_SECONDS: list[float] = []


def _channels(x: np.ndarray) -> np.ndarray:
    x = np.asarray(x, float)
    return x.reshape(len(x), -1)


def octave_n4sid(u: np.ndarray, y: np.ndarray, dt: float, orders: Sequence[int], horizon: int | None = None
                 ) -> list:
    """SLICOT's n4sid (IB01AD/BD) through Octave's control package, one model per order.

    ``horizon`` is n4sid's ``s`` (block rows; its default min(2n, n + 10) when None).
    """
    exe = shutil.which("octave-cli")
    if exe is None:
        raise RuntimeError("octave-cli not found (run bench/setup.sh)")
    script = """
        pkg load control
        d = load(infile);
        dat = iddata(d.y, d.u, d.dt);
        out = struct();
        t0 = tic;
        for n = d.orders(:)'
          key = sprintf("n%d", n);
          try
            if d.s > 0
              sys = n4sid(dat, n, "s", d.s);
            else
              sys = n4sid(dat, n);
            endif
            out.([key "_A"]) = sys.a; out.([key "_B"]) = sys.b;
            out.([key "_C"]) = sys.c; out.([key "_D"]) = sys.d;
          catch err
            out.([key "_error"]) = err.message;
          end_try_catch
        endfor
        out.seconds = toc(t0);
        save("-v7", outfile, "-struct", "out");
    """
    with tempfile.TemporaryDirectory(prefix="antid-octave-") as tmp:
        infile, outfile = Path(tmp) / "in.mat", Path(tmp) / "out.mat"
        scipy.io.savemat(infile, {"u": _channels(u), "y": _channels(y), "dt": float(dt),
                                  "orders": np.asarray(orders, float),
                                  "s": float(horizon or 0)})
        run = subprocess.run([exe, "--no-gui", "--quiet", "--no-window-system", "--eval",
                              f'infile = "{infile}"; outfile = "{outfile}";' + script],
                             capture_output=True, text=True, timeout=OCTAVE_TIMEOUT_S)
        if not outfile.exists():
            raise RuntimeError(f"octave failed: {(run.stderr or run.stdout).strip()[-200:]}")
        out = scipy.io.loadmat(outfile)
    OCTAVE_SECONDS.append(float(np.squeeze(out["seconds"])))
    models: list = []
    for n in orders:
        if f"n{n}_error" in out:
            models.append(RuntimeError(str(np.squeeze(out[f"n{n}_error"]))))
        else:
            models.append(tuple(np.atleast_2d(out[f"n{n}_{k}"]).astype(float) for k in "ABCD"))
    return models


def _sippy(method: str) -> Fitter:
    def fit(u: np.ndarray, y: np.ndarray, dt: float, orders: Sequence[int], horizon: int | None = None) -> list:
        from sippy_unipi import system_identification
        h = {} if horizon is None else {"SS_f": horizon, "SS_p": horizon}     # default 20 and 20
        models: list = []
        for n in orders:
            try:
                with contextlib.redirect_stdout(io.StringIO()):     # its warnings and notes
                    m = system_identification(_channels(y).T, _channels(u).T, method, SS_fixed_order=n, tsample=dt, **h)
                models.append((m.A, m.B, m.C, m.D))
            except Exception as exc:  # noqa: BLE001 — an order failing is a result
                models.append(exc)
        return models
    return fit


def nfoursid(u: np.ndarray, y: np.ndarray, dt: float, orders: Sequence[int], horizon: int | None = None) -> list:
    """nfoursid's PO-MOESP: one decomposition of the block Hankel matrices, a model per rank.

    ``horizon`` is its ``num_block_rows``; None: enough for the largest order (rank ≤ rows × p)
    and at least 20 (SIPPY's default horizon; nfoursid's own default, 2, allows order 2p).
    """
    import pandas as pd
    from nfoursid.nfoursid import NFourSID
    u, y = _channels(u), _channels(y)
    cols_u = [f"u{i}" for i in range(u.shape[1])]
    cols_y = [f"y{i}" for i in range(y.shape[1])]
    frame = pd.DataFrame(np.hstack([u, y]), columns=cols_u + cols_y)
    rows = horizon or max(20, -(-max(orders) // y.shape[1]) + 2)
    sid = NFourSID(frame, output_columns=cols_y, input_columns=cols_u, num_block_rows=rows)
    sid.subspace_identification()
    models: list = []
    for n in orders:
        try:
            ss, _ = sid.system_identification(rank=n)
            models.append((ss.a, ss.b, ss.c, ss.d))
        except Exception as exc:  # noqa: BLE001
            models.append(exc)
    return models


FITTERS: dict[str, Fitter] = {"slicot": octave_n4sid, "sippy-n4sid": _sippy("N4SID"),
                              "sippy-moesp": _sippy("MOESP"), "nfoursid": nfoursid}


def _fit_score(model, u_val: np.ndarray, y_val: np.ndarray) -> float:
    if isinstance(model, Exception):
        return -np.inf
    score = float(np.mean(vaf(*model, [(u_val, y_val)])))
    return score if np.isfinite(score) else -np.inf


@dataclass
class Peer:
    """A peer with its order scan: ``peer(u, y, fs)`` returns the refitted (A, B, C, D).

    Attributes
    ----------
    name : str
        A key of ``FITTERS``.
    orders : sequence of int
        Orders scanned.
    q : int
        Decimation factor applied to the data first (1: none); the model is at ``q / fs``.
    horizon : int, optional
        The peer's horizon (its block rows), None for its default.
    chosen : int or None
        The order kept by the last call.
    scan : dict of int to float, or None
        The last call's validation fit (mean VAF over the outputs, %) of every order; −inf for
        an order that failed or diverged.
    """

    name: str
    orders: Sequence[int]
    q: int = 1
    horizon: int | None = None
    chosen: int | None = None
    scan: dict | None = None

    def __call__(self, u: np.ndarray, y: np.ndarray, fs: float) -> Matrices:
        u, y = decimate_records(u, y, self.q)
        dt = self.q / fs
        fit = FITTERS[self.name]
        cut = int(round(len(u) * (1 - VALIDATION)))
        scan = fit(u[:cut], y[:cut], dt, self.orders, self.horizon)
        self.scan = {n: _fit_score(m, u[cut:], y[cut:]) for n, m in zip(self.orders, scan)}
        best = max(self.scan, key=self.scan.get)
        if not np.isfinite(self.scan[best]):
            first = next((m for m in scan if isinstance(m, Exception)), None)
            span = f"orders {min(self.orders)}-{max(self.orders)}"
            raise RuntimeError(f"{span}: every model diverged on the validation slice" if first is None
                               else f"{span}: none gave a model ({type(first).__name__}: {first})")
        self.chosen = best
        model = fit(u, y, dt, [best], self.horizon)[0]
        if isinstance(model, Exception):
            raise model
        return model


def decimate_records(u: np.ndarray, y: np.ndarray, q: int) -> tuple[np.ndarray, np.ndarray]:
    """u and y (N × channels) decimated by q (antid's zero-phase FIR decimation), edges trimmed."""
    u, y = _channels(u), _channels(y)
    if q == 1:
        return u, y
    m = u.shape[1]
    d = decimate(np.hstack([u, y]).T, q).T[DECIMATION_TRIM:-DECIMATION_TRIM]
    return d[:, :m], d[:, m:]
