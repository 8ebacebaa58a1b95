"""What a student reads is the subject, not how the project is run: no markdown cell of a chapter names one of our
commits, an issue, a session or a work tree (provenance is printed by code, in a caption-like line under a result).
Links to other projects' code (a commit of Rainbow-DDPG, an issue of openai/baselines) are references and stay."""

from __future__ import annotations

import glob
import json
import os
import re

import pytest

from ddpgfd_core import book

NOTEBOOKS = sorted(glob.glob(os.path.join(book.ROOT, "notebooks", "[0-9][0-9]_*.ipynb")))
LINK = re.compile(r"\[[^\]]*\]\([^)]*\)|<https?://[^>]*>|https?://\S+")
WORKFLOW = [
    (re.compile(r"`[0-9a-f]{7,40}`"), "a commit id"),
    (re.compile(r"\bcommit\s+[0-9a-f]{7,40}\b"), "a commit id"),
    (re.compile(r"\bissues?\s*#?\d+|\bthe \w+ issue\b", re.IGNORECASE), "an issue"),
    (re.compile(r"\bsessions?\b|\blanded\b|\bwork ?tree\b|\bchecked out apart\b", re.IGNORECASE), "the workflow"),
]


def test_the_patterns_catch_what_they_are_for():
    caught = ["the default until commit `b24de96`", "made from commit da72678", "The fidelity issue states",
              "as seeds landed across sessions", "issue 14 of the project"]
    for text in caught:
        assert any(p.search(LINK.sub("", text)) for p, _ in WORKFLOW), text
    for text in ["[commit 3c18337](https://github.com/JanMatas/Rainbow_ddpg/commit/3c18337)",
                 "[openai/baselines issue 992](https://github.com/openai/baselines/issues/992)",
                 "a manifest that records the command, the commit and a sha256"]:
        assert not any(p.search(LINK.sub("", text)) for p, _ in WORKFLOW), text


@pytest.mark.parametrize("path", NOTEBOOKS, ids=[os.path.basename(p)[:2] for p in NOTEBOOKS])
def test_no_markdown_cell_reads_our_workflow(path):
    with open(path) as f:
        cells = json.load(f)["cells"]
    found = []
    for i, cell in enumerate(cells):
        if cell["cell_type"] != "markdown":
            continue
        text = LINK.sub("", "".join(cell["source"]))
        for pattern, what in WORKFLOW:
            for m in pattern.finditer(text):
                found.append(f"cell {i}: {what}: ...{text[max(0, m.start() - 40):m.end() + 20]!r}...")
    assert not found, f"{os.path.basename(path)}:\n" + "\n".join(found)
