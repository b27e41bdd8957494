"""Helpers shared by the tests (imported as ``from helpers import ...``; test/ is on sys.path
through the rootdir conftest). No tests here."""

from __future__ import annotations

import time


def wait_for(cond, timeout: float = 10.0, what="the condition", poll: float = 0.02):
    """Poll ``cond()`` until it is truthy and return that value; AssertionError after
    ``timeout`` s naming ``what`` (a string, or a callable giving one at that moment, for state
    worth printing)."""
    end = time.monotonic() + timeout
    while True:
        v = cond()
        if v:
            return v
        if time.monotonic() >= end:
            why = what() if callable(what) else what
            raise AssertionError(f"timed out after {timeout} s waiting for {why}")
        time.sleep(poll)
