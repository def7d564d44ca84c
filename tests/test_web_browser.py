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
import shutil
import statistics
from pathlib import Path

import httpx
import pytest
from _service_server import Server, wait_job
from _web import FACTORS, browser_page, drifted_logs, load_times, stored_fleet, wait_ready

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


def test_the_page_end_to_end(chromium, server, shots, tmp_path):
    logs = drifted_logs(tmp_path)
    api = server.client()
    context, page, errors = browser_page(chromium)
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
    wait_ready(page)
    assert page.url == url + "/"
    cookie = next(c for c in context.cookies() if c["name"] == "antid_session")
    assert cookie["httpOnly"] and cookie["sameSite"] == "Strict" and TOKEN not in cookie["value"]

    # upload the first test by the page, identify it against the design, watch the job
    page.click("nav a[data-nav=logs]")
    wait_ready(page)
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
    # the state shown once the page says done (the poll that ends sets both at once: the loop
    # above may have read the state just before it)
    states.add(page.inner_text("#job-state"))
    assert page.get_attribute("body", "data-job") == "done", page.inner_text("#jobs")
    assert "done" in states and page.get_attribute("#job-progress", "value") == "1"
    page.screenshot(path=shots / "web-logs.png", full_page=True)

    # the model: a mode's frequency read off the page is the JSON's
    page.click("#open-model")
    wait_ready(page)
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
    # (both at once: the server's two workers run them side by side)
    jobs = []
    for path in logs[1:]:
        lid = api.post("/v1/logs", content=path.read_bytes(),
                       headers={"content-type": "application/octet-stream"}).json()["id"]
        jobs.append(api.post(f"/v1/logs/{lid}/identify", json={"drive": "dsn34"}).json()["job"])
    models = [model_id]
    for job_id in jobs:
        job = wait_job(api, job_id)[-1]
        assert job["state"] == "done", job
        models.append(job["model"])

    # the trend: k_g falls, both steps flagged; the page's values are the JSON's
    page.goto(url + "/")
    wait_ready(page)
    page.click("#fleet a[href='/axes/dsn34/azimuth']")
    wait_ready(page)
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
    wait_ready(page)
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
    wait_ready(page)
    assert "design dsn34" in page.inner_text("main")

    # the fleet, filtered
    page.goto(url + "/")
    wait_ready(page)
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


@pytest.mark.slow   # a timed check; bench/bench_web.py prints the figures
def test_pages_load_within_the_budget_with_200_models(chromium, shots, tmp_path):
    from antid import load_antenna
    from antid.identification.pipeline import identify_logs

    doc = identify_logs([str(drifted_logs(tmp_path, factors=(1.0,), years=(2024,))[0])],
                        drive=load_antenna("dsn34")).model.to_dict()
    store = tmp_path / "store"
    store.mkdir()
    axis, ids = stored_fleet(store, doc, N_MODELS)
    srv = Server(store, token=TOKEN, workers=1).start()
    try:
        with srv.client() as c:
            assert len(c.get("/v1/models", params={"limit": 1000}).json()) == N_MODELS
        paths = ["/", axis, f"/models/{ids[-1]}", f"/compare?a={ids[0]}&b={ids[1]}", "/logs"]
        times = load_times(chromium, srv.url, paths, TOKEN, shots=shots)
    finally:
        srv.stop()
    # the best of the rounds: the page's own cost, not the other tests' load on the shared cores
    best = {p: min(t) for p, t in times.items()}
    print("page load with", N_MODELS, "models (best / median ms):",
          {p: (round(best[p]), round(statistics.median(t))) for p, t in times.items()})
    slow = {p: v for p, v in best.items() if v > LOAD_BUDGET_MS}
    assert not slow, f"pages over {LOAD_BUDGET_MS} ms: {slow} (all: {times})"


@pytest.mark.slow   # 19 s: a 2 x 2 job to done, then the page; the walk of test_the_page_end_to_end stays default
def test_a_two_by_two_model_on_the_page(chromium, shots, tmp_path):
    # a two-axis test, both axes excited: identified by the page's form with both inputs and
    # outputs (the log's metadata preselects them), the model drawn as its 2 x 2 matrix
    import math

    from antid import load_antenna, simulate_test
    from antid.simulate import write_test

    inputs, outputs = ["/az/rate_cmd", "/el/rate_cmd"], ["/az/encoder", "/el/encoder"]
    log = tmp_path / "dsn34-2axis.mcap"
    write_test(simulate_test(load_antenna("dsn34-2axis"), excite="both", duration_s=60.0, seed=3), log)
    srv = Server(tmp_path / "store", token=TOKEN, workers=1).start()
    try:
        api = srv.client()
        context, page, errors = browser_page(chromium)
        page.goto(srv.url + "/login")
        page.fill("input[name=token]", TOKEN)
        page.click("button[type=submit]")
        wait_ready(page)
        page.goto(srv.url + "/logs")
        wait_ready(page)
        page.set_input_files("#log-file", str(log))
        page.wait_for_selector("#log-summary")
        chosen = "(s) => [...s.selectedOptions].map((o) => o.value)"
        assert page.eval_on_selector("#identify-input", chosen) == inputs
        assert page.eval_on_selector("#identify-output", chosen) == outputs
        page.select_option("#identify-output", outputs)   # as a user would pick them
        page.click("#identify-start")
        for _ in range(1200):
            if page.get_attribute("body", "data-job") or page.inner_text("#identify .error"):
                break
            page.wait_for_timeout(100)
        assert page.get_attribute("body", "data-job") == "done", page.inner_text("#selected")
        job = api.get(f"/v1/jobs/{page.get_attribute('#jobs .card', 'data-job')}").json()
        assert (job["params"]["input"], job["params"]["output"]) == (inputs, outputs)

        page.click("#open-model")
        wait_ready(page)
        page.wait_for_selector("body[data-overlays='1']", timeout=30_000)
        model_id = page.url.rsplit("/", 1)[1]
        assert model_id == job["model"]
        doc = api.get(f"/v1/models/{model_id}").json()
        cells = page.query_selector_all("#bode .chart[data-element]")
        assert [c.get_attribute("data-element") for c in cells] == ["0,0", "0,1", "1,0", "1,1"]
        assert [c.query_selector("h3").inner_text() for c in cells] == [f"{i} → {o}" for o in outputs for i in inputs]
        assert all(len(c.query_selector_all(".uplot")) == 2 for c in cells)   # magnitude and phase each
        assert "measured: H1" in page.inner_text("#overlays")
        # the modes table: each mode's shape over the outputs, magnitude and phase, as the JSON's
        heads = [th.inner_text() for th in page.query_selector_all("#modes thead th")]
        assert heads[-2:] == [f"shape {o}" for o in outputs]
        rows = page.query_selector_all("#modes tbody tr")
        assert len(rows) == len(doc["modes"])
        for row, mode in zip(rows, doc["modes"]):
            shown = [td.inner_text() for td in row.query_selector_all("td")][-2:]
            if mode.get("shape") is None:
                assert shown == ["—", "—"]
                continue
            want = [f"{page.evaluate('(v) => fmt(v, 3)', math.hypot(re, im))} ∠{math.degrees(math.atan2(im, re)):.0f}°"
                    for re, im in zip(mode["shape"]["re"], mode["shape"]["im"])]
            assert shown == want
        page.screenshot(path=shots / "web-model-2x2.png", full_page=True)
        # no analytical reference of a two-axis model (no design of one axis): its 404 is expected
        assert not [e for e in errors if "status of 404" not in e], errors
        context.close()
    finally:
        srv.stop()
