"""The HTTP API for models of m inputs × p outputs (design.md, "Several inputs and outputs"), in process.

Logs: simulated one-minute tests of the two-axis reference antenna (``dsn34-2axis``), both axes
excited at once, or one test per axis (the other's command held at zero). Truth: the selectors
asked for, python-control's frequency response of the document's matrices for every served element, the
``antid.model/2`` schema, the library's own one-line errors for what only identification finds.
"""
from __future__ import annotations

import io

import control
import numpy as np
import pytest
from _service_server import SERVICE_BACKENDS_PG_SLOW, wait_job

# the PostgreSQL variant is in the slow run: the rest of the service suite runs on both backends
pytestmark = [pytest.mark.timeout(300), pytest.mark.parametrize("service_db", SERVICE_BACKENDS_PG_SLOW, indirect=True)]

AZ, EL = ("/az/rate_cmd", "/az/encoder"), ("/el/rate_cmd", "/el/encoder")
INPUTS, OUTPUTS = [AZ[0], EL[0]], [AZ[1], EL[1]]


@pytest.fixture(scope="module")
def logs(tmp_path_factory) -> dict[str, bytes]:
    """The tests' logs by what they excite: ``both``, ``azimuth``, ``elevation``; ``elevation-100``
    at 100 Hz."""
    from antid import load_antenna, simulate_test
    from antid.simulate import write_test

    cfg = load_antenna("dsn34-2axis")
    folder = tmp_path_factory.mktemp("two-axis")
    out = {}
    for name, excite, seed, rate in (("both", "both", 3, None), ("azimuth", "azimuth", 4, None),
                                     ("elevation", "elevation", 5, None), ("elevation-100", "elevation", 6, 100.0)):
        path = folder / f"{name}.mcap"
        write_test(simulate_test(cfg, excite=excite, duration_s=60.0, seed=seed, rate_hz=rate), path)
        out[name] = path.read_bytes()
    return out


@pytest.fixture(scope="module")
def ids(api, logs) -> dict[str, str]:
    out = {}
    for name, data in logs.items():
        r = api.post("/v1/logs", content=data, headers={"content-type": "application/octet-stream"})
        assert r.status_code == 201, r.text
        out[name] = r.json()["id"]
    return out


@pytest.fixture(scope="module")
def both_model(api, ids) -> tuple[dict, dict]:
    """(job, document) of the log exciting both axes, the signals as a list and a comma list."""
    r = api.post(f"/v1/logs/{ids['both']}/identify", json={"input": INPUTS, "output": ",".join(OUTPUTS)})
    assert r.status_code == 202, r.text
    job = wait_job(api, r.json()["job"])[-1]
    assert job["state"] == "done", job
    return job, api.get(f"/v1/models/{job['model']}").json()


def _selectors(doc: dict, which: str) -> list[str]:
    return [c["selector"] for c in doc[which]]


def test_identify_a_log_with_lists_of_signals(api, ids, both_model, validate_model_document):
    job, doc = both_model
    validate_model_document(doc)
    assert (_selectors(doc, "inputs"), _selectors(doc, "outputs")) == (INPUTS, OUTPUTS)
    assert job["log"] == ids["both"] and job["logs"] == [ids["both"]]
    n = len(doc["discrete"]["A"])
    assert np.shape(doc["discrete"]["B"]) == (n, 2) and np.shape(doc["discrete"]["C"]) == (2, n)
    flexible = [m for m in doc["modes"] if m["kind"] == "flexible"]
    assert flexible and all(len(m["shape"]["re"]) == 2 and len(m["participation"]["re"]) == 2 for m in flexible)
    listed = api.get("/v1/models", params={"log": ids["both"]}).json()
    summary = next(m for m in listed if m["id"] == job["model"])
    assert (summary["inputs"], summary["outputs"]) == (INPUTS, OUTPUTS)
    assert (summary["input"], summary["output"]) == (",".join(INPUTS), ",".join(OUTPUTS))


