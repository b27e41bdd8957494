"""docs/robustness.md is generated from the robustness tests' own case lists and marks; this test
fails when the file and the tests disagree. Regenerate with:

    python test/test_robustness_table.py --write
"""

from __future__ import annotations

import importlib
import inspect
import sys
from pathlib import Path

import pytest

HERE = Path(__file__).resolve().parent
DOC = HERE.parent / "docs" / "robustness.md"
BEGIN, END = "<!-- BEGIN GENERATED: test/test_robustness_table.py -->", "<!-- END GENERATED -->"
MODULES = sorted(  # every robustness module but the helpers and this one
    p.stem for p in Path(__file__).parent.glob("test_robustness_*.py")
    if p.stem not in ("test_robustness_support", "test_robustness_table")
)  # fmt: skip
OK_START = "refused: exit 2, one stderr line naming it, no traceback"


def _cell(text) -> str:
    return str(text).replace("|", "\\|").replace("\n", " ")


def _table(header: list[str], rows: list[list]) -> list[str]:
    out = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    out += ["| " + " | ".join(_cell(c) for c in r) + " |" for r in rows]
    return out + [""]


def _xfail(obj) -> str | None:
    for m in getattr(obj, "pytestmark", []):
        if m.name == "xfail":
            return m.kwargs.get("reason", "")
    return None


def startup_rows():
    import test_robustness_startup as t

    rows = []
    for node in t.NODES:
        grouped: dict = {}
        for form, param, value, what in t.cases(node):
            grouped.setdefault((form, param), []).append((value, what))
        for (form, param), vals in grouped.items():
            name = f"{param} ({form})" if form else param
            rows.append([node, name, ", ".join(f"`{v}`" for v, _ in vals), OK_START])
    return rows


def config_rows():
    import test_robustness_config as t

    ok = "refused: exit 2, one line with the key and its line, nothing started"
    return [[*p.values, ok] for p in t._config_cases()]


def input_rows():
    import test_robustness_input as t

    return [list(a) for a in t.ATTACKS]


def runtime_rows():
    import test_robustness_runtime_params as t

    ok = "each refused with a one-line reason; old values kept; node still publishing"
    return [[*p.values, "every listed parameter: the start-up values above, a wrong type, "
             "NaN/inf for doubles", ok] for p in t._runtime_cases()]  # fmt: skip


def event_rows():
    import test_robustness_events as t

    rows = []
    for label, payload, eid, words in t.BAD_EVENTS:
        shown = payload if len(payload) <= 60 else payload[:57] + "..."
        rows.append([label, f"`{shown}`", f"refused, id {eid!r}, reason has '{words}'"])
    flood = "each refused: 'rate limit' once the 20/s bucket is empty, else 'past'"
    rows.append([f"flood of {t.FLOOD} at once", "blasts with t_start in the past", flood])
    same = "telemetry equal sample for sample (to 1e-9 relative); events_applied = 1"
    rows.append(["all of the above", "run vs run without them", same])
    return rows


def numerics_rows():
    import test_robustness_numerics as t

    limit = "finite until the amplitude limit (|xi| 2, |alpha| 0.5)"
    rows = [[f"model: {c}", "section and modal, blast 1.0, 6000 steps", limit] for c in t.CASES]
    rows += [[f"node: {c}", f"{cfg}, rate 4, blast 0.01, recorded",
              "every float in the bag finite; a stop is the amplitude limit on /diagnostics"]
             for c, (cfg, _) in t.NODE_CASES.items()]  # fmt: skip
    return rows


ROUND3 = ("test_robustness_intake", "test_robustness_files", "test_robustness_early_signals",
          "test_robustness_bags", "test_robustness_bridge_disk")  # fmt: skip


def round3_rows():
    """Issue 19's attacks, from the ATTACKS lists of the modules that test them."""
    return [list(a) for name in ROUND3 for a in importlib.import_module(name).ATTACKS]


def every_test_rows():
    """One row per test function of every robustness module (first docstring line, xfail)."""
    rows = []
    for name in MODULES:
        mod = importlib.import_module(name)
        for fname, fn in inspect.getmembers(mod, inspect.isfunction):
            if not fname.startswith("test_") or fn.__module__ != name:
                continue
            doc = (inspect.getdoc(fn) or fname[5:].replace("_", " ")).split("\n")[0]
            xf = _xfail(fn)
            status = f"DEFECT (xfail): {xf}" if xf else "passes"
            rows.append([f"{name[len('test_robustness_') :]}", f"`{fname}`", doc, status])
    return rows


def render() -> str:
    lines = [BEGIN, ""]
    lines += ["### Parameters at start (`-p`, test_robustness_startup.py)", ""]
    lines += _table(["node", "parameter", "bad values tried", "what happened"], startup_rows())
    lines += ["### Config files (test_robustness_config.py)", ""]
    lines += _table(["node", "file", "what happened"], config_rows())
    lines += ["### Files that are not text, and other input (test_robustness_input.py)", ""]
    lines += ["Baseline: what the issue 13 attack run saw before the change.", ""]
    lines += _table(["attack", "count tried", "before (issue 13)", "now"], input_rows())
    lines += ["### Parameters at run time (`SetParameters`, test_robustness_runtime_params.py)", ""]
    lines += _table(["node", "values", "what happened"], runtime_rows())
    lines += ["### Events over DDS (test_robustness_events.py)", ""]
    lines += _table(["case", "payload", "what happened"], event_rows())
    lines += ["### Numerics (test_robustness_numerics.py)", ""]
    lines += _table(["case", "run", "what happened"], numerics_rows())
    lines += ["### Issue 19's attacks, round 3", ""]
    lines += ["Baseline: what the issue 19 attack run saw before the change.", ""]
    lines += _table(["attack", "count tried", "before (issue 19)", "now", "test"], round3_rows())
    lines += ["### Every robustness test", ""]
    lines += _table(["file", "test", "what it checks", "status"], every_test_rows())
    lines.append(END)
    return "\n".join(lines) + "\n"


def _split(text: str):
    a, b = text.index(BEGIN), text.index(END) + len(END) + 1
    return text[:a], text[a:b], text[b:]


def test_docs_robustness_table_is_in_sync():
    text = DOC.read_text()
    _, generated, _ = _split(text)
    if generated != render():
        pytest.fail(
            "docs/robustness.md is out of date: python test/test_robustness_table.py --write"
        )


if __name__ == "__main__":
    sys.path.insert(0, str(HERE))
    if "--write" in sys.argv:
        head, _, tail = _split(DOC.read_text())
        DOC.write_text(head + render() + tail)
    else:
        print(render())
