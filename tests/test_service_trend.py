"""The fleet and trend endpoints, the analytical reference and the measured FRF (issue 21), in process.

Truth: three simulated tests of the dsn34 azimuth axis whose gearbox stiffness is scaled by
0.85 and 0.7 (``tests/_web.py``): the identified k_g must follow the true values, dated by
the logs' clocks whatever order they were stored in, and the steps must be flagged; the
analytical values are the design's (``load_antenna("dsn34")``); the reference FRF is
python-control's response of the design's loop; the measured FRF is near the simulated
system's true response where it is coherent.
"""
from __future__ import annotations

import doctest
from datetime import datetime, timezone

import control
import numpy as np
import pytest
from _service_server import SERVICE_BACKENDS_PG_SLOW, wait_job
from _web import FACTORS, YEARS, drifted_logs

import service.measured
import service.trend
from antid import load_antenna
from antid.analytical.loop import rate_to_encoder
from service.trend import digest, intervals_disjoint, match_modes, when_tested

pytestmark = pytest.mark.timeout(300)


@pytest.mark.parametrize("module", [service.trend, service.measured])
def test_examples_run(module):
    assert doctest.testmod(module, optionflags=doctest.ELLIPSIS).failed == 0


def test_modes_are_matched_nearest_first_within_the_tolerance():
    # the closely spaced pair of the 34-m antenna (2.88, 2.99 Hz) keeps its order when both move
    assert match_modes([2.88, 2.99], [2.97, 2.86]) == {0: 1, 1: 0}
    assert match_modes([2.0], [2.25]) == {}                                  # 12.5 % away: a new mode
    assert match_modes([2.0], [2.19], tolerance=0.1) == {0: 0}
    assert match_modes([], [1.0]) == {} and match_modes([1.0], []) == {}


def test_changes_are_flagged_only_beyond_the_intervals():
    assert not intervals_disjoint([1.0, 1.2], [1.2, 1.4])     # touching intervals overlap
    assert intervals_disjoint([1.0, 1.2], [1.2000001, 1.4]) and intervals_disjoint([1.3, 1.4], [1.0, 1.2])
    t0 = datetime(2026, 1, 1, tzinfo=timezone.utc)
    docs = [{"kind": "identified", "drive": {"k_g": {"value": v, "ci95": ci, "identifiable": ident}}}
            for v, ci, ident in ((1.0, [0.9, 1.1], True), (2.0, [1.9, 2.1], False), (2.0, [1.9, 2.1], True),
                                 (2.05, [2.0, 2.1], True))]
    ds = [digest(f"m{i}", d, t0.replace(year=2020 + i)) for i, d in enumerate(docs)]
    points = service.trend.axis_trend("a", "x", ds)["parameters"][0]["points"]
    # not identifiable: no interval, never a change; the next is compared with the last identifiable one
    assert [p["flagged"] for p in points] == [False, False, True, False]
    assert points[1]["ci95"] is None


def test_test_time_sources():
    stored = datetime(2026, 5, 1, tzinfo=timezone.utc)
    assert when_tested({"test_time": "2024-01-02T03:04:05+02:00"}, {}, stored) == (
        datetime(2024, 1, 2, 1, 4, 5, tzinfo=timezone.utc), "log metadata")
    assert when_tested({"date": "not a date"}, {"time_range_ns": [5, 6]}, stored) == (stored, "stored")
    naive = datetime(2026, 5, 1)   # SQLite gives naive UTC
    assert when_tested(None, None, naive) == (stored, "stored")


@pytest.fixture(scope="module")
def drifted(api, tmp_path_factory):
    """The three tests stored newest first, each identified with the dsn34 drive fit: their model ids
    in test-time order."""
    paths = drifted_logs(tmp_path_factory.mktemp("drift"))
    jobs = []
    for path in reversed(paths):
        r = api.post("/v1/logs", content=path.read_bytes(), headers={"content-type": "application/octet-stream"})
        assert r.status_code == 201, r.text
        r = api.post(f"/v1/logs/{r.json()['id']}/identify", json={"drive": "dsn34"})
        assert r.status_code == 202, r.text
        jobs.append(r.json()["job"])
    models = []
    for job in jobs:
        done = wait_job(api, job)[-1]
        assert done["state"] == "done", done
        models.append(done["model"])
    return models[::-1]


@pytest.mark.parametrize("service_db", SERVICE_BACKENDS_PG_SLOW, indirect=True)
def test_trend_follows_the_gearbox_and_flags_it(api, drifted):
    design = load_antenna("dsn34")
    r = api.get("/v1/antennas/dsn34/axes/azimuth/trend")
    assert r.status_code == 200, r.text
    t = r.json()
    assert [x["model"] for x in t["tests"]] == drifted
    assert [x["time"][:4] for x in t["tests"]] == [str(y) for y in YEARS]
    assert {x["time_source"] for x in t["tests"]} == {"log clock"}
    assert t["analytical"] == "design dsn34" and "overlap" in t["rule"]["flag"]
    params = {p["name"]: p for p in t["parameters"]}
    k_g = params["k_g"]
    assert k_g["analytical"] == design.drive.k_g and k_g["unit"]
    values = [p["value"] for p in k_g["points"]]
    assert values == pytest.approx([design.drive.k_g * f for f in FACTORS], rel=0.02)
    assert all(lo < v < hi for v, (lo, hi) in zip(values, (p["ci95"] for p in k_g["points"])))
    assert [p["flagged"] for p in k_g["points"]] == [False, True, True]
    assert [f["to"] for f in k_g["flags"]] == drifted[1:]
    assert [round(f["delta_percent"]) for f in k_g["flags"]] == pytest.approx([-15, -18], abs=2)
    # the modes are tracked: each track's analytical frequency is one of the design's loop modes
    loop_hz = sorted(f for f in np.abs(rate_to_encoder(design).poles()) / (2 * np.pi) if f > 0.01)
    freq = [p for p in t["parameters"] if p["kind"] == "mode" and p["name"].endswith("frequency_hz")]
    assert freq and all(p["unit"] == "Hz" for p in freq)
    seeded = [p for p in freq if p["analytical"] is not None]
    assert seeded and all(min(abs(p["analytical"] - f) for f in loop_hz) < 1e-6 for p in seeded)
    for p in seeded:   # matched within the tolerance of the track's latest frequency, in time order
        hz = [q["value"] for q in p["points"]]
        assert all(abs(b - a) <= service.trend.MODE_TOLERANCE * a for a, b in zip([p["analytical"], *hz], hz))


