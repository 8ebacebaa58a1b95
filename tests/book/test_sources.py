"""The library code the chapters show (``book.show_source``) is stored in the committed notebooks; those copies
must match the code as it is, or a chapter explains lines that are no longer there."""

from __future__ import annotations

import json
import os
import shutil

from ddpgfd_core.book.runtime import ROOT
from ddpgfd_core.book.source import refresh_listings, stale_listings


def test_every_stored_listing_is_the_code_as_it_is():
    stale = stale_listings()
    assert not stale, ("stored show_source outputs differ from the code (run python -c \"from "
                       "ddpgfd_core.book.source import refresh_listings; print(refresh_listings())\"): " + "; ".join(stale))


def test_a_stale_listing_is_found_and_refreshed_without_executing(tmp_path):
    path = str(tmp_path / "02_ddpg_basics.ipynb")
    shutil.copy(os.path.join(ROOT, "notebooks", "02_ddpg_basics.ipynb"), path)
    with open(path) as f:
        nb = json.load(f)
    cell = next(c for c in nb["cells"] if "".join(c["source"]).startswith("book.show_source(losses.critic_loss)"))
    shown = cell["outputs"][0]["data"]["text/plain"]
    shown[0] = shown[0].replace("lines ", "lines 1")  # as if the function had moved
    with open(path, "w") as f:
        json.dump(nb, f)
    stale = stale_listings([path])
    assert len(stale) == 1 and stale[0].endswith("algo.losses.critic_loss")
    assert len(refresh_listings([path])) == 1 and stale_listings([path]) == []
