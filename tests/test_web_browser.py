"""The page in a real headless Chromium (Debian's ``chromium``, driven by Playwright), against a real
``antid serve`` with a token (issue 21, "Done when").

The walk: the login form (401), sign in, upload a log by the page, watch its identification job
reach done, open the model and read a mode's frequency off the page (equal to the JSON's), see the
trend of three tests of one axis whose gearbox softened (k_g flagged, its values the JSON's),
compare two models, filter the fleet, sign out. A second server holds 200 stored models: each page
must be drawn within ``LOAD_BUDGET_MS`` of the navigation (the best of three loads after a warm-up:
the default run shares its two cores with other tests). Screenshots of each page go to
``$ANTID_SCREENSHOTS`` or a folder of the test run (never into git).

Without chromium the tests are skipped locally (with the reason) and fail in CI (``CI`` set),
where ``.ci/run`` installs it.
"""
from __future__ import annotations

import os
import random
import shutil
import statistics
from datetime import datetime, timedelta, timezone
from pathlib import Path

import httpx
import pytest
from _service_server import Server, wait_job
from _web import FACTORS, drifted_logs

pytestmark = [pytest.mark.timeout(600)]

TOKEN = "browser-token"
LOAD_BUDGET_MS = 300.0
N_MODELS = 200


def _need(what: str) -> None:
    if os.environ.get("CI"):
        pytest.fail(f"CI is set but {what} (.ci/run installs it)")
    pytest.skip(what)


@pytest.fixture(scope="module")
def chromium():
    path = shutil.which("chromium")
    if path is None:
        _need("no chromium on PATH: apt-get install chromium")
    try:
        from playwright.sync_api import sync_playwright
    except ImportError:
        _need("playwright is not installed: pip install -e '.[dev]'")
    with sync_playwright() as p:
        browser = p.chromium.launch(executable_path=path, args=["--no-sandbox", "--disable-dev-shm-usage"])
        yield browser
        browser.close()


@pytest.fixture(scope="module")
def shots(tmp_path_factory) -> Path:
    folder = Path(os.environ["ANTID_SCREENSHOTS"]) if os.environ.get("ANTID_SCREENSHOTS") else \
        tmp_path_factory.mktemp("screenshots")
    folder.mkdir(parents=True, exist_ok=True)
    return folder


@pytest.fixture(scope="module")
def server(tmp_path_factory):
    srv = Server(tmp_path_factory.mktemp("web-e2e") / "store", token=TOKEN, workers=2).start()
    try:
        yield srv
    finally:
        srv.stop()


def _page(chromium, viewport=(1400, 950)):
    context = chromium.new_context(viewport={"width": viewport[0], "height": viewport[1]})
    page = context.new_page()
    errors: list[str] = []
    page.on("pageerror", lambda exc: errors.append(str(exc)))
    # the login form is a 401 document, which the console reports: expected, not an error of the page
    page.on("console", lambda msg: errors.append(msg.text)
            if msg.type == "error" and "status of 401" not in msg.text else None)
    return context, page, errors


def _ready(page, timeout_ms: float = 30_000) -> None:
    page.wait_for_selector("body[data-ready='1']", timeout=timeout_ms)
    assert page.get_attribute("body", "data-error") is None, page.inner_text("main")