@pytest.mark.parametrize("service_db", SERVICE_BACKENDS_PG_SLOW, indirect=True)
def test_fleet_lists_the_axis_with_its_latest_model(api, drifted):
    r = api.get("/v1/antennas")
    assert r.status_code == 200, r.text
    axis = next(a for a in r.json()["axes"] if (a["antenna"], a["axis"]) == ("dsn34", "azimuth"))
    assert axis["tests"] == 3 and axis["latest"]["model"] == drifted[-1]
    doc = api.get(f"/v1/models/{drifted[-1]}").json()
    assert [m["frequency_hz"] for m in axis["latest"]["modes"]] == sorted(
        m["frequency_hz"] for m in doc["modes"] if m["kind"] != "rigid")
    assert axis["latest"]["drive"]["k_g"]["value"] == doc["drive"]["k_g"]["value"]
    assert axis["latest"]["verdict"] == doc["validation"]["verdict"]
    assert {f["parameter"] for f in axis["flags"]} >= {"k_g"}
    assert api.get("/v1/antennas/nowhere/axes/azimuth/trend").status_code == 404


@pytest.mark.parametrize("service_db", SERVICE_BACKENDS_PG_SLOW, indirect=True)
def test_reference_is_the_design_and_its_response_python_controls(api, drifted):
    r = api.get(f"/v1/models/{drifted[0]}/reference")
    assert r.status_code == 200, r.text
    ref = r.json()
    assert ref["source"] == "design dsn34" and ref["design"] == "dsn34" and ref["document"]["kind"] == "analytical"
    assert ref["document"] == api.get("/v1/designs/dsn34").json()
    r = api.get(f"/v1/models/{drifted[0]}/reference/frf", params={"fmin": 0.1, "fmax": 10, "n": 50})
    assert r.status_code == 200, r.text
    frf = r.json()
    f = np.array(frf["frequency_hz"])
    true = control.c2d(rate_to_encoder(load_antenna("dsn34")), 0.005, "zoh")(np.exp(2j * np.pi * f * 0.005))
    got = np.array(frf["real"]) + 1j * np.array(frf["imag"])
    assert np.allclose(got, np.squeeze(true), rtol=1e-6)
    assert "dsn34" in api.get("/v1/designs").json()["designs"]
    assert api.get("/v1/designs/nosuch").status_code == 404


@pytest.mark.parametrize("service_db", SERVICE_BACKENDS_PG_SLOW, indirect=True)
def test_measured_frf_is_near_the_true_response(api, drifted, tmp_path):
    r = api.get(f"/v1/models/{drifted[1]}/measured", params={"n": 300})
    assert r.status_code == 200, r.text
    m = r.json()
    assert m["inputs"] == ["/az/rate_cmd"] and m["outputs"] == ["/az/encoder"]
    f = np.array(m["frequency_hz"])
    assert len(f) <= 300 and np.all(np.diff(f) > 0)
    h = np.array(m["H"][0][0]["re"]) + 1j * np.array(m["H"][0][0]["im"])
    coh = np.array(m["coherence"][0][0])
    from antid.analytical.study import varied

    true = np.squeeze(control.c2d(rate_to_encoder(varied(load_antenna("dsn34"), "k_g", FACTORS[1])), 0.005, "zoh")(
        np.exp(2j * np.pi * f * 0.005)))
    good = (coh > 0.9) & (f > m["band_hz"][0]) & (f < m["band_hz"][1])
    assert good.sum() > 20
    assert np.median(np.abs(h[good] / true[good] - 1)) < 0.05


def test_model_without_a_design_has_no_reference(api, tmp_path):
    from _service_server import make_log

    data = make_log(tmp_path / "plain.mcap", seed=33, antenna="DSS-NODESIGN").read_bytes()
    log = api.post("/v1/logs", content=data, headers={"content-type": "application/octet-stream"}).json()
    job = wait_job(api, api.post(f"/v1/logs/{log['id']}/identify", json={}).json()["job"])[-1]
    r = api.get(f"/v1/models/{job['model']}/reference")
    assert r.status_code == 404 and "no analytical reference" in r.json()["detail"]
    t = api.get("/v1/antennas/DSS-NODESIGN/axes/azimuth/trend").json()
    assert t["analytical"] is None and all(p["analytical"] is None for p in t["parameters"] if p["kind"] == "mode")
