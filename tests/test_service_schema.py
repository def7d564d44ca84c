"""Schemathesis against the app's OpenAPI document, in process: generated requests, no 5xx,
and responses that match the document (status codes, content types, bodies).

Path ids are fixed to a real log, job and model so that the generated query strings and
bodies reach the handlers instead of stopping at 404. The app's lifespan runs under the
fixture's ``TestClient``; schemathesis calls it through an HTTP-only wrapper (its own ASGI
client would start the lifespan a second time).
"""
from __future__ import annotations

import pytest
import schemathesis
from _service_server import SERVICE_BACKENDS_PG_SLOW, make_log, wait_job
from fastapi.testclient import TestClient
from hypothesis import HealthCheck, given, settings
from hypothesis.errors import Unsatisfiable
from schemathesis import checks
from schemathesis.generation import GenerationMode

from service import Settings, create_app

TOKEN = "schema-token"
CHECKS = [checks.not_a_server_error, checks.status_code_conformance, checks.content_type_conformance,
          checks.response_schema_conformance]


@pytest.fixture(scope="module")
def live(service_db, tmp_path_factory):
    tmp = tmp_path_factory.mktemp("schema")
    settings = Settings(store=tmp / "store", db=service_db, token=TOKEN, max_upload="1MB", workers=2,
                        shutdown_grace_s=0.0)
    app = create_app(settings)

    async def http_only(scope, receive, send):
        if scope["type"] == "lifespan":   # refused before any message: "no lifespan support"
            raise RuntimeError("the lifespan runs under the fixture's TestClient")
        await app(scope, receive, send)

    with TestClient(app, headers={"Authorization": f"Bearer {TOKEN}"}) as c:
        log_id = c.post("/v1/logs", content=make_log(tmp / "a.mcap", seed=11).read_bytes()).json()["id"]
        job = wait_job(c, c.post(f"/v1/logs/{log_id}/identify", json={}).json()["job"])[-1]
        assert job["state"] == "done", job
        ids = {"log_id": log_id, "job_id": job["id"], "model_id": job["model"]}
        yield schemathesis.openapi.from_asgi("/openapi.json", http_only,
                                             headers={"Authorization": f"Bearer {TOKEN}"}), ids


# examples per operation and generation mode: (identify, the others); the default run's few catch a
# route that breaks its document, the slow run's many the rarer inputs
EXAMPLES = [pytest.param((2, 5), id="few"), pytest.param((10, 40), id="many", marks=pytest.mark.slow)]


@pytest.mark.parametrize("service_db", SERVICE_BACKENDS_PG_SLOW, indirect=True)
@pytest.mark.parametrize("examples", EXAMPLES)
def test_generated_requests_get_no_server_error(live, examples):
    schema, ids = live
    headers = {"Authorization": f"Bearer {TOKEN}"}
    # the deletes last: a generated ?cascade=true removes the fixed log and model
    operations = sorted((result.ok() for result in schema.get_all_operations()),
                        key=lambda op: op.method.upper() == "DELETE")
    assert {op.label for op in operations} == {  # design.md, "HTTP API"
        "GET /healthz", "POST /v1/logs", "GET /v1/logs", "GET /v1/logs/{log_id}", "POST /v1/logs/{log_id}/identify",
        "POST /v1/identify",
        "GET /v1/jobs/{job_id}", "GET /v1/models", "GET /v1/models/{model_id}", "GET /v1/models/{model_id}/frf",
        "GET /v1/models/{model_id}/bode.png", "DELETE /v1/logs/{log_id}", "DELETE /v1/models/{model_id}",
        # the web page's (issue 21)
        "GET /v1/antennas", "GET /v1/antennas/{antenna}/axes/{axis}/trend", "GET /v1/designs",
        "GET /v1/designs/{name}", "GET /v1/designs/{name}/frf", "GET /v1/models/{model_id}/reference",
        "GET /v1/models/{model_id}/reference/frf", "GET /v1/models/{model_id}/measured", "GET /v1/compare"}
    for op in operations:
        path_ids = {p: ids[p] for p in ids if "{" + p + "}" in op.path}
        # every generated identify request that is valid starts a real job: fewer of those
        n = examples[0] if op.path.endswith("/identify") else examples[1]
        for mode in (GenerationMode.POSITIVE, GenerationMode.NEGATIVE):
            strategy = op.as_strategy(generation_mode=mode, path_parameters=path_ids or None)

            @settings(max_examples=n, deadline=None, derandomize=True, database=None,
                      suppress_health_check=list(HealthCheck))
            @given(case=strategy)
            def check(case):
                case.call_and_validate(headers=headers,
                                       checks=CHECKS if mode is GenerationMode.POSITIVE else CHECKS[:1])

            try:
                check()
            except Unsatisfiable:
                assert mode is GenerationMode.NEGATIVE, op.label  # nothing to get wrong (GET /healthz)