def test_the_page_end_to_end(chromium, server, shots, tmp_path):
    logs = drifted_logs(tmp_path)
    api = server.client()
    context, page, errors = _page(chromium)
    url = server.url

    # without the token: the login form, 401; the API too
    r = page.goto(url + "/")
    assert r.status == 401 and page.is_visible("input[name=token]")
    assert httpx.get(url + "/v1/antennas").status_code == 401
    page.screenshot(path=shots / "web-login.png")
    page.fill("input[name=token]", "wrong")
    page.click("button[type=submit]")
    assert "not the token" in page.inner_text("form")
    page.fill("input[name=token]", TOKEN)
    page.click("button[type=submit]")
    _ready(page)
    assert page.url == url + "/"
    cookie = next(c for c in context.cookies() if c["name"] == "antid_session")
    assert cookie["httpOnly"] and cookie["sameSite"] == "Strict" and TOKEN not in cookie["value"]

    # upload the first test by the page, identify it against the design, watch the job
    page.click("nav a[data-nav=logs]")
    _ready(page)
    page.set_input_files("#log-file", str(logs[0]))
    page.wait_for_selector("#log-summary")
    log_id = page.get_attribute("#log-summary", "data-log")
    assert api.get(f"/v1/logs/{log_id}").json()["sha256"] == __import__("hashlib").sha256(
        logs[0].read_bytes()).hexdigest()
    assert page.input_value("#identify-input") == "/az/rate_cmd"
    assert page.input_value("#identify-output") == "/az/encoder"
    page.select_option("#identify-drive", "dsn34")
    page.click("#identify-start")
    states = set()
    for _ in range(600):
        states.add(page.inner_text("#job-state"))
        if page.get_attribute("body", "data-job"):
            break
        page.wait_for_timeout(100)
    assert page.get_attribute("body", "data-job") == "done", page.inner_text("#jobs")
    assert "done" in states and page.get_attribute("#job-progress", "value") == "1"
    page.screenshot(path=shots / "web-logs.png", full_page=True)

    # the model: a mode's frequency read off the page is the JSON's
    page.click("#open-model")
    _ready(page)
    page.wait_for_selector("body[data-overlays='1']", timeout=30_000)
    model_id = page.url.rsplit("/", 1)[1]
    doc = api.get(f"/v1/models/{model_id}").json()
    flexible = [m for m in doc["modes"] if m["kind"] == "flexible"]
    cells = page.query_selector_all("#modes td.mode-frequency")
    assert len(cells) == len(doc["modes"])
    k = next(i for i, m in enumerate(doc["modes"]) if m["kind"] == "flexible")
    assert cells[k].inner_text() == f"{flexible[0]['frequency_hz']:.4f}"
    assert float(cells[k].get_attribute("data-value")) == flexible[0]["frequency_hz"]
    assert page.inner_text("#drive tr[data-param=k_g] td.num") == page.evaluate(
        "(v) => fmt(v, 5)", doc["drive"]["k_g"]["value"])
    status = page.inner_text("#overlays")
    assert "analytical: design dsn34" in status and "measured: H1" in status
    assert len(page.query_selector_all("#bode .uplot")) == 2          # magnitude and phase
    legend = page.inner_text("#bode .bode-mag .u-legend")
    assert "model" in legend and "analytical" in legend and "measured" in legend
    assert page.get_attribute("#download", "href") == f"/v1/models/{model_id}"
    page.screenshot(path=shots / "web-model.png", full_page=True)

    # two more tests of the axis, a year apart each, the gearbox softer: through the API
    models = [model_id]
    for path in logs[1:]:
        lid = api.post("/v1/logs", content=path.read_bytes(),
                       headers={"content-type": "application/octet-stream"}).json()["id"]
        job = wait_job(api, api.post(f"/v1/logs/{lid}/identify", json={"drive": "dsn34"}).json()["job"])[-1]
        assert job["state"] == "done", job
        models.append(job["model"])

    # the trend: k_g falls, both steps flagged; the page's values are the JSON's
    page.goto(url + "/")
    _ready(page)
    page.click("#fleet a[href='/axes/dsn34/azimuth']")
    _ready(page)
    trend = api.get("/v1/antennas/dsn34/axes/azimuth/trend").json()
    k_g = next(p for p in trend["parameters"] if p["name"] == "k_g")
    assert [p["model"] for p in k_g["points"]] == models
    card = page.query_selector("#trend .chart[data-param=k_g]")
    assert "flagged" in card.get_attribute("class") and "2 flagged changes" in card.inner_text()
    shown = [float(td.get_attribute("data-value")) for td in card.query_selector_all("td[data-value]")]
    assert shown == [p["value"] for p in k_g["points"]]
    assert shown == sorted(shown, reverse=True) and shown[-1] / shown[0] == pytest.approx(FACTORS[-1], rel=0.03)
    assert page.get_attribute("#flags li[data-param=k_g]", "data-changes") == "2"
    page.screenshot(path=shots / "web-trend.png", full_page=True)

    # compare the first and the last test: the modes matched, differences B - A
    page.click("text=compare first and latest")
    _ready(page)
    cmp = api.get("/v1/compare", params={"a": models[0], "b": models[-1]}).json()
    rows = page.query_selector_all("#compare-modes tbody tr")
    assert len(rows) == len(cmp["modes"])
    both = [i for i, r in enumerate(cmp["modes"]) if r["a"] and r["b"]]
    assert both
    i = both[0]
    assert rows[i].query_selector(".delta-hz").inner_text() == f"{cmp['modes'][i]['delta_hz']:+.4f}"
    assert len(page.query_selector_all("#compare-bode .uplot")) == 2
    assert "k_g" in page.inner_text("#compare-drive")
    page.screenshot(path=shots / "web-compare.png", full_page=True)
    # a model against its design
    page.goto(url + f"/compare?a={models[-1]}&b=design:dsn34")
    _ready(page)
    assert "design dsn34" in page.inner_text("main")

    # the fleet, filtered
    page.goto(url + "/")
    _ready(page)
    page.fill("#fleet-filter", "dsn34")
    assert len(page.query_selector_all("#fleet tbody tr:not([hidden])")) == 1
    assert "k_g" in page.inner_text("#fleet tbody tr:not([hidden])")
    page.screenshot(path=shots / "web-fleet.png", full_page=True)
    page.fill("#fleet-filter", "no-such-antenna")
    assert len(page.query_selector_all("#fleet tbody tr:not([hidden])")) == 0

    # sign out: the login form again
    page.fill("#fleet-filter", "")
    page.click("#logout button")
    assert page.is_visible("input[name=token]")
    assert page.goto(url + "/").status == 401
    assert not errors, errors
    context.close()


