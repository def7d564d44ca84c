"""antid's multichannel identification side by side with SLICOT (through GNU Octave), SIPPY and nfoursid.

    bench/setup.sh                       # once: octave + octave-control (Debian), nfoursid
    .venv/bin/python bench/bench_mimo.py [--quick] [--sensitivity]

Every peer is given (u, y) arrays (N × m, N × p) and a rate, and chooses its order as a user
without the truth must (bench/_peers.py): orders scanned, the one whose simulation (initial
state by least squares) best fits the last 30 % of the data it was given kept, refitted on all
of it. The time is the wall time of all that after one untimed warm-up call of each in-process method (:func:`warm_up`);
SLICOT's includes starting Octave twice (the scan, the refit), and its time inside Octave
(n4sid alone, tic/toc) is printed beside it.
antid gets the same data as recordings and its own defaults (``antid_identify``).

Cases:
a. DaISy CD player arm (2 × 2, ../shared/realdata/daisy-cdplayer), the protocol of
   ../shared/realdata/README.md (:func:`cdplayer_protocol`): the first 70 % to the identifier,
   orders 8–32, judged on the last 30 % by VAF per output with x₀ by least squares; nominal
   rate 1 kHz (antid's frequency floors are in Hz; the discrete peers do not see the rate). FRF
   error against the H1 estimate of the whole record, lines in the band every input excites
   (:func:`cd_excited_band`) where the output's multiple coherence γ² ≥ 0.5; the error on every
   coherent line is in each row's note. ``--sensitivity`` repeats it over each peer's horizon.
b. The coupled two-axis antenna of the project's simulator (bench/_twoaxis.py, ``dsn34-2axis``):
   structural modes 1.3–5.1 Hz seen by both encoders, 300 s at 200 Hz, both rate commands
   excited at once, or two one-axis tests of half the length merged (the peers get them
   concatenated, antid gets two recordings); seeds 1–3 (``--quick``: 1). 70 % of each test
   estimates, its last 30 % judges the VAF. The peers get the data decimated 6× (to 33 Hz; at
   200 Hz SLICOT found 2 of the 8 modes, at 67 Hz 1, at 33 Hz 8: subspace fits at the loop rate
   put every pole near z = 1, as design.md found on the SISO loops), orders 10–40 step 2; each
   model is judged at its own rate (the held-out data decimated alike). Modes (ζ ≤ 0.3, 0.1–8 Hz)
   matched to the truth within 5 % in frequency (``modes``; ``1%/30%``: those also within 1 %
   in f and 30 % in ζ; the worst errors run over all matched); MAC of C v against the true
   shape; FRF error against the true response on the lines of 1–6 Hz where the estimation
   data's γ² ≥ 0.5, over all four elements and for the cross-couplings (1,2) (output 1 from
   input 2) and (2,1).
c. antid: ``antid.identify(recordings, input=[...], output=[...])`` with its defaults; a failure
   is a row with its error, as for the peers.

Every method runs on one BLAS thread (below). Printed per case: one row per method, and the
ratios antid/peer (below 1: antid's error or time is the smaller).
"""
from __future__ import annotations

import argparse
import os
import sys
import time
import warnings
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path

# One BLAS thread for every method unless the caller sets one: antid's identify runs on one
# (its second thread runs independent stages), and on this loaded 2-core machine threaded BLAS
# made nfoursid's CD player run 3.8x slower (6.8 s against 1.8 s).
for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import numpy as np  # noqa: E402  (after the thread settings, which OpenBLAS reads as it loads)

BENCH = Path(__file__).resolve().parent
sys.path[:0] = [str(BENCH.parent), str(BENCH)]

from _metrics import (  # noqa: E402
    Modes,
    ModeScore,
    frf_error_db,
    frf_matrix,
    h1_matrix,
    model_modes,
    score_modes,
    vaf,
)
from _peers import OCTAVE_SECONDS, Peer, decimate_records  # noqa: E402
from _twoaxis import make_two_axis_case  # noqa: E402

