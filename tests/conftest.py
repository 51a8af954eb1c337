"""Shared by every test: the same page width under any runner.

pytest-xdist's workers start with ``COLUMNS=80`` in their environment (one process runs with none),
so a test that reads a printed table would see a different page depending on how the suite was
started. Every test starts with ``COLUMNS`` unset, as a pipe or a log file has it (the CLI's consoles
then use ``console.OFF_TERMINAL_WIDTH``); a test that wants a page width sets it.
"""

from __future__ import annotations

import pytest


@pytest.fixture(autouse=True)
def _no_page_width_from_the_runner(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.delenv("COLUMNS", raising=False)
