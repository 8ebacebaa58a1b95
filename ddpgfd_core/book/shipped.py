"""Readers of the shipped results the chapters share: the fidelity rerun's curves by task, method and seed, and the
commit each row's runs were started from. One home, so that no chapter imports another to read them."""

from __future__ import annotations

import csv
import json
import os
from collections import defaultdict

import numpy as np

from ddpgfd_core.book.runtime import FIDELITY_DIR, ROOT


def read_task_curves(path: str | None = None) -> dict[tuple[str, str, int], dict[str, np.ndarray]]:
    """``curves.csv`` (default the fidelity rerun's) as (task, method, seed) -> {"env_steps", "success_rate"},
    state observations, 5-D actions."""
    path = path or os.path.join(FIDELITY_DIR, "curves.csv")
    runs: dict[tuple[str, str, int], dict[str, list[float]]] = defaultdict(lambda: {"env_steps": [], "success_rate": []})
    with open(path, newline="") as f:
        for row in csv.DictReader(f):
            if row["obs"] != "state" or row["action_dims"] != "5":
                continue
            run = runs[(row["task"], row["method"], int(row["seed"]))]
            run["env_steps"].append(float(row["env_steps"]))
            run["success_rate"].append(float(row["success_rate"]))
    return {k: {name: np.asarray(v) for name, v in run.items()} for k, run in runs.items()}


def run_commits(path: str | None = None) -> dict[tuple[str, str, str, int], list[str | None]]:
    """Each entry of a ``summary.json`` (default the fidelity rerun's) as (task, method, obs, action_dims) -> the
    commit each of its seeds' runs was started from (its archived ``provenance.json``; None for a run without one).
    Empty where the summary's runs are not archived in the repository (no ``root`` folder here)."""
    from ddpgfd_core.run.runs import PROVENANCE_NAME, run_provenance

    path = path or os.path.join(FIDELITY_DIR, "summary.json")
    with open(path) as f:
        record = json.load(f)
    archive = os.path.join(ROOT, record["root"]) if record.get("root") else None
    if not archive or not os.path.isdir(archive):
        return {}
    return {(e["task"], e["method"], e["obs"], e["action_dims"]):
            [run_provenance(os.path.join(archive, folder))["commit"]
             if os.path.isfile(os.path.join(archive, folder, PROVENANCE_NAME)) else None for folder in e["folders"]]
            for e in record.get("entries", [])}


__all__ = ["read_task_curves", "run_commits"]