def test_frf_of_a_matrix_model_is_every_element(api, both_model):
    from antid.modeldoc import ModelDocument

    job, doc = both_model
    f = np.geomspace(0.1, 20.0, 80)
    r = api.get(f"/v1/models/{job['model']}/frf", params={"fmin": 0.1, "fmax": 20.0, "n": 80})
    assert r.status_code == 200, r.text
    frf = r.json()
    np.testing.assert_allclose(frf["f"], f, rtol=1e-12)
    assert frf["frequency_hz"] == frf["f"]
    assert (frf["inputs"], frf["outputs"]) == (INPUTS, OUTPUTS)
    assert "real" not in frf
    H = np.array([[np.array(e["re"]) + 1j * np.array(e["im"]) for e in row] for row in frf["H"]])   # [out, in, f]
    assert H.shape == (2, 2, 80)
    np.testing.assert_allclose(H, ModelDocument.from_dict(doc).response_matrix(f).transpose(1, 2, 0), rtol=1e-10)
    d = doc["discrete"]
    sys = control.ss(d["A"], d["B"], d["C"], d["D"], doc["sample_time_s"])
    np.testing.assert_allclose(H, sys.frequency_response(2 * np.pi * f).complex, rtol=1e-8)


def test_frf_of_a_one_by_one_model_keeps_its_shape(api, ids):
    r = api.post(f"/v1/logs/{ids['azimuth']}/identify", json={"input": AZ[0], "output": [AZ[1]]})
    assert r.status_code == 202, r.text
    job = wait_job(api, r.json()["job"])[-1]
    assert job["state"] == "done", job
    frf = api.get(f"/v1/models/{job['model']}/frf", params={"n": 50}).json()
    assert set(frf) == {"model", "frequency_hz", "real", "imag", "magnitude_db", "phase_deg"}


def test_bode_png_of_a_matrix_model_is_a_grid(api, both_model):
    from matplotlib.image import imread

    from antid.modeldoc import ModelDocument
    from service.response import bode_figure, frequency_grid

    job, doc = both_model
    r = api.get(f"/v1/models/{job['model']}/bode.png", params={"n": 200})
    assert r.status_code == 200 and r.headers["content-type"] == "image/png"
    image = imread(io.BytesIO(r.content), format="png")
    model = ModelDocument.from_dict(doc)
    fig = bode_figure(model, job["model"], frequency_grid(model, None, None, 200))
    w, h = fig.get_size_inches() * fig.dpi
    assert image.shape[:2] == (round(h), round(w)) and h == pytest.approx(w)   # 2 × 2: a square grid
    axes = fig.get_axes()
    assert len(axes) == 8   # magnitude and phase of each of the four elements
    titles = [ax.get_title() for ax in axes if ax.get_title()]
    assert titles == [f"{i} -> {o}" for o in OUTPUTS for i in INPUTS]   # outputs down, inputs across


def test_identify_several_logs_as_one_experiment(api, ids, validate_model_document):
    body = {"logs": [ids["azimuth"], ids["elevation"]], "input": ",".join(INPUTS), "output": OUTPUTS}
    r = api.post("/v1/identify", json=body)
    assert r.status_code == 202, r.text
    seen = wait_job(api, r.json()["job"])
    job = seen[-1]
    assert job["state"] == "done", job
    assert job["log"] == ids["azimuth"] and job["logs"] == body["logs"]
    progress = [s["progress"] for s in seen]
    assert progress == sorted(progress) and progress[-1] == 1.0
    doc = api.get(f"/v1/models/{job['model']}").json()
    validate_model_document(doc)
    assert (_selectors(doc, "inputs"), _selectors(doc, "outputs")) == (INPUTS, OUTPUTS)
    assert doc["provenance"]["logs"] == [f"log {ids['azimuth']}", f"log {ids['elevation']}"]
    frf = api.get(f"/v1/models/{job['model']}/frf", params={"n": 20}).json()
    assert len(frf["H"]) == 2 and all(len(row) == 2 for row in frf["H"])

    # a log merged into another's job: deleting it needs the job and model gone too
    r = api.delete(f"/v1/logs/{ids['elevation']}")
    assert r.status_code == 409 and job["id"] in r.json()["jobs"] and job["model"] in r.json()["models"], r.text
    assert api.delete(f"/v1/logs/{ids['elevation']}", params={"cascade": "true"}).status_code == 204
    assert api.get(f"/v1/jobs/{job['id']}").status_code == 404
    assert api.get(f"/v1/models/{job['model']}").status_code == 404
    assert api.get(f"/v1/logs/{ids['azimuth']}").status_code == 200