SHARED = Path(os.environ.get("ANTID_SHARED", BENCH.parents[1] / "shared"))
CDPLAYER = SHARED / "realdata" / "daisy-cdplayer" / "CD_player_arm.dat"
ESTIMATION = 0.7            # the first 70 % estimates, the rest judges
COHERENT = 0.5              # γ² of a line used for the FRF error
GOOD_MODE = (1.0, 30.0)     # a mode found "within 1 % / 30 %" in frequency / damping (issue 18's mark)
CD_ORDERS = range(8, 33)
CD_FS = 1000.0              # the CD player's nominal rate (the file states none)
SIM_ORDERS = range(10, 41, 2)   # the two-axis loop (rate commands -> encoders) has 10 modes below 8 Hz
SIM_Q = 6                   # the peers' decimation on the two-axis case
SIM_SECONDS = 300.0
SIM_SEEDS, SIM_SEEDS_QUICK = (1, 2, 3), (1,)
PEERS = ("slicot", "sippy-n4sid", "sippy-moesp", "nfoursid")
# --sensitivity: each peer's horizon (n4sid's s, SIPPY's SS_f = SS_p, nfoursid's block rows)
HORIZONS = {"slicot": (None, 33, 40, 50, 64), "sippy-n4sid": (None, 30, 40), "sippy-moesp": (None, 30, 40),
            "nfoursid": (None, 17, 34, 40)}

Identifier = Callable[[np.ndarray, np.ndarray, float], tuple]


# --- antid's slot ---------------------------------------------------------------------------------

def antid_identify(u_list: Sequence[np.ndarray], y_list: Sequence[np.ndarray], fs: float):
    """antid's multichannel identification of records (u N × m, y N × p): the model document.

    One recording per record, signals ``u0..`` and ``y0..``, identified with antid's defaults.
    """
    from antid import identify
    from fieldlogs import Recording
    recs = []
    for k, (u, y) in enumerate(zip(u_list, y_list)):
        u, y = np.asarray(u, float).reshape(len(u), -1), np.asarray(y, float).reshape(len(y), -1)
        sig = {**{f"u{i}": u[:, i] for i in range(u.shape[1])}, **{f"y{i}": y[:, i] for i in range(y.shape[1])}}
        recs.append(Recording(f"<record {k}>", fs, 0, sig, [(0, len(u))], {}, []))
    m, p = np.shape(u_list[0])[1], np.shape(y_list[0])[1]
    return identify(recs, input=[f"u{i}" for i in range(m)], output=[f"y{i}" for i in range(p)]).model


def antid_identifier(u: np.ndarray, y: np.ndarray, fs: float) -> tuple:
    """:func:`antid_identify` of one record as an identifier for :func:`cdplayer_protocol`: (A, B, C, D)."""
    doc = antid_identify([u], [y], fs)
    if not np.isclose(doc.sample_time_s, 1 / fs):
        raise RuntimeError(f"antid's model is at {doc.sample_time_s} s, the data at {1 / fs} s")
    return doc.discrete.A, doc.discrete.B, doc.discrete.C, doc.discrete.D


# --- case a: the CD player arm --------------------------------------------------------------------

@dataclass
class ProtocolResult:
    """One identifier on the CD player protocol (:func:`cdplayer_protocol`).

    Attributes
    ----------
    vaf : numpy.ndarray
        Held-out VAF per output, %.
    seconds : float
        Wall time of the identifier.
    model : tuple
        (A, B, C, D) it returned.
    """

    vaf: np.ndarray
    seconds: float
    model: tuple

    @property
    def mean_vaf(self) -> float:
        """The mean over the outputs (the README's figure)."""
        return float(np.mean(self.vaf))


def load_cdplayer(path: Path = CDPLAYER) -> tuple[np.ndarray, np.ndarray]:
    """(u N × 2, y N × 2) of DaISy 96-007 (columns u1 u2 y1 y2)."""
    d = np.loadtxt(path)
    return d[:, :2], d[:, 2:]


def cdplayer_protocol(identifier: Identifier, path: Path = CDPLAYER, fs: float = CD_FS) -> ProtocolResult:
    """The CD player arm protocol of ../shared/realdata/README.md for any identifier.

    ``identifier(u, y, fs) -> (A, B, C, D)`` gets the first 70 % of the samples (it chooses its
    order on them: the peers scan 8–32 on their last 30 %); the discrete model is judged on the
    last 30 % by the VAF per output with the initial state by least squares.

    Parameters
    ----------
    identifier : callable
        (u N × 2, y N × 2, fs) -> (A, B, C, D) at 1/fs.
    path : pathlib.Path
        The DaISy file.
    fs : float
        The nominal rate given to the identifier (the file states none).

    Returns
    -------
    ProtocolResult
    """
    u, y = load_cdplayer(path)
    ne = int(round(ESTIMATION * len(u)))
    t = time.perf_counter()
    model = identifier(u[:ne], y[:ne], fs)
    seconds = time.perf_counter() - t
    return ProtocolResult(vaf(*model, [(u[ne:], y[ne:])]), seconds, model)


