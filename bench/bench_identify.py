"""antid identify side by side with nfoursid, SIPPY and sdypy-EMA's LSCF on simulated field tests.

    .venv/bin/python bench/bench_identify.py [--quick] [--scale]

Cases: dsn34 and dsn70, white noise / chirp / multisine, 300 s at 200 Hz, the simulator's
sensor noise and a 150 N·m wind gust (see tests/test_identify.py for why not the default).
Every peer is used as its documentation says and is given a fair chance: the data decimated
to 200/6 ≈ 33 Hz (as design.md found they need), and the order either given (``-oracle``: the
loop's true state count; ``antid-oracle``: antid given its true number of modes in the band;
``antid-oracle-all``: that, estimated on all the data with nothing held out, the job of one
SIPPY run),
or chosen by the peer's own documented criterion (``sippy-ic``: SIPPY's ``SS_orders`` with
``IC="BIC"``), or chosen as a user must (``-scan``: orders 2–40, the best fit to the measured
FRF; the time is the whole scan, as antid's includes its own order selection), and for
sdypy-EMA an H1 FRF over 0.1–15 Hz, LSCF to order 40 and oracle pole picking (the
highest-order pole nearest each true mode: the best it can do). antid gets the raw log.
Printed per case and method: true modes (oscillatory, ζ < 0.3, 0.1–15 Hz) found within
1 % / 30 %, worst frequency and damping error over them, median |dB| FRF error against the
true discrete response on 0.1–15 Hz, wall time (untraced; the best of up to 5 runs while they
take under 3 s in all; what an oracle is given is worked out before, untimed) and peak traced
memory (a further run under tracemalloc).
Then, per case, a paired timing against SIPPY given the order (the one peer near antid's
times): each round times the four in turn, and SIPPY's time over antid's is summarised over the
rounds (``paired``), a ratio that machine drift between the table's runs does not bias.
``--scale``: identify on 1 kHz × 1 h (3.6 M samples), wall time and peak memory.
"""
from __future__ import annotations

import argparse
import contextlib
import io
import sys
import time
import tracemalloc
import warnings
from dataclasses import dataclass
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from antid.analytical.antennas import load_antenna  # noqa: E402
from antid.analytical.loop import oscillatory_modes, rate_to_encoder  # noqa: E402
from antid.analytical.modal import discretize  # noqa: E402
from antid.identification.frf import estimate_frf  # noqa: E402
from antid.identification.pipeline import identify  # noqa: E402
from antid.identification.subspace import prepare  # noqa: E402
from antid.lti import (
    StateSpaceMatrices,  # noqa: E402
    continuous_poles,  # noqa: E402
)
from antid.simulate import simulate_test  # noqa: E402
from fieldlogs import Recording  # noqa: E402

WIND = 150.0
FS = 200.0
Q = 6
F = np.linspace(0.1, 15, 600)
RUNS, RUNS_BUDGET_S = 5, 3.0     # timing: the best of up to RUNS runs while they take under RUNS_BUDGET_S
PAIRED_ROUNDS = 11   # rounds of the paired timing against SIPPY given the order (``paired``)
PAIRED_SETTLE_S = 0.3   # idle before each paired run: a multi-threaded BLAS run's threads spin on after it
PAIRED = ("antid", "antid-oracle", "antid-oracle-all", "sippy-oracle")


def true_modes(cfg):
    """The loop's lightly damped modes (f, zeta) in 0.1-15 Hz: what identification must find."""
    modes = oscillatory_modes(rate_to_encoder(cfg).poles(), 15.0)
    return [(m.frequency_hz, m.damping) for m in modes if m.frequency_hz > 0.1 and m.damping < 0.3]


@dataclass(frozen=True)
class Truth:
    """What an oracle method is given, worked out once per case outside the timed runs (building
    the loop model takes ~30 ms, which no method should be charged)."""

    states: int          # the loop's state count (the peers' order)
    oscillatory: int     # its oscillatory pole pairs below 15 Hz (antid's order: modes)
    modes: list          # true_modes

    @classmethod
    def of(cls, cfg) -> "Truth":
        loop = rate_to_encoder(cfg)
        return cls(loop.nstates, len(oscillatory_modes(loop.poles(), 15.0)), true_modes(cfg))