def test_unknown_or_repeated_logs_are_refused(api, ids):
    r = api.post("/v1/identify", json={"logs": [ids["azimuth"], "0" * 32]})
    assert r.status_code == 404 and r.json()["detail"] == f"no log '{'0' * 32}'", r.text
    r = api.post("/v1/identify", json={"logs": [ids["azimuth"], ids["azimuth"]]})
    assert r.status_code == 422 and r.json()["detail"] == (f"logs: log {ids['azimuth']} named twice: merging it "
                                                           f"would count its data twice"), r.text
    r = api.post("/v1/identify", json={"logs": []})
    assert r.status_code == 422 and "logs" in r.json()["detail"], r.text


@pytest.mark.parametrize("body, detail", [
    ({"input": [AZ[0], AZ[0]]}, "input: input /az/rate_cmd named twice"),
    ({"input": f"{AZ[0]}, {EL[0]},{AZ[0]}"}, "input: input /az/rate_cmd named twice"),
    ({"input": [AZ[0], f"{EL[0]},"]}, "input: input '/el/rate_cmd,' has an empty item (two commas, or one at an end)"),
    ({"input": [AZ[0], EL[1]], "output": OUTPUTS},
     "body: input and output are the same signal /el/encoder: an output cannot also be an input"),
    ({"input": []}, "input: give at least one selector"),
    ({"output": [f"/y{k}" for k in range(17)]}, "output: at most 16 selectors"),
])
def test_bad_signal_lists_are_refused_by_the_schema(api, ids, body, detail):
    r = api.post(f"/v1/logs/{ids['both']}/identify", json=body)
    assert r.status_code == 422 and r.json()["detail"].startswith(detail), r.text
    r = api.post("/v1/identify", json={"logs": [ids["both"]], **body})
    assert r.status_code == 422 and r.json()["detail"].startswith(detail), r.text


def test_signals_the_logs_cannot_give_are_refused_at_once(api, ids):
    log = ids["both"]
    # an output the metadata names, given again as an input
    r = api.post(f"/v1/logs/{log}/identify", json={"input": [AZ[0], AZ[1]]})
    assert r.status_code == 422 and r.json()["detail"] == (f"log {log}: input and output are the same signal "
                                                           f"/az/encoder: an output cannot also be an input"), r.text
    r = api.post(f"/v1/logs/{log}/identify", json={"input": [AZ[0], "/xx/rate_cmd"], "output": OUTPUTS})
    assert r.status_code == 422 and r.json()["detail"].startswith(
        f"input '/xx/rate_cmd': log {log} has no topic '/xx/rate_cmd' (topics of log {log}: /az/current, "), r.text
    r = api.post("/v1/identify", json={"logs": [ids["azimuth"], log], "output": [AZ[1], "/xx/encoder"]})
    assert r.status_code == 422 and r.json()["detail"].startswith(
        f"output '/xx/encoder': log {ids['azimuth']} has no topic '/xx/encoder'"), r.text
    r = api.post(f"/v1/logs/{log}/identify", json={"drive": "dsn34"})
    assert r.status_code == 422 and r.json()["detail"].startswith("drive: the drive fit takes one input and one "
                                                                  "output"), r.text
    r = api.post(f"/v1/logs/{log}/identify", json={"drive": "dsn34-2axis", "input": AZ[0], "output": AZ[1]})
    assert r.status_code == 422 and "a drive fit takes one axis's design" in r.json()["detail"], r.text


def test_an_unexcited_input_or_mixed_rates_are_refused_at_once(api, ids):
    # the azimuth test holds the elevation command at zero: no column can come from it, and the
    # upload's inspect report already says the signal is constant; 200 Hz and 100 Hz logs are no one grid
    r = api.post(f"/v1/logs/{ids['azimuth']}/identify", json={"input": INPUTS, "output": OUTPUTS})
    assert r.status_code == 422 and r.json()["detail"] == (
        "input '/el/rate_cmd' is constant in every log: nothing excites it"), r.text
    r = api.post("/v1/identify", json={"logs": [ids["azimuth"], ids["elevation-100"]], "input": INPUTS,
                                       "output": OUTPUTS})
    assert r.status_code == 422 and r.json()["detail"].startswith("the logs have different sample rates: "), r.text
    assert "\n" not in r.json()["detail"]


def test_a_design_of_two_axes_is_refused_with_one_line(api):
    r = api.get("/v1/designs/dsn34-2axis/frf")
    assert r.status_code == 422 and r.json()["detail"] == ("built-in dsn34-2axis: describes the azimuth and "
                                                           "elevation axes; a design's analytical model takes one")
