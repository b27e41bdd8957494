"""The README's main-job numbers are the results files' (bench/results/system*.json), not typed.

``scripts/readme-numbers`` runs ``bench.system`` (ten flight tests, two beside CPU hogs) and
rewrites the blocks between ``<!-- BEGIN name -->`` and ``<!-- END name -->`` in README.md,
docs/realtime.md and bench/README.md; this test renders the blocks again from the committed
results and fails if any document says something else.
"""

import re

import pytest

from bench import readme

RESULTS = readme.ROOT / "bench" / "results"


@pytest.fixture(scope="module")
def rendered():
    quiet = RESULTS / "system.json"
    if not quiet.exists():
        pytest.fail("bench/results/system.json is missing: scripts/readme-numbers writes it")
    return readme.blocks(quiet, RESULTS / "system_hogs.json")


@pytest.mark.parametrize("doc", readme.DOCS, ids=lambda p: p.name)
def test_every_block_is_what_the_results_say(doc, rendered):
    text = doc.read_text()
    found = 0
    for name, body in rendered.items():
        m = re.search(rf"<!-- BEGIN {name} [^>]*-->\n(.*?)\n<!-- END {name} -->", text, re.S)
        if m:
            found += 1
            assert m.group(1) == body, (
                f"{doc.name}: block '{name}' is out of date: scripts/readme-numbers"
            )
    assert found, f"{doc.name} has none of the blocks {sorted(rendered)}"


def test_the_readme_has_the_table_the_runs_and_the_cpu():
    text = (readme.ROOT / "README.md").read_text()
    for name in ("flight-test", "flight-runs", "system"):
        assert f"<!-- BEGIN {name} " in text and f"<!-- END {name} -->" in text, name