def score(modes, truth):
    """(found, worst |df|/f, worst |dz|/z) over the true modes, nearest identified mode each."""
    found, wf, wz = 0, 0.0, 0.0
    for f0, z0 in truth:
        if not modes:
            return 0, np.inf, np.inf
        f, z = min(modes, key=lambda m: abs(m[0] - f0))
        ef, ez = abs(f - f0) / f0, abs(z - z0) / z0
        found += ef <= 0.01 and ez <= 0.3
        wf, wz = max(wf, ef), max(wz, ez)
    return found, wf, wz


def modes_of(A, dt):
    modes = oscillatory_modes(continuous_poles(np.linalg.eigvals(A), dt))
    return [(m.frequency_hz, m.damping) for m in modes]


def frf_err(H, Ht):
    return float(np.median(np.abs(20 * np.log10(np.abs(H / Ht)))))


def run_antid(u, y, truth, meta, **options):
    rec = Recording("<memory>", FS, 0, {"u": u, "y": y}, [(0, len(u))], meta)
    doc = identify([rec], "u", "y", **options).model
    return [(m.frequency_hz, m.damping) for m in doc.modes if m.kind == "flexible"], doc.frequency_response(F)


def run_antid_oracle(u, y, truth, meta):
    # given the true order as the -oracle peers are: antid's order counts the loop's oscillatory
    # pole pairs in its fitted band (the 5 lightly damped modes and the velocity loop's
    # heavily damped pair, ζ ≈ 0.5); the rest of its run (held-out check, CIs) is unchanged
    return run_antid(u, y, truth, meta, order=truth.oscillatory)


def run_antid_oracle_all(u, y, truth, meta):
    # the job one SIPPY run does: the true order given, one estimate on all the data, nothing held
    # out (``antid identify --order N --holdout none``: no held-out choice, no validation section)
    return run_antid(u, y, truth, meta, order=truth.oscillatory, holdout=None)


def _decimated(u, y):
    # the peers get u -> y decimated (they have no integrator handling of their own)
    (ud, yd), = prepare([(u, y)], Q, integrators=0)
    return ud, yd, Q / FS


ORDERS = range(2, 41, 2)


def _pick_order(models, u, y):
    """The peer's order as a user without the truth would choose it: the model (A, B, C, D, dt)
    whose response best matches the measured H1 FRF (median |dB| over 0.1-15 Hz)."""
    frf = estimate_frf(u, y, FS)
    keep = (frf.f >= 0.1) & (frf.f <= 15)
    best = min(models, key=lambda m: frf_err(StateSpaceMatrices(*m[:4]).frequency_response(frf.f[keep], m[4]),
                                             frf.H[keep]))
    return best


def _result(m):
    A, B, C, D, dt = m
    return modes_of(A, dt), StateSpaceMatrices(A, B, C, D).frequency_response(F, dt)


def _sippy(ud, yd, dt, **order):
    from sippy_unipi import system_identification
    with contextlib.redirect_stdout(io.StringIO()):     # its warnings and "suggested order" lines
        m = system_identification(yd, ud, "N4SID", SS_f=30, SS_p=30, tsample=dt, **order)
    return m.A, m.B, m.C, m.D, dt


def run_sippy(u, y, truth, meta):
    ud, yd, dt = _decimated(u, y)
    return _result(_sippy(ud, yd, dt, SS_fixed_order=truth.states))


def run_sippy_ic(u, y, truth, meta):
    # SIPPY's own automatic order selection, as its documentation shows: orders 2-40 by BIC
    ud, yd, dt = _decimated(u, y)
    return _result(_sippy(ud, yd, dt, SS_orders=[2, 40], IC="BIC"))


def run_sippy_scan(u, y, truth, meta):
    ud, yd, dt = _decimated(u, y)
    return _result(_pick_order([_sippy(ud, yd, dt, SS_fixed_order=n) for n in ORDERS], u, y))


def _nfoursid(ud, yd, orders):
    import pandas as pd
    from nfoursid.nfoursid import NFourSID
    sid = NFourSID(pd.DataFrame({"u": ud, "y": yd}), output_columns=["y"], input_columns=["u"],
                   num_block_rows=max(max(orders) + 2, 20))
    sid.subspace_identification()
    out = []
    for n in orders:
        ss, _ = sid.system_identification(rank=n)
        out.append((ss.a, ss.b, ss.c, ss.d))
    return out


