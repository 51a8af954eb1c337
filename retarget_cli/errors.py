"""The one exception type for errors a user can cause.

Guarantee: every ``RetargetError`` message is a single line that names where the problem is
(file, topic, message index, config key, example index). The CLI prints it as
``error: <message>`` and exits with code 2; anything else escaping is a bug.
"""

from __future__ import annotations


class RetargetError(Exception):
    """A user-caused error (bad input file, bad config, bad option); message is one line."""

    def __init__(self, message: str) -> None:
        # Collapse to one line: messages may quote library errors that contain newlines.
        super().__init__(" ".join(str(message).split()))


def clipped(text: str, limit: int = 200) -> str:
    """``text`` cut to ``limit`` characters, saying how long it was: for a library's error that
    quotes a whole input (rosbags' parse error quotes the entire message definition)."""
    return text if len(text) <= limit else f"{text[:limit]}... ({len(text)} characters)"


def short_repr(value: object, limit: int = 60) -> str:
    """A bounded ``repr`` for error messages: at most about ``limit`` characters, plus the size.

    Never builds the full repr (a value expanded from a YAML bomb has billions of elements):
    ``reprlib`` stops after a few elements per level and a few levels. Long strings and
    containers say how big they are: ``'aaaa...' (1000000 characters)``, ``[1, 2, ...] (5000 items)``.
    """
    import reprlib

    shortener = reprlib.Repr()
    shortener.maxlevel, shortener.maxstring, shortener.maxother = 3, limit, limit
    shortener.maxlist = shortener.maxtuple = shortener.maxdict = shortener.maxset = 4
    try:
        text = shortener.repr(value)
    except Exception:  # a value whose __repr__ fails
        text = f"<{type(value).__name__}>"
    if len(text) > limit + 10:
        text = text[:limit] + "..."
    size = ""
    if isinstance(value, (str, bytes)) and len(value) > limit:
        size = f" ({len(value)} characters)"
    elif isinstance(value, (list, tuple, dict, set)) and len(value) > 4:
        size = f" ({len(value)} items)"
    return text + size


def listed(items: object, each: int = 80, total: int = 600) -> str:
    """Names (topics, joints, keys) joined by ``", "`` for an error message, bounded: each name cut
    by ``clipped`` to ``each`` characters, and the list stopped at about ``total`` characters with
    how many were left out (``a, b, ... (12 more)``); a 100,000-character joint name or a file of
    thousands of topics keeps the message one readable line."""
    names = [clipped(str(item), each) for item in items]  # type: ignore[attr-defined]
    shown: list[str] = []
    used = 0
    for name in names:
        if shown and used + len(name) > total:
            return ", ".join(shown) + f", ... ({len(names) - len(shown)} more)"
        shown.append(name)
        used += len(name) + 2
    return ", ".join(shown)
