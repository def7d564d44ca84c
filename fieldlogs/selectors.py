"""Signal selectors: ``TOPIC``, ``TOPIC:FIELD``, ``TOPIC:FIELD[NAME]`` (fieldlogs-format.md)."""
from __future__ import annotations

import re
from dataclasses import dataclass

from fieldlogs.errors import FieldLogError

# The topic is everything before the last ':' that is followed by a field name, so topics
# may themselves contain ':' (rare, but MCAP allows any string).
_SELECTOR = re.compile(r"^(?P<topic>.+?)(?::(?P<field>[A-Za-z_][A-Za-z0-9_]*)(?:\[(?P<name>[^\[\]]+)\])?)?$")


@dataclass(frozen=True)
class Selector:
    """Where one scalar signal lives.

    Attributes
    ----------
    topic : str
        MCAP channel topic.
    field : str or None
        Message field; ``None`` for channels that carry one number per sample.
    name : str or None
        Entry of the message's ``name`` list that picks the array element of ``field``;
        ``None`` picks element 0 of an array field.
    """

    topic: str
    field: str | None = None
    name: str | None = None

    def __str__(self) -> str:
        if self.field is None:
            return self.topic
        return f"{self.topic}:{self.field}" + (f"[{self.name}]" if self.name is not None else "")


def parse_selector(text: str) -> Selector:
    """Parse ``TOPIC``, ``TOPIC:FIELD`` or ``TOPIC:FIELD[NAME]``.

    Raises
    ------
    FieldLogError
        If the text is empty or malformed.
    """
    m = _SELECTOR.match(text.strip()) if isinstance(text, str) else None
    if not m:
        raise FieldLogError(f"bad selector {text!r}: expected TOPIC, TOPIC:FIELD or TOPIC:FIELD[NAME]")
    return Selector(m["topic"], m["field"], m["name"])