def run_nfoursid(u, y, truth, meta):
    ud, yd, dt = _decimated(u, y)
    return _result((*_nfoursid(ud, yd, [truth.states])[0], dt))


def run_nfoursid_scan(u, y, truth, meta):
    ud, yd, dt = _decimated(u, y)
    return _result(_pick_order([(*m, dt) for m in _nfoursid(ud, yd, list(ORDERS))], u, y))


def run_lscf(u, y, truth, meta):
    from sdypy import EMA
    frf = estimate_frf(u, y, FS)
    m = EMA.Model(frf=frf.H[None, :], freq=frf.f, lower=0.1, upper=15, pol_order_high=40, frf_form="receptance")
    m.get_poles(method="lscf", show_progress=False)
    # oracle pole picking at the highest order: the nearest pole to each true mode. (sdypy's
    # select_closest_poles returned all-zero frequencies here: its stabilisation test finds no
    # stable pole on this FRF.)
    top = len(m.all_poles) - 1
    ind = [[top, int(np.argmin(np.abs(m.pole_freq[top] - f) + 1e3 * (m.pole_xi[top] <= 0)))]
           for f, _ in truth.modes]
    m.pole_ind = np.array(ind)
    m.nat_freq = np.array([m.pole_freq[top][j] for _, j in ind])
    m.nat_xi = np.array([m.pole_xi[top][j] for _, j in ind])
    m.get_constants(method="lsfd", whose_poles="own")
    H = np.interp(F, m.freq, m.H[0].real) + 1j * np.interp(F, m.freq, m.H[0].imag)
    return list(zip(m.nat_freq, m.nat_xi)), H


# "-oracle": given the true order (the peers: the loop's state count; antid: its mode count);
# "-ic": SIPPY's own order selection (information criterion over orders 2..40, as its
# documentation shows); "-scan": orders 2..40, the one whose response fits the measured FRF
# best kept — what a user without the truth has to do, and what antid does automatically (its
# time includes its order selection, held-out check and CIs).
METHODS = {"antid": run_antid, "antid-oracle": run_antid_oracle, "antid-oracle-all": run_antid_oracle_all,
           "sippy-oracle": run_sippy, "sippy-ic": run_sippy_ic,
           "sippy-scan": run_sippy_scan, "nfoursid-oracle": run_nfoursid, "nfoursid-scan": run_nfoursid_scan,
           "sdypy-lscf": run_lscf}


def bench_case(name, excitation, seed=5):
    cfg = load_antenna(name)
    test = simulate_test(cfg, excitation=excitation, duration_s=300, rate_hz=FS, seed=seed, wind=WIND)
    u, y = test.signals["rate_cmd"], test.signals["encoder"]
    truth = Truth.of(cfg)
    Ht = discretize(rate_to_encoder(cfg), 1 / FS)(np.exp(2j * np.pi * F / FS))
    print(f"\n{name} {excitation}: {len(truth.modes)} true modes "
          + ", ".join(f"{f:.3f}/{z:.3f}" for f, z in truth.modes))
    print(f"  {'method':<16} {'found':>5} {'worst df %':>10} {'worst dz %':>10} {'FRF dB':>8} {'time s':>7} "
          f"{'peak MB':>8}")
    for mname, fn in METHODS.items():
        # Timed without tracemalloc (its per-allocation cost would penalise Python-heavy code
        # unevenly), then run again under tracemalloc for the peak memory.
        t = time.perf_counter()
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                # best of up to RUNS runs (as timeit), for every method alike: a run shorter than
                # a second is at the mercy of the machine's other work
                dt = np.inf
                for _ in range(RUNS):
                    t0 = time.perf_counter()
                    modes, H = fn(u, y, truth, test.metadata)
                    dt = min(dt, time.perf_counter() - t0)
                    if time.perf_counter() - t > RUNS_BUDGET_S:
                        break
                tracemalloc.start()
                fn(u, y, truth, test.metadata)
                peak = tracemalloc.get_traced_memory()[1] / 2 ** 20
                tracemalloc.stop()
            found, wf, wz = score(modes, truth.modes)
            print(f"  {mname:<16} {found:>3}/{len(truth.modes)} {100 * wf:>10.2f} {100 * wz:>10.1f} "
                  f"{frf_err(H, Ht):>8.2f} {dt:>7.2f} {peak:>8.0f}")
        except Exception as exc:  # a peer failing is a result
            tracemalloc.stop()
            print(f"  {mname:<16} failed: {type(exc).__name__}: {str(exc)[:60]} ({time.perf_counter() - t:.1f} s)")
        sys.stdout.flush()
    paired(u, y, truth, test.metadata)


