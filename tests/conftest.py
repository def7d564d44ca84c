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
def model_schema() -> dict:
    return json.loads((REPO / "antid" / "data" / "antid-model.schema.json").read_text())


@pytest.fixture(scope="session")
def validate_model_document(model_schema):
    """Check a dict against the antid.model/1 JSON schema (raises on mismatch)."""
    import jsonschema

    validator = jsonschema.Draft202012Validator(model_schema)

    def check(doc: dict) -> None:
        errors = sorted(validator.iter_errors(doc), key=lambda e: list(e.path))
        assert not errors, "; ".join(f"{list(e.path)}: {e.message}" for e in errors[:5])

    return check
