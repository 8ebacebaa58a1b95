"""The commands that start and resume training runs, and what a run folder guarantees.

Command functions (``ddpgfd_core.cli`` wires ``python -m ddpgfd_core train|resume|eval`` to these)::

    train(task: str, method: str = "ours", obs: str | None = None, steps: int = 1_000_000, seed: int = 0,
          out: str | Path = "runs/run", max_hours: float | None = None, **overrides) -> dict
        # overrides: any config field, e.g. batch_size=256, demo_path="data/demos/x.npz", agent__gamma=0.99,
        # and ablations=("no_bc", ...) (keys of presets.ABLATIONS); max_hours: a wall-clock budget for the run
        # returns {"out", "checkpoint", "env_steps", "updates", "success_rate", "wall_s", "interrupted",
        #          "budget_reached"}
    resume(out_dir: str | Path, max_hours: float | None = None) -> dict    # same return value as train
    evaluate(checkpoint: str | Path, episodes: int = 10, seed: int = 0) -> dict
        # returns {"success_rate", "episodes", "return_mean", "return_std", "env_steps", "seeds": [first, last]}

``task`` is a key of ``ddpgfd_core.envs.KUKA_ENV_IDS`` or ``TOY_ENV_IDS`` (``point_reach`` for fast runs);
``method`` one of ``presets.METHODS``; ``obs`` ``"state"`` or ``"pixels"`` (None keeps the method's default).

Where the parts live: ``runs`` (the run folder: file names, atomic writes, metrics, status, provenance),
``build`` (``build_run``: envs, agent, replay, demos; seeds), ``trainer`` (``Trainer``, the loop),
``loop_state``, ``checkpoints`` and ``evaluation`` (``evaluate``, ``final_test``, ``export_policy``). This module
holds the commands and re-exports those names, so ``ddpgfd_core.run.train.<name>`` keeps working.

A run directory holds ``config.json``, ``provenance.json`` (commit, command line, start time, run id),
``metrics.jsonl`` (one JSON object per evaluation, plus one after pre-training) and ``checkpoint.pt``. The
checkpoint is written atomically (temporary file, fsync, ``os.replace``, fsync of the directory) every
``checkpoint_every`` env steps, every ``checkpoint_minutes`` of wall clock, at the end and on Ctrl-C or SIGTERM,
so a SIGKILL at any moment leaves the previous good checkpoint (a killed write's temporary file is deleted at the
next start). It holds a sha256 of its own contents (verified by every ``load_checkpoint``), the run id, and the
size and sha256 of ``metrics.jsonl`` when it was written: a resume refuses a checkpoint of another run, a changed
``config.json`` or a ``metrics.jsonl`` it was not saved with, and cuts the file back to that size (the lines a
killed run wrote after its checkpoint, which it writes again). A loss or weight that turns non-finite stops the
run with ``TrainingDiverged``, its last good checkpoint kept. It loads with ``torch.load(..., weights_only=True)``:
networks, optimisers, the replay buffer (arrays as tensors), step counters and every generator state (numpy states as
plain dicts of ints, torch states as uint8 tensors) and the sha256 of the demo file the run read (a resume refuses
a changed file). The env is not pickled: an episode in progress is
restored by resetting with its seed and replaying its actions (the envs are deterministic given both, whatever
they ran before: ``envs/sim.py`` sorts contact pairs), and
the restored observation is compared with the saved one. So k steps + checkpoint + resume + (K - k) steps
gives the same parameters, bit for bit, as K steps straight.

Seeds: training episodes reset with seeds drawn from the run's generator in [0, 1e9); evaluation episodes use
``build.evaluation_seeds`` (``EVAL_SEED_BASE + 100_000 * seed + i``, >= 1e9, disjoint); PointReach demos use
seeds from ``DEMO_SEED_BASE``.

Reset to demo states (Rainbow-DDPG): with probability ``demo_reset_start`` annealed linearly to
``demo_reset_end`` over ``demo_reset_steps``, an episode starts by resetting with a demo's seed and replaying its
first t actions (t uniform in [0, t_s - margin], before the demo's first success, see ``demo_reset_choices``); the
agent then acts for the rest of the fixed horizon.
"""