def paired(u, y, truth, meta, rounds: int = PAIRED_ROUNDS) -> None:
    """antid's runs and SIPPY's given the order (the one peer as fast), timed in turn within each
    round, the order rotated round by round: the machine's drift over a case's minutes (±30 %
    here) then hits both alike, where the table's best-of-5 times are taken minutes apart. Each
    run starts after PAIRED_SETTLE_S idle, as a user's single run would: OpenBLAS's threads spin
    on after a multi-threaded call (SIPPY's run left 0.24 s of CPU burnt in the next 0.3 s), and
    straight after it antid's median dsn34 chirp run took 261 ms, 200 ms after the idle (SIPPY's
    252 → 201 ms). Prints SIPPY's time over antid's per round: the median, the range, and the
    rounds antid won."""
    times: dict[str, list[float]] = {n: [] for n in PAIRED}
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        for k in range(rounds):
            for n in PAIRED[k % len(PAIRED):] + PAIRED[:k % len(PAIRED)]:
                time.sleep(PAIRED_SETTLE_S)
                t = time.perf_counter()
                METHODS[n](u, y, truth, meta)
                times[n].append(time.perf_counter() - t)
    s = np.array(times["sippy-oracle"])
    for n in PAIRED[:-1]:
        r = s / np.array(times[n])
        print(f"  paired, sippy-oracle time / {n + ' time:':<22} median {np.median(r):.2f}, "
              f"range {r.min():.2f}-{r.max():.2f}, {n} faster in {int(np.sum(r > 1))} of {rounds} rounds")


def bench_scale():
    cfg = load_antenna("dsn34")
    fs = 1000.0
    t = time.perf_counter()
    test = simulate_test(cfg, excitation="white_noise", duration_s=3600, rate_hz=fs, seed=1, wind=WIND)
    print(f"\nscale: simulated 1 kHz x 1 h ({test.n_samples} samples) in {time.perf_counter() - t:.1f} s")
    rec = Recording("<memory>", fs, 0, {"u": test.signals["rate_cmd"], "y": test.signals["encoder"]},
                    [(0, test.n_samples)], test.metadata)
    del test
    tracemalloc.start()
    t = time.perf_counter()
    doc = identify([rec], "u", "y").model
    dt = time.perf_counter() - t
    peak = tracemalloc.get_traced_memory()[1] / 2 ** 20
    tracemalloc.stop()
    truth = true_modes(cfg)
    found, wf, wz = score([(m.frequency_hz, m.damping) for m in doc.modes if m.kind == "flexible"], truth)
    Ht = discretize(rate_to_encoder(cfg), 1 / fs)(np.exp(2j * np.pi * F / fs))
    print(f"scale: identify {dt:.1f} s, peak traced memory {peak:.0f} MB (input arrays {2 * 3.6e6 * 8 / 2**20:.0f} MB "
          f"not counted); modes {found}/{len(truth)}, worst df {100 * wf:.3f} %, dz {100 * wz:.1f} %, "
          f"FRF {frf_err(doc.frequency_response(F), Ht):.3f} dB")


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--quick", action="store_true", help="dsn34 white noise only")
    ap.add_argument("--scale", action="store_true", help="also the 1 kHz x 1 h scale run")
    args = ap.parse_args()
    cases = [("dsn34", "white_noise")] if args.quick else [
        (a, e) for a in ("dsn34", "dsn70") for e in ("white_noise", "chirp", "multisine")]
    for a, e in cases:
        bench_case(a, e)
    if args.scale:
        bench_scale()


if __name__ == "__main__":
    main()
