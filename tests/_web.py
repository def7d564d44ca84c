"""Helpers of the web page's tests: an axis tested three times while its gearbox softens.

``drifted_logs`` simulates three field tests of the reference 34-m azimuth axis (``dsn34``),
a year apart (their log clocks date them), with the gearbox stiffness k_g scaled by
``FACTORS`` (``antid.analytical.study.varied``): the trend must show k_g falling and flag it.
"""
from __future__ import annotations

import copy
import random
from datetime import datetime, timedelta, timezone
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


def browser_page(chromium, viewport=(1400, 950)):
    """A new browser context and page, and the list its script errors go to."""
    context = chromium.new_context(viewport={"width": viewport[0], "height": viewport[1]})
    page = context.new_page()
    errors: list[str] = []
    page.on("pageerror", lambda exc: errors.append(str(exc)))
    # the login form is a 401 document, which the console reports: expected, not an error of the page
    page.on("console", lambda msg: errors.append(msg.text)
            if msg.type == "error" and "status of 401" not in msg.text else None)
    return context, page, errors


def wait_ready(page, timeout_ms: float = 30_000) -> None:
    """Wait until the page's script has drawn it (``body[data-ready]``), not an error."""
    page.wait_for_selector("body[data-ready='1']", timeout=timeout_ms)
    assert page.get_attribute("body", "data-error") is None, page.inner_text("main")


def stored_fleet(store: Path, doc: dict, n: int) -> tuple[str, list[str]]:
    """``n`` models of ``doc``'s shape over 50 antennas x 2 axes, two tests each, values perturbed,
    written to the database of ``store`` as the service stores them; (an axis path, model ids)."""
    from service.db import Database
    from service.tables import LogRow, ModelRow

    db = Database(f"sqlite:///{store / 'antid.sqlite3'}")
    db.migrate()
    rng = random.Random(7)
    ids = []
    t0 = datetime(2024, 1, 1, tzinfo=timezone.utc)
    with db.write() as s:
        s.add(LogRow(id="f" * 32, sha256="f" * 64, size=1, channels=[], duration_s=60.0, meta={}, info={}))
        for k in range(n):
            d = copy.deepcopy(doc)
            d["antenna"], d["axis"] = f"DSS-{k // 4:02d}", ("azimuth", "elevation")[(k // 2) % 2]
            for m in d["modes"]:
                m["frequency_hz"] *= 1 + 0.01 * rng.uniform(-1, 1)
            scale = 1 + 0.05 * rng.uniform(-1, 1)
            d["drive"]["k_g"]["value"] *= scale
            d["drive"]["k_g"]["ci95"] = [x * scale for x in d["drive"]["k_g"]["ci95"]]
            start = int((t0 + timedelta(days=365 * (k % 2))).timestamp() * 1e9)
            d["provenance"]["time_range_ns"] = [start, start + 60 * 10**9]
            ids.append(f"{k:032x}")
            s.add(ModelRow(id=ids[-1], log_id="f" * 32, kind="identified", antenna=d["antenna"], axis=d["axis"],
                           document=d))
    db.dispose()
    return "/axes/DSS-07/elevation", ids


def load_times(chromium, url: str, paths: list[str], token: str, rounds: int = 3,
               shots: Path | None = None) -> dict[str, list[float]]:
    """Per path, the time from navigation to the page drawn (ms, ``window.antidReady``), ``rounds``
    loads each after one to warm the server's caches and the browser's (a control room's second look);
    the fleet's screenshot into ``shots`` if given."""
    context, page, errors = browser_page(chromium)
    page.goto(url + "/login")
    page.fill("input[name=token]", token)
    page.click("button[type=submit]")
    wait_ready(page)
    out = {}
    for path in paths:
        times = []
        for _ in range(rounds + 1):
            page.goto(url + path, wait_until="commit")
            wait_ready(page)
            times.append(page.evaluate("window.antidReady"))
        out[path] = times[1:]
        if shots is not None and path == "/":
            page.screenshot(path=shots / "web-fleet-many.png", full_page=False)
    # the stored models have no log bytes and no design: their overlays' 404s are expected
    assert not [e for e in errors if "status of 404" not in e], errors
    context.close()
    return out