from __future__ import annotations

import os  # noqa: F401  (``train.os``: what scripts and tests patch to slow the writes down)
import shutil
import sys
import time
from pathlib import Path
from typing import Any

import torch  # noqa: F401  (``train.torch``: what tests patch to fail a write)

from ddpgfd_core.run.build import (DEMO_SEED_BASE, EVAL_SEED_BASE, RunParts, build_run, default_demo_path,
                               demo_file, demo_reset_choices, evaluation_seeds, load_demo_episodes, make_env)
from ddpgfd_core.run.checkpoints import (CHECKPOINT_FORMAT, CHECKPOINT_VERSION, CHECKSUM_KEY, PARTS, POLICY_FORMAT,
                                     CheckpointError, load_checkpoint, payload_sha256, require_parts,
                                     save_checkpoint)
from ddpgfd_core.presets import RunConfig, make_config
from ddpgfd_core.run.evaluation import evaluate, evaluate_agent, export_policy, load_agent, run_episode
from ddpgfd_core.run.loop_state import LoopState, StopFlag, TrainingDiverged, importance_exponent
from ddpgfd_core.machine import machine_info
from ddpgfd_core.run.runs import (CHECKPOINT_NAME, CONFIG_NAME, METRICS_NAME, PROVENANCE_NAME,
                              config_sha256, git_commit, read_config, remove_stale_temps, run_provenance,
                              write_json_atomic, writing_run)
from ddpgfd_core.run.trainer import Trainer

_StopFlag = StopFlag


# ------------------------------------------------------------------------------------------------------------------
# Commands
# ------------------------------------------------------------------------------------------------------------------
def _check_hours(max_hours: float | None) -> None:
    """``max_hours`` is None or a number of hours > 0 (else one ``ValueError`` sentence)."""
    if max_hours is not None and (isinstance(max_hours, bool) or not isinstance(max_hours, (int, float))
                                  or not max_hours > 0):
        raise ValueError(f"max_hours={max_hours!r} is not allowed; use a number of hours > 0 or None.")


def check_run_folder(out: Path) -> None:
    """``out`` can hold a run folder: neither it nor a folder above it is a file (``ValueError``)."""
    for p in (out, *out.parents):
        if p.exists():
            if not p.is_dir():
                raise ValueError(f"out={str(out)!r} is not allowed: {str(p)!r} is a file; name a folder for the "
                                 f"run.")
            return


SAVING_FIELDS = (("train", "progress"), ("train", "checkpoint_every"), ("train", "checkpoint_minutes"))
"""Config fields that change how a run shows progress and saves, not what it learns or logs."""


def _drop_metrics_of_a_killed_start(out: Path, config: RunConfig) -> None:
    """A folder with ``metrics.jsonl`` but no checkpoint is a run killed before its first checkpoint when its
    ``config.json`` is this configuration (saving aside): its lines are deleted, the new run writes them again.
    Any other such folder is refused (``ValueError``), its metrics kept."""
    path = out / METRICS_NAME
    if not path.exists() or path.stat().st_size == 0:
        return
    try:
        stored = RunConfig.from_dict(read_config(out)).to_dict()
    except (OSError, ValueError):
        stored = None
    mine = config.to_dict()
    if stored is not None:
        for sec, key in SAVING_FIELDS:
            stored[sec][key] = mine[sec][key]
    if stored != mine:
        raise ValueError(f"{str(out)!r} already holds metrics.jsonl of another run but no checkpoint, and starting "
                         f"here would overwrite it; move the file away or choose another out folder.")
    path.unlink()


