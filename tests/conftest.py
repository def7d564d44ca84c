"""Shared fixtures: where the real measurements and the schema live."""
from __future__ import annotations

import json
import os
from pathlib import Path

import pytest

# The suite's arrays are small (tens of states); threaded BLAS only spins against the
# other core, and made the validation tests 5x slower on a loaded 2-core machine.
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

REPO = Path(__file__).resolve().parents[1]


def _shared_dir() -> Path:
    # CI and developers have ../shared beside the clone; ANTID_SHARED overrides.
    return Path(os.environ.get("ANTID_SHARED", REPO.parent / "shared"))


@pytest.fixture(scope="session")
def realdata_dir() -> Path:
    d = _shared_dir() / "realdata"
    if not d.is_dir():
        if os.environ.get("CI"):  # CI has shared/ beside the clone: missing data there is a failure
            pytest.fail(f"CI is set but the real data are not at {d}")
        pytest.skip(f"real data not found at {d} (set ANTID_SHARED)")
    return d


@pytest.fixture(scope="session")
def model_schemas() -> dict:
    """The model document schemas by their ``schema`` value."""
    data = REPO / "antid" / "data"
    return {"antid.model/1": json.loads((data / "antid-model.schema.json").read_text()),
            "antid.model/2": json.loads((data / "antid-model-2.schema.json").read_text())}


@pytest.fixture(scope="session")
def validate_model_document(model_schemas):
    """Check a dict against the JSON schema its ``schema`` field names (raises on mismatch)."""
    import jsonschema

    validators = {k: jsonschema.Draft202012Validator(v) for k, v in model_schemas.items()}

    def check(doc: dict) -> None:
        assert doc.get("schema") in validators, doc.get("schema")
        errors = sorted(validators[doc["schema"]].iter_errors(doc), key=lambda e: list(e.path))
        assert not errors, "; ".join(f"{list(e.path)}: {e.message}" for e in errors[:5])

    return check


# --- the service (tests/test_service*.py; helpers in _service_server.py) -----------------------
from _service_server import SERVICE_BACKENDS  # noqa: E402


@pytest.fixture
def clean_env(monkeypatch):
    """No ANTID_ settings from the environment the tests run in (the test database's excepted)."""
    import os

    for k in list(os.environ):
        if k.startswith("ANTID_") and not k.startswith("ANTID_TEST_"):
            monkeypatch.delenv(k)
    return monkeypatch


@pytest.fixture(scope="module", params=SERVICE_BACKENDS)
def service_db(request):
    """A database for a module's service app: None (SQLite in the store) or a fresh PostgreSQL URL."""
    from _service_server import database

    with database(request.param) as db:
        yield db


@pytest.fixture(params=SERVICE_BACKENDS)
def db_url(request):
    """A database for one test: None (SQLite in the store) or a fresh PostgreSQL URL."""
    from _service_server import database

    with database(request.param) as db:
        yield db


@pytest.fixture(scope="module")
def api(service_db, tmp_path_factory):
    """The service in process (``create_app`` under ``TestClient``, its lifespan running), with a
    token and an upload limit; the client sends the token. One app per module and backend."""
    from _service_server import LIMIT, TOKEN
    from fastapi.testclient import TestClient

    from service import Settings, create_app

    settings = Settings(store=tmp_path_factory.mktemp("api") / "store", db=service_db, token=TOKEN,
                        max_upload=LIMIT, workers=2, shutdown_grace_s=0.0)
    with TestClient(create_app(settings), headers={"Authorization": f"Bearer {TOKEN}"}) as client:
        client.settings = settings
        yield client


@pytest.fixture(scope="session")
def slow_log(tmp_path_factory) -> bytes:
    """A 600 s log of one mode at 2.2 Hz: forced to 20 or 30 modes, its identification takes seconds."""
    from _service_server import make_log

    return make_log(tmp_path_factory.mktemp("slow") / "slow.mcap", mode_hz=2.2, seed=5, duration_s=600).read_bytes()
