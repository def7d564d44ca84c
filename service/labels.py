"""Client-facing text: store paths replaced by names the client knows.

The reader and the pipeline name files by path, as they should; a server-side path
means nothing to a client (and should not leak to one), so reports and errors are
rewritten on the way out: a stored log becomes ``log <id>``, an upload its file name.
"""
from __future__ import annotations

import json
from collections.abc import Mapping
from typing import Any


def relabel(obj: Any, labels: Mapping[str, str]) -> Any:
    """``obj`` (JSON-able) with every path in ``labels`` replaced by its label."""
    text = json.dumps(obj)
    for path, label in labels.items():
        text = text.replace(json.dumps(path)[1:-1], json.dumps(label)[1:-1])
    return json.loads(text)


def one_line(exc: BaseException, labels: Mapping[str, str]) -> str:
    """The first line of an error message (the contract's ``detail``), relabelled."""
    text = str(exc).strip()
    text = text.splitlines()[0] if text else type(exc).__name__
    for path, label in labels.items():
        text = text.replace(path, label)
    return text[:2000]