def train(task: str, method: str = "ours", obs: str | None = None, steps: int = 1_000_000, seed: int = 0,
          out: str | Path = "runs/run", max_hours: float | None = None, **overrides: Any) -> dict[str, Any]:
    """Start a run in ``out`` (which must not hold one already) and train it; see the module docstring.

    ``method`` may be a label with ablations (``"ours+no_bc"``), or pass ``ablations=(...)`` among the overrides.
    Everything is checked before the folder is made: a run that cannot start leaves no half-made folder."""
    out = Path(out)
    check_run_folder(out)
    if (out / CHECKPOINT_NAME).exists():
        raise FileExistsError(f"{str(out)!r} already holds a run; resume it with resume({str(out)!r}) or choose "
                              f"another out directory.")
    _check_hours(max_hours)
    if obs is not None:
        overrides["obs"] = obs
    ablations = overrides.pop("ablations", ())
    config = make_config(method, ablations, task=task, steps=steps, seed=seed, **overrides)
    created = not out.exists()
    with writing_run(out, "starting a run there"):
        if (out / CHECKPOINT_NAME).exists():  # again, now that no other process can be writing one
            raise FileExistsError(f"{str(out)!r} already holds a run; resume it with resume({str(out)!r}) or "
                                  f"choose another out directory.")
        _drop_metrics_of_a_killed_start(out, config)
        try:
            trainer = Trainer(config, out)
        except BaseException:
            if created:
                shutil.rmtree(out, ignore_errors=True)
            raise
        write_json_atomic(out / CONFIG_NAME, config.to_dict())
        started = time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime())
        provenance = {"commit": git_commit(), "argv": sys.argv, "started": started, "label": config.label,
                      "run_id": trainer.run_id, "config_sha256": config_sha256(config.to_dict()),
                      "machine": machine_info()}
        write_json_atomic(out / PROVENANCE_NAME, provenance)
        return trainer.run(max_wall_s=None if max_hours is None else 3600.0 * max_hours)


def resume(out_dir: str | Path, max_hours: float | None = None) -> dict[str, Any]:
    """Continue the run in ``out_dir`` from its checkpoint, exactly where it stopped (``max_hours``: stop once the
    run's total wall-clock time reaches it, see ``Trainer.run``). A checkpoint that is not the folder's own
    (another run, another ``config.json``, other metrics) is refused before anything changes.

    Each resume is appended to the run's ``provenance.json`` (``resumes``: commit, command line, time, env steps,
    machine),
    since the code that continues a run may be newer than the code that started it."""
    _check_hours(max_hours)
    folder_of = Path(out_dir) if Path(out_dir).is_dir() else Path(out_dir).parent
    if not folder_of.is_dir():
        load_checkpoint(out_dir)  # raises its own sentence for a run that is not there
    with writing_run(folder_of, "resuming it"):
        trainer = Trainer.from_checkpoint(out_dir)
        folder = trainer.out
        if (folder / CONFIG_NAME).exists():
            prov = run_provenance(folder)
            if trainer.run_id is not None:
                prov.setdefault("run_id", trainer.run_id)
            prov.setdefault("resumes", []).append({
                "commit": git_commit(), "argv": sys.argv, "time": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
                "env_steps": trainer.state.env_steps, "machine": machine_info()})
            write_json_atomic(folder / PROVENANCE_NAME, prov)
        return trainer.run(max_wall_s=None if max_hours is None else 3600.0 * max_hours)


__all__ = ["CHECKPOINT_FORMAT", "CHECKPOINT_NAME", "CHECKPOINT_VERSION", "CHECKSUM_KEY", "CheckpointError",
           "DEMO_SEED_BASE", "EVAL_SEED_BASE", "LoopState", "PARTS", "POLICY_FORMAT", "RunParts", "Trainer",
           "TrainingDiverged", "build_run", "check_run_folder", "default_demo_path", "demo_file",
           "demo_reset_choices", "evaluate", "evaluate_agent", "evaluation_seeds", "export_policy",
           "importance_exponent", "load_agent", "load_checkpoint", "load_demo_episodes", "make_env",
           "payload_sha256", "remove_stale_temps", "require_parts", "resume", "run_episode", "save_checkpoint",
           "train", "write_json_atomic"]
