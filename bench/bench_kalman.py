"""Steady-state Kalman fast path against filterpy's per-step loop on the dsn34 model.

Prints the time per sample of both, the projected time for 1 M samples and the ratio
(target: fast path ≥ 50× faster on 1 M samples). The fast path runs the full 1 M samples
(innovations and filtered states); filterpy runs ``--filterpy-steps`` steps (default 20 000)
and is extrapolated linearly — its cost per step is constant — unless ``--filterpy-steps``
is 1000000. Agreement of the two on the common steps is printed too.

    .venv/bin/python bench/bench_kalman.py [--samples 1000000] [--filterpy-steps 20000]
"""
from __future__ import annotations

import argparse
import time

import numpy as np

from antid.analytical.antennas import load_antenna
from antid.analytical.loop import analytical_document
from antid.simulate import simulate_test
from antid.validation.kalman import SteadyStateKalman, filter_filterpy


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--samples", type=int, default=1_000_000)
    ap.add_argument("--filterpy-steps", type=int, default=20_000)
    args = ap.parse_args()
    cfg = load_antenna("dsn34")
    doc = analytical_document(cfg)
    ss = doc.discrete
    test = simulate_test(cfg, excitation="white_noise", duration_s=args.samples / cfg.sample_rate_hz,
                         amplitude=0.05, wind=2000, seed=0)
    u, y = test.signals["rate_cmd"], test.signals["encoder"]
    kf = SteadyStateKalman.design(ss, 1e-4 * ss.B @ ss.B.T, np.array([[1e-12]]))
    print(f"dsn34 rate_cmd -> encoder: {ss.A.shape[0]} states, {len(y)} samples")

    t = time.perf_counter()
    fast = kf.filter(u, y)
    t_fast = time.perf_counter() - t
    m = args.filterpy_steps
    t = time.perf_counter()
    ref, _ = filter_filterpy(kf, u[:m], y[:m])
    t_ref = time.perf_counter() - t
    t_ref_full = t_ref * len(y) / m
    err = max(np.max(np.abs(fast.innovations[:m] - ref.innovations)) / np.max(np.abs(ref.innovations)),
              np.max(np.abs(fast.states[:m] - ref.states)) / np.max(np.abs(ref.states)))
    print(f"fast path (simulate_discrete on the predictor form): {t_fast:.3f} s for {len(y)} samples "
          f"({1e6 * t_fast / len(y):.2f} us/sample)")
    print(f"filterpy KalmanFilter predict/update: {t_ref:.3f} s for {m} steps ({1e6 * t_ref / m:.1f} us/step)"
          f" -> {t_ref_full:.1f} s for {len(y)} samples" + (" (extrapolated linearly)" if m < len(y) else ""))
    print(f"ratio: {t_ref_full / t_fast:.0f}x   max relative difference on {m} steps: {err:.2e}")


if __name__ == "__main__":
    main()
