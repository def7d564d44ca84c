"""Signal selectors: ``TOPIC``, ``TOPIC:FIELD``, ``TOPIC:FIELD[NAME]`` (fieldlogs-format.md), and the
comma lists of several (design.md, "Several inputs and outputs")."""
from __future__ import annotations

import re
from collections.abc import Sequence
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


# A comma inside [NAME] belongs to the joint name, not to the list.
_LIST_COMMA = re.compile(r",(?![^\[\]]*\])")


def parse_selectors(inputs: str | Sequence[str] | None, outputs: str | Sequence[str] | None, *,
                    where: str = "", names: tuple[str, str] = ("input", "output")) -> tuple[list[str], list[str]]:
    """The ordered input and output selectors of repeated flags or comma lists.

    Each value is a comma list ``SEL[,SEL...]`` (design.md, "Several inputs and outputs");
    a sequence is what a repeated flag gives (``--input a --input b,c``), a string what the
    ``antid.test`` metadata holds.  Items are stripped and made canonical
    (``str(parse_selector(item))``); a comma inside ``[NAME]`` is part of the name.

    Parameters
    ----------
    inputs, outputs : str, sequence of str, or None
        The values; ``None`` or an empty sequence gives an empty list (the caller's
        default applies).
    where : str
        Prefix of every error message: the file, ``"log.mcap: "``.
    names : (str, str)
        What the messages call the two lists: ``("--input", "--output")`` on the CLI.

    Returns
    -------
    inputs, outputs : list of str
        Canonical selectors, in the order given.

    Raises
    ------
    FieldLogError
        An empty item (``"a,,b"``, a comma at an end, a blank value), a signal named twice
        in one list, or a signal that is both an input and an output.

    Examples
    --------
    >>> from fieldlogs import FieldLogError, parse_selectors
    >>> parse_selectors(["/az/rate_cmd, /el/rate_cmd"], "/az/encoder")
    (['/az/rate_cmd', '/el/rate_cmd'], ['/az/encoder'])
    >>> parse_selectors(None, ["/js:position[az,el]", "/js:velocity"])
    ([], ['/js:position[az,el]', '/js:velocity'])
    >>> for bad in (("/u,,/v", "/y"), ("/u", "/y,"), (["/u", "/u"], "/y"), ("/u", "/y,/u")):
    ...     try:
    ...         parse_selectors(*bad, where="log.mcap: ")
    ...     except FieldLogError as exc:
    ...         print(exc)
    log.mcap: input '/u,,/v' has an empty item (two commas, or one at an end)
    log.mcap: output '/y,' has an empty item (two commas, or one at an end)
    log.mcap: input /u named twice
    log.mcap: input and output are the same signal /u: an output cannot also be an input
    """
    lists = []
    for what, values in zip(names, (inputs, outputs)):
        values = [values] if isinstance(values, str) else list(values or ())
        found: list[str] = []
        for value in values:
            items = _LIST_COMMA.split(value) if isinstance(value, str) else [None]
            if not all(isinstance(item, str) and item.strip() for item in items):
                raise FieldLogError(f"{where}{what} {value!r} has an empty item (two commas, or one at an end)")
            for item in items:
                sel = str(parse_selector(item))
                if sel in found:
                    raise FieldLogError(f"{where}{what} {sel} named twice")
                found.append(sel)
        lists.append(found)
    both = [s for s in lists[0] if s in lists[1]]
    if both:
        raise FieldLogError(f"{where}{names[0]} and {names[1]} are the same signal {both[0]}: "
                            f"an output cannot also be an input")
    return lists[0], lists[1]
