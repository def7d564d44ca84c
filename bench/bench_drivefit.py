"""Drive-parameter fits: accuracy and time, simulated dsn34 tests and the real benches.

    .venv/bin/python bench/bench_drivefit.py [--duration 300] [--seeds 3]

Simulated: dsn34 with k_g and J_m moved by +-30 % (and mode 1 moved by 5 % in frequency,
33 % in damping), 200 Hz, white noise (Welch H1) and multisine (period-synchronous) at
the rate command, sensor noise and wind; each fit starts from the nominal values.
Printed per case: the fit's wall and CPU time, each parameter's relative error, whether
its 95 % interval holds the truth, and the residual variance s2 (1 = noise level).
Real: the two-mass motor bench (resonance, anti-resonance, J_L/J_M, k/k_t) and EMPS
(M, Fv, Fc, offset, relative force errors) against the published values.
"""
from __future__ import annotations

import argparse
import os
import time
from pathlib import Path

import scipy.io

from antid.analytical.antennas import load_antenna
from antid.identification.drivefit import fit_drive, parameter_values, with_parameters
from antid.identification.frf import estimate_frf
from antid.identification.inverse_dynamics import fit_inverse_dynamics
from antid.identification.twomass import fit_two_mass
from antid.simulate import simulate_test

REALDATA = Path(os.environ.get("ANTID_SHARED", Path(__file__).resolve().parents[2] / "shared")) / "realdata"


def _covers(ci95, value: float) -> bool:
    return bool(ci95) and ci95[0] <= value <= ci95[1]


def simulated(duration: float, seeds: int) -> None:
    nominal = load_antenna("dsn34")
    cases = [
        ("white_noise", {"k_g": 1.3, "J_m": 0.7}, ("k_g", "J_m")),
        ("white_noise", {"k_g": 0.7, "J_m": 1.3}, ("k_g", "J_m")),
        ("multisine", {"k_g": 1.3, "J_m": 0.7, "mode1.frequency_hz": 1.05, "mode1.damping": 4 / 3},
         ("k_g", "J_m", "mode1.frequency_hz", "mode1.damping")),
    ]
    base = parameter_values(nominal)
    for excitation, factors, names in cases:
        truth_cfg = with_parameters(nominal, {k: base[k] * v for k, v in factors.items()})
        truth = parameter_values(truth_cfg)
        for seed in range(seeds):
            test = simulate_test(truth_cfg, duration_s=duration, rate_hz=200.0, seed=seed, excitation=excitation)
            period = test.excitation_period if excitation == "multisine" else None
            frf = estimate_frf(test.signals["rate_cmd"], test.signals["encoder"], 200.0, period=period)
            t, c = time.perf_counter(), time.process_time()
            fit = fit_drive(frf, nominal, names)
            wall, cpu = time.perf_counter() - t, time.process_time() - c
            errs = "  ".join(f"{n} {100 * (fit.params[n].value / truth[n] - 1):+.2f}%"
                             f"{'' if _covers(fit.params[n].ci95, truth[n]) else ' (CI misses)'}" for n in names)
            print(f"{excitation:11s} seed {seed}  fit {wall:5.2f} s wall {cpu:5.2f} s cpu  "
                  f"s2 {fit.fit.s2:5.2f}  {errs}")


def real() -> None:
    d = scipy.io.loadmat(REALDATA / "twomass-motorbench" / "MultisineTypeA.mat")
    frf = estimate_frf(d["iq_adx"].ravel(), d["theta_mx"].ravel(), 2500.0, period=2500)
    keep = (frf.f >= 11) & (frf.f <= 250)
    t = time.perf_counter()
    fit = fit_two_mass(frf.f[keep], frf.H[keep])
    p = fit.params
    print(f"two-mass bench ({time.perf_counter() - t:.2f} s): f_res {p['f_res'].value:.2f} Hz, f_antires "
          f"{p['f_antires'].value:.2f} Hz, J_L/J_M {p['J_L/J_M'].value:.3f}, J_M/k_t {p['J_M'].value:.3e}, "
          f"J_L/k_t {p['J_L'].value:.3e} A s^2/rad, k/k_t {p['k'].value:.1f} A/rad, "
          f"zeta_res {p['zeta_res'].value:.4f}")
    def emps(name):
        m = scipy.io.loadmat(REALDATA / "emps" / name)
        return m["qm"].ravel(), float(m["gtau"].item()) * m["vir"].ravel()
    q, tau = emps("DATA_EMPS.mat")
    t = time.perf_counter()
    fit = fit_inverse_dynamics(q, tau, 1000.0)
    v = fit.values
    print(f"EMPS ({time.perf_counter() - t:.2f} s): M {v['M']:.4f} (95.1089) Fv {v['Fv']:.4f} (203.5034) "
          f"Fc {v['Fc']:.4f} (20.3935) offset {v['offset']:.4f} (-3.1648); relative error "
          f"{100 * fit.relative_error:.2f} % (4.08), "
          f"validation {100 * fit.relative_error_on(*emps('DATA_EMPS_PULSES.mat')):.2f} % (5.98)")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--duration", type=float, default=300.0)
    ap.add_argument("--seeds", type=int, default=3)
    args = ap.parse_args()
    simulated(args.duration, args.seeds)
    if REALDATA.is_dir():
        real()


if __name__ == "__main__":
    main()