def _stored_fleet(store: Path, doc: dict, n: int) -> tuple[str, list[str]]:
    """``n`` models of ``doc``'s shape over 50 antennas x 2 axes, two tests each, values perturbed,
    written to the database of ``store`` as the service stores them; (an axis path, model ids)."""
    import copy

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
            d["drive"]["k_g"]["value"] *= 1 + 0.05 * rng.uniform(-1, 1)
            start = int((t0 + timedelta(days=365 * (k % 2))).timestamp() * 1e9)
            d["provenance"]["time_range_ns"] = [start, start + 60 * 10**9]
            ids.append(f"{k:032x}")
            s.add(ModelRow(id=ids[-1], log_id="f" * 32, kind="identified", antenna=d["antenna"], axis=d["axis"],
                           document=d))
    db.dispose()
    return "/axes/DSS-07/elevation", ids


def load_times(chromium, url: str, paths: list[str], rounds: int = 3) -> dict[str, list[float]]:
    """Per path, the time from navigation to the page drawn (ms, ``window.antidReady``), ``rounds``
    loads each after one to warm the server's caches and the browser's (a control room's second look)."""
    context, page, errors = _page(chromium)
    page.goto(url + "/login")
    page.fill("input[name=token]", TOKEN)
    page.click("button[type=submit]")
    _ready(page)
    out = {}
    for path in paths:
        times = []
        for _ in range(rounds + 1):
            page.goto(url + path, wait_until="commit")
            _ready(page)
            times.append(page.evaluate("window.antidReady"))
        out[path] = times[1:]
    # the stored models have no log bytes and no design: their overlays' 404s are expected
    assert not [e for e in errors if "status of 404" not in e], errors
    context.close()
    return out


def test_pages_load_within_the_budget_with_200_models(chromium, shots, tmp_path):
    from antid import load_antenna
    from antid.identification.pipeline import identify_logs

    doc = identify_logs([str(drifted_logs(tmp_path, factors=(1.0,), years=(2024,))[0])],
                        drive=load_antenna("dsn34")).model.to_dict()
    store = tmp_path / "store"
    store.mkdir()
    axis, ids = _stored_fleet(store, doc, N_MODELS)
    srv = Server(store, token=TOKEN, workers=1).start()
    try:
        with srv.client() as c:
            assert len(c.get("/v1/models", params={"limit": 1000}).json()) == N_MODELS
        paths = ["/", axis, f"/models/{ids[-1]}", f"/compare?a={ids[0]}&b={ids[1]}", "/logs"]
        times = load_times(chromium, srv.url, paths)
    finally:
        srv.stop()
    # the best of the rounds: the page's own cost, not the other tests' load on the shared cores
    best = {p: min(t) for p, t in times.items()}
    print("page load with", N_MODELS, "models (best / median ms):",
          {p: (round(best[p]), round(statistics.median(t))) for p, t in times.items()})
    slow = {p: v for p, v in best.items() if v > LOAD_BUDGET_MS}
    assert not slow, f"pages over {LOAD_BUDGET_MS} ms: {slow} (all: {times})"
