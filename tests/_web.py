"""Helpers of the web page's tests: an axis tested three times while its gearbox softens.

``drifted_logs`` simulates three field tests of the reference 34-m azimuth axis (``dsn34``),
a year apart (their log clocks date them), with the gearbox stiffness k_g scaled by
``FACTORS`` (``antid.analytical.study.varied``): the trend must show k_g falling and flag it.
"""
from __future__ import annotations

from datetime import datetime, timezone
from pathlib import Path

FACTORS = (1.0, 0.85, 0.7)
YEARS = (2024, 2025, 2026)
DURATION_S = 60.0


def t0_ns(year: int) -> int:
    """The log clock of a test made on 1 March of ``year`` (UTC)."""
    return int(datetime(year, 3, 1, tzinfo=timezone.utc).timestamp()) * 10**9



def drifted_logs(folder: Path, factors=FACTORS, years=YEARS, duration_s: float = DURATION_S) -> list[Path]:
    """Simulated tests of ``dsn34`` with k_g × ``factors``, dated ``years``; their paths."""
    from antid import load_antenna, simulate_test
    from antid.analytical.study import varied
    from antid.simulate import write_test

    cfg = load_antenna("dsn34")
    paths = []
    for k, (factor, year) in enumerate(zip(factors, years)):
        test = simulate_test(varied(cfg, "k_g", factor), duration_s=duration_s, seed=10 + k,
                             t0_ns=t0_ns(year))
        path = Path(folder) / f"dsn34-az-{year}.mcap"
        write_test(test, path)
        paths.append(path)
    return paths