# --- rows and tables ------------------------------------------------------------------------------

@dataclass
class Row:
    """One method on one case."""

    name: str
    seconds: float = np.nan
    modes: ModeScore | None = None
    frf_db: float = np.nan
    frf_elements: np.ndarray | None = None
    vaf: np.ndarray | None = None
    order: int | None = None
    note: str = ""
    extra: dict = field(default_factory=dict)


def _fmt(x: float, spec: str) -> str:
    if x is None or np.isnan(x):
        return "—"
    return "< -999" if x < -999 else format(x, spec)


def print_table(title: str, rows: list[Row], truth_modes: bool) -> None:
    print(f"\n{title}")
    head = f"  {'method':<14} {'order':>5}"
    if truth_modes:
        head += f" {'modes':>5} {'1%/30%':>6} {'worst df %':>10} {'worst dζ %':>10} {'min MAC':>7}"
    head += f" {'FRF dB':>7} {'(1,2) dB':>8} {'(2,1) dB':>8} {'VAF % per output':>17} {'s':>6}"
    print(head)
    for r in rows:
        if r.note and r.vaf is None:
            print(f"  {r.name:<14} {r.note}")
            continue
        line = f"  {r.name:<14} {r.order if r.order is not None else '—':>5}"
        if truth_modes:
            m = r.modes
            line += (f" {m.found:>2}/{m.expected:<2} {m.within(*GOOD_MODE):>6} {_fmt(m.worst_df_pct, '10.2f'):>10} "
                     f"{_fmt(m.worst_dz_pct, '10.1f'):>10} {_fmt(m.min_mac, '7.3f'):>7}")
        el = r.frf_elements if r.frf_elements is not None else np.full((2, 2), np.nan)
        vafs = " ".join(_fmt(v, ".2f") for v in r.vaf)
        line += (f" {_fmt(r.frf_db, '7.3f'):>7} {_fmt(el[0, 1], '8.3f'):>8} {_fmt(el[1, 0], '8.3f'):>8} "
                 f"{vafs:>17} {r.seconds:>6.1f}")
        print(line + (f"  {r.note}" if r.note else ""))
    _print_ratios(rows, truth_modes)
    sys.stdout.flush()


def _print_ratios(rows: list[Row], truth_modes: bool) -> None:
    ours = next((r for r in rows if r.name == "antid" and r.vaf is not None), None)
    if ours is None:
        return
    print("  antid / peer (below 1: antid's is smaller):")
    for r in rows:
        if r is ours or r.vaf is None:
            continue
        parts = []
        if truth_modes and ours.modes.found and r.modes.found:
            parts += [f"worst df {ours.modes.worst_df_pct / r.modes.worst_df_pct:.2f}",
                      f"worst dζ {ours.modes.worst_dz_pct / r.modes.worst_dz_pct:.2f}"]
        parts += [f"FRF {ours.frf_db / r.frf_db:.2f}", f"time {ours.seconds / r.seconds:.2f}"]
        if "octave_s" in r.extra:
            parts.append(f"time in Octave {ours.seconds / r.extra['octave_s']:.2f}")
        parts.append(f"VAF {np.mean(ours.vaf) - np.mean(r.vaf):+.2f} points")
        print(f"    {r.name:<14} " + ", ".join(parts))


# --- evaluation of one model ----------------------------------------------------------------------

@dataclass
class Judge:
    """What a case judges a model by: held-out records, FRF reference lines, true modes."""

    fs: float
    held_out: list                   # (u, y) records at fs
    f: np.ndarray                    # FRF lines, Hz
    H_ref: np.ndarray                # (F, p, m)
    lines: np.ndarray                # (F, p) lines used
    band: tuple[float, float]
    truth: Modes | None = None
    wide_lines: np.ndarray | None = None   # (F, p) a second set of lines, its error in the row's note

    def row(self, name: str, model: tuple, dt: float, seconds: float, modes: Modes | None = None) -> Row:
        A, B, C, D = (np.atleast_2d(np.asarray(M, float)) for M in model)
        q = int(round(dt * self.fs))
        held = [decimate_records(u, y, q) for u, y in self.held_out]
        err, per = frf_error_db(frf_matrix(A, B, C, D, self.f, dt), self.H_ref, self.lines)
        score = None
        if self.truth is not None:
            score = score_modes(modes if modes is not None else model_modes(A, C, dt, self.band), self.truth)
        row = Row(name, seconds, score, err, per, vaf(A, B, C, D, held), A.shape[0])
        if self.wide_lines is not None:
            wide, _ = frf_error_db(frf_matrix(A, B, C, D, self.f, dt), self.H_ref, self.wide_lines)
            row.note = f"FRF {wide:.2f} dB on every coherent line"
        return row


def run_peers(judge: Judge, u: np.ndarray, y: np.ndarray, fs: float, orders, q: int,
              peers: Sequence[str] = PEERS) -> list[Row]:
    rows = []
    for name in peers:
        peer = Peer(name, orders, q)
        t = time.perf_counter()
        inside = len(OCTAVE_SECONDS)
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                model = peer(u, y, fs)
            row = judge.row(name, model, q / fs, time.perf_counter() - t)
            if len(OCTAVE_SECONDS) > inside:
                row.extra["octave_s"] = sum(OCTAVE_SECONDS[inside:])
                row.note = ", ".join(x for x in (f"in Octave {row.extra['octave_s']:.2f} s", row.note) if x)
        except Exception as exc:  # noqa: BLE001 — a peer failing is a result
            row = Row(name, time.perf_counter() - t, note=f"failed: {type(exc).__name__}: {str(exc)[:80]} "
                                                          f"({time.perf_counter() - t:.1f} s)")
        rows.append(row)
    return rows


def run_antid(judge: Judge, u_list: list, y_list: list, fs: float) -> Row:
    t = time.perf_counter()
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            doc = antid_identify(u_list, y_list, fs)
    except Exception as exc:  # noqa: BLE001 — a failure is a result, as for the peers
        return Row("antid", note=f"failed: {type(exc).__name__}: {str(exc)[:80]}")
    seconds = time.perf_counter() - t
    modes = None
    flex = [m for m in doc.modes if m.kind == "flexible" and judge.band[0] <= m.frequency_hz <= judge.band[1]]
    if judge.truth is not None and all(getattr(m, "shape", None) is not None for m in flex):
        # antid's own mode table (its claim), its shapes over the outputs
        modes = Modes(np.array([m.frequency_hz for m in flex]), np.array([m.damping for m in flex]),
                      np.array([np.asarray(m.shape, complex) for m in flex]).reshape(len(flex), -1))
    d = doc.discrete
    return judge.row("antid", (d.A, d.B, d.C, d.D), doc.sample_time_s, seconds, modes)


# --- the cases ------------------------------------------------------------------------------------

def cd_excited_band(u: np.ndarray, y: np.ndarray, fs: float) -> tuple[float, float]:
    """The band every input of the CD player excites (Hz): ``antid.validation.verdict.excited_band``
    of each input, intersected.

    Above it the inputs fall 20 to 90 dB below their peak while the outputs stay coherent with
    them and H1 rises by 40 dB: what relates u and y there is not the arm's response to its
    actuators (a feedback loop would give exactly this), so the FRF error is judged inside it.
    """
    from antid import estimate_frf
    from antid.validation.verdict import excited_band

    bands = [excited_band(estimate_frf(u[:, i], y[:, 0], fs)) for i in range(u.shape[1])]
    return max(b[0] for b in bands), min(b[1] for b in bands)


def bench_cdplayer(sensitivity: bool = False) -> None:
    u, y = load_cdplayer()
    fs = CD_FS
    ne = int(round(ESTIMATION * len(u)))
    frf = h1_matrix([(u, y)], fs, 256)
    lo, hi = cd_excited_band(u, y, fs)
    coherent = frf.coherence >= COHERENT
    excited = ((frf.f >= lo) & (frf.f <= hi))[:, None] & coherent
    judge = Judge(fs, [(u[ne:], y[ne:])], frf.f, frf.H, excited, (0.0, fs / 2), wide_lines=coherent)
    rows = run_peers(judge, u[:ne], y[:ne], fs, CD_ORDERS, 1)
    rows.append(run_antid(judge, [u[:ne]], [y[:ne]], fs))
    for r in rows:
        r.note = ", ".join(x for x in (r.note, f"mean VAF {np.mean(r.vaf):.2f} %" if r.vaf is not None else "") if x)
    print_table(f"CD player arm (DaISy 96-007, 2 x 2, {len(u)} samples): first {ne} estimate, orders "
                f"{CD_ORDERS.start}-{CD_ORDERS.stop - 1}, FRF on {lo:.1f}-{hi:.1f} Hz; README: SLICOT 92.7 % "
                f"(order 8), SIPPY 88.5 %, nfoursid 86.4 %", rows, truth_modes=False)
    if sensitivity:
        print("  held-out mean VAF % (order chosen) over each peer's horizon (None: its default):")
        for name, hs in HORIZONS.items():
            cells = []
            for h in hs:
                peer = Peer(name, CD_ORDERS, 1, h)
                with warnings.catch_warnings():
                    warnings.simplefilter("ignore")
                    res = cdplayer_protocol(peer)
                cells.append(f"{h}: {res.mean_vaf:.2f} ({peer.chosen})")
            print(f"    {name:<12} " + ", ".join(cells))


def _sim_judge(records: list, held_out: list, fs: float, truth) -> Judge:
    frf = h1_matrix(records, fs, 4096)
    band = (frf.f >= truth.band[0]) & (frf.f <= truth.band[1])
    return Judge(fs, held_out, frf.f, truth.frf(frf.f), band[:, None] & (frf.coherence >= COHERENT), truth.band,
                 truth.modes)


def _split(u: np.ndarray, y: np.ndarray) -> tuple[tuple, tuple]:
    ne = int(round(ESTIMATION * len(u)))
    return (u[:ne], y[:ne]), (u[ne:], y[ne:])


def bench_two_axis(variant: str, seconds: float, orders, peers: Sequence[str] = PEERS, seed: int = 1) -> None:
    if variant == "both":
        u, y, fs, truth = make_two_axis_case(seed, "both", seconds)
        tests = [(u, y)]
    else:
        ua, ya, fs, truth = make_two_axis_case(seed, "azimuth", seconds / 2)
        ue, ye, _, _ = make_two_axis_case(seed + 1000, "elevation", seconds / 2)
        tests = [(ua, ya), (ue, ye)]
    est, held = zip(*(_split(u, y) for u, y in tests))
    judge = _sim_judge(list(est), list(held), fs, truth)
    u_cat, y_cat = np.concatenate([u for u, _ in est]), np.concatenate([y for _, y in est])
    rows = run_peers(judge, u_cat, y_cat, fs, orders, SIM_Q, peers)
    rows.append(run_antid(judge, [u for u, _ in est], [y for _, y in est], fs))
    what = ("both commands excited at once" if variant == "both" else
            "two one-axis tests (az, then el) merged: the peers get them concatenated")
    print_table(f"two-axis dsn34-2axis ({what}), seed {seed}, {seconds:.0f} s at {fs:.0f} Hz, "
                f"{len(truth.modes.f)} modes {truth.modes.f.min():.2f}-{truth.modes.f.max():.2f} Hz; "
                f"peers decimated {SIM_Q}x, orders "
                f"{orders.start}-{orders.stop - 1} step {orders.step}", rows, truth_modes=True)


def warm_up() -> None:
    """One untimed antid identification of a small 2 × 2 system, and one SIPPY and nfoursid fit:
    every method's first call pays for its imports (antid's lazy scipy modules, the peers'
    first numba/BLAS calls), which no later call does; Octave starts afresh in every call."""
    import scipy.signal
    rng = np.random.default_rng(0)
    u = rng.standard_normal((6000, 2))
    w, z = 2 * np.pi * 5.0, 0.02                                    # one 5 Hz mode seen by both outputs
    A, B = np.array([[0, 1], [-w * w, -2 * z * w]]), np.array([[0, 0], [w * w, 0.5 * w * w]])
    plant = scipy.signal.cont2discrete((A, B, np.array([[1, 0], [-0.4, 0]]), np.zeros((2, 2))), 0.01)
    y = scipy.signal.dlsim(plant, u)[1] + 1e-3 * rng.standard_normal((6000, 2))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        antid_identify([u], [y], 100.0)
        for name in ("sippy-n4sid", "nfoursid"):
            Peer(name, (2, 4))(u[:2000], y[:2000], 100.0)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true",
                    help=f"the two-axis cases for seed {SIM_SEEDS_QUICK[0]} only, not {SIM_SEEDS} (under ~2 min)")
    ap.add_argument("--sensitivity", action="store_true", help="the CD player protocol over each peer's horizon")
    args = ap.parse_args()
    warm_up()
    bench_cdplayer(args.sensitivity)
    for seed in SIM_SEEDS_QUICK if args.quick else SIM_SEEDS:
        for variant in ("both", "merged"):
            bench_two_axis(variant, SIM_SECONDS, SIM_ORDERS, seed=seed)


if __name__ == "__main__":
    main()
