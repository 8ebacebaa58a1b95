"""The run folder: what a training run writes, how it is written, how it is read back, and what state it is in.

This module is the one owner of a run folder's layout. ``train`` writes through it; ``results``, ``sweep``,
``record``, the book and the benchmarks read through it. A run folder holds::

    config.json        the run's configuration (``RunConfig.to_dict()``), written once at the start
    provenance.json    commit, command line, start time, label, run id, config sha256, machine; ``resumes`` appended
    metrics.jsonl      one JSON object per line: evaluations ("kind": "eval"), "pretrain", "detection_pretrain",
                       "budget_stop"; a line torn by a kill is skipped by every reader
    checkpoint.pt      the latest checkpoint (``ddpgfd_core.run.checkpoints``)
    final_test.json    the cached final test of a finished run (``ddpgfd_core.run.evaluation.final_test``)
    archive.json       only in an archived copy (``archive_runs``): the run's small files without the checkpoint
    .sweep.lock        the ``flock`` a sweep worker holds while it trains the run

Whole files are written atomically (``write_json_atomic``: a temporary ``.<name>.tmp-<pid>`` beside the file,
then ``os.replace``), so a kill leaves the old file or the new one. ``metrics.jsonl`` is only ever appended to.

Status of a folder (``run_status``): ``"finished"`` (its last evaluation reached the configured env steps),
``"budget-stopped"`` (it stopped at its wall-clock budget), ``"running"`` (another process holds its lock),
``"interrupted"`` (a checkpoint but neither of those: resume it) or ``"new"``.
"""

from __future__ import annotations

import hashlib
import json
import os
import subprocess
import time
from collections.abc import Iterable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

CONFIG_NAME = "config.json"
PROVENANCE_NAME = "provenance.json"
METRICS_NAME = "metrics.jsonl"
CHECKPOINT_NAME = "checkpoint.pt"
FINAL_TEST_NAME = "final_test.json"
FINAL_TEST_EPISODES = 100
"""Episodes of a finished run's final test (``evaluation.final_test``, cached in ``final_test.json``)."""
FINAL_TEST_SEED_OFFSET = 1000
"""The final test of a run with seed s evaluates with evaluation seed ``FINAL_TEST_SEED_OFFSET + s``."""
LOCK_NAME = ".sweep.lock"
METRICS_TRIM_TMP = ".metrics.jsonl.tmp"
"""The temporary file of a cut of ``metrics.jsonl`` back to its checkpoint (deleted when a kill leaves it)."""

FINISHED, BUDGET_STOPPED, RUNNING, INTERRUPTED, NEW = "finished", "budget-stopped", "running", "interrupted", "new"
STATUSES = (FINISHED, BUDGET_STOPPED, RUNNING, INTERRUPTED, NEW)
"""The values of ``run_status``."""

CODE_PATHS: tuple[str, ...] = ("ddpgfd_core", "benchmarks", "pyproject.toml", "environment.txt")
"""The files whose changes make an artifact's commit "dirty": the code and the pinned environment, not data/."""

PathLike = str | os.PathLike[str]


# ------------------------------------------------------------------------------------------------------------------
# Provenance: commit and checksums
# ------------------------------------------------------------------------------------------------------------------
def file_sha256(path: PathLike) -> str:
    """sha256 of the bytes of the file at ``path`` (read in 1 MiB chunks)."""
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for chunk in iter(lambda: f.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()


def git_commit() -> str:
    """The repository's HEAD commit, with ``-dirty`` if the code (``CODE_PATHS``) differs from it, or ``unknown``."""
    root = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
    try:
        commit = subprocess.run(["git", "rev-parse", "HEAD"], cwd=root, capture_output=True, text=True, check=True)
        dirty = subprocess.run(["git", "status", "--porcelain", "--untracked-files=no", "--", *CODE_PATHS], cwd=root,
                               capture_output=True, text=True)
        return commit.stdout.strip() + ("-dirty" if dirty.stdout.strip() else "")
    except (OSError, subprocess.CalledProcessError):
        return "unknown"


def config_sha256(config: dict[str, Any]) -> str:
    """sha256 of a run's configuration as ``train`` writes it to ``config.json`` (keys sorted)."""
    return hashlib.sha256(json.dumps(config, sort_keys=True).encode()).hexdigest()


def run_provenance(folder: PathLike) -> dict[str, Any]:
    """How a run folder was started: its ``provenance.json`` (commit, command line, start time, label), or, for a
    run started before that file existed, the last commit made before its ``config.json`` was written, marked
    ``inferred_from: config.json mtime``."""
    folder = os.fspath(folder)
    path = os.path.join(folder, PROVENANCE_NAME)
    if os.path.isfile(path):
        with open(path) as f:
            return json.load(f)
    mtime = os.path.getmtime(os.path.join(folder, CONFIG_NAME))
    when = time.strftime("%Y-%m-%dT%H:%M:%S%z", time.localtime(mtime))
    sha = subprocess.run(["git", "log", "-1", "--format=%H", f"--before={when}"], capture_output=True, text=True,
                         cwd=os.path.dirname(os.path.abspath(__file__))).stdout.strip()
    return {"commit": sha or "unknown", "inferred_from": "config.json mtime"}


def edited_config(folder: PathLike, config: Any) -> bool:
    """``config`` (the folder's ``config.json``) is not what the run started with (``provenance.json``'s
    ``config_sha256``); False when there is no record to compare with."""
    try:
        expected = json.loads((Path(folder) / PROVENANCE_NAME).read_text()).get("config_sha256")
    except (OSError, ValueError, AttributeError):
        return False
    return expected is not None and expected != config_sha256(config)


# ------------------------------------------------------------------------------------------------------------------
# Writing
# ------------------------------------------------------------------------------------------------------------------
def check_output_file(path: PathLike) -> None:
    """``path`` can be written as a file: it is not a folder, and no folder above it is a file (``ValueError``)."""
    path = os.path.abspath(path)
    if os.path.isdir(path):
        raise ValueError(f"{path!r} is a folder; name the file to write.")
    parent = os.path.dirname(path)
    while parent and not os.path.exists(parent):
        parent = os.path.dirname(parent)
    if parent and not os.path.isdir(parent):
        raise ValueError(f"cannot write {path!r}: {parent!r} is a file, not a folder.")


def _pid_alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def temp_path(path: Path) -> Path:
    """The temporary file this process writes ``path`` through: ``.<name>.tmp-<pid>`` beside it."""
    return path.with_name(f".{path.name}.tmp-{os.getpid()}")


def remove_stale_temps(path: PathLike) -> list[Path]:
    """Delete the temporary files ``.<name>.tmp-<pid>`` that writes of ``path`` left behind when they were killed
    (their process is gone, or it is this one); a live process's write in progress is left alone."""
    path = Path(path)
    removed = []
    for tmp in path.parent.glob(f".{path.name}.tmp-*"):
        pid = tmp.name.rsplit("-", 1)[1]
        if pid.isdigit() and (int(pid) == os.getpid() or not _pid_alive(int(pid))):
            tmp.unlink(missing_ok=True)
            removed.append(tmp)
    return removed


def write_json_atomic(path: PathLike, record: Any) -> None:
    """Write ``record`` as indented JSON through a temporary file and ``os.replace``, so that a kill leaves the old
    file or the new one, never a torn one."""
    path = Path(path)
    remove_stale_temps(path)
    tmp = temp_path(path)
    try:
        tmp.write_text(json.dumps(record, indent=2) + "\n")
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise


def append_metrics(folder: PathLike, record: dict[str, Any]) -> None:
    """Append ``record`` as one line to the folder's ``metrics.jsonl``."""
    with open(Path(folder) / METRICS_NAME, "a") as f:
        f.write(json.dumps(record) + "\n")


def metrics_mark(data: bytes) -> dict[str, Any]:
    """What a checkpoint records of ``metrics.jsonl``: its size and sha256 when the checkpoint was written."""
    return {"bytes": len(data), "sha256": hashlib.sha256(data).hexdigest()}


def metrics_mark_now(folder: PathLike) -> dict[str, Any]:
    """``metrics_mark`` of the folder's ``metrics.jsonl`` as it is now, flushed to disk first."""
    path = Path(folder) / METRICS_NAME
    if not path.exists():
        return metrics_mark(b"")
    with open(path, "rb") as f:
        data = f.read()
        os.fsync(f.fileno())
    return metrics_mark(data)


# ------------------------------------------------------------------------------------------------------------------
# Reading
# ------------------------------------------------------------------------------------------------------------------
def metrics_lines(path: PathLike) -> list[tuple[str, dict[str, Any] | None]]:
    """Every non-blank line of a ``metrics.jsonl`` file with its JSON object, or None for a line that is not one
    (a line cut by a kill); a missing file gives []. The one place metrics files are parsed."""
    rows: list[tuple[str, dict[str, Any] | None]] = []
    try:
        with open(path, errors="replace") as f:
            for line in f:
                line = line.strip()
                if not line:
                    continue
                try:
                    record = json.loads(line)
                except json.JSONDecodeError:
                    record = None
                rows.append((line, record if isinstance(record, dict) else None))
    except FileNotFoundError:
        return []
    return rows


def read_metrics(path: PathLike) -> list[dict[str, Any]]:
    """The JSON objects of a ``metrics.jsonl`` file (or of the run folder holding it), in order; a missing file
    gives [], a line cut by a kill is skipped."""
    path = Path(path)
    if path.is_dir():
        path = path / METRICS_NAME
    return [record for _, record in metrics_lines(path) if record is not None]


def eval_lines(rows: Iterable[dict[str, Any]]) -> list[dict[str, Any]]:
    """The evaluation lines (``"kind": "eval"``) of a run's metrics, sorted by ``env_steps``."""
    return sorted((r for r in rows if r.get("kind") == "eval"), key=lambda r: r["env_steps"])


def read_evals(folder: PathLike) -> list[dict[str, Any]]:
    """The evaluation lines of the run in ``folder``, sorted by ``env_steps`` ([] before the first)."""
    return eval_lines(read_metrics(Path(folder) / METRICS_NAME))


def read_config(folder: PathLike) -> dict[str, Any]:
    """The folder's ``config.json`` as a dict (``OSError`` when missing, ``ValueError`` when not JSON)."""
    return json.loads((Path(folder) / CONFIG_NAME).read_text())


def read_final_test(folder: PathLike) -> dict[str, Any] | None:
    """The run's ``final_test.json`` (None where it has none). In an archived run folder (one with
    ``archive.json``) the file's sha256 must be the one the archive recorded: a changed copy raises ``ValueError``."""
    path = Path(folder) / FINAL_TEST_NAME
    if not path.is_file():
        return None
    data = path.read_bytes()
    manifest = Path(folder) / ARCHIVE_MANIFEST
    if manifest.is_file():
        recorded = json.loads(manifest.read_text()).get("sha256", {}).get(FINAL_TEST_NAME)
        if recorded is not None and hashlib.sha256(data).hexdigest() != recorded:
            raise ValueError(f"{str(path)!r} differs from the sha256 its archive.json recorded; re-archive the run "
                             f"or restore the file.")
    return json.loads(data)


def has_checkpoint(folder: PathLike) -> bool:
    """The folder holds a ``checkpoint.pt``."""
    return (Path(folder) / CHECKPOINT_NAME).is_file()


def budget_stop(rows: list[dict[str, Any]]) -> float | None:
    """The wall-clock budget (seconds) a run stopped at: its metrics end with a ``budget_stop`` line at the env
    steps of its last evaluation; else None."""
    evals = eval_lines(rows)
    stop = rows[-1] if rows and rows[-1].get("kind") == "budget_stop" else None
    return float(stop["max_wall_s"]) if stop and evals and stop["env_steps"] == evals[-1]["env_steps"] else None


def reached_budget(last_eval: dict[str, Any], steps: int, hours: float | None) -> bool:
    """A run whose last evaluation is ``last_eval`` reached ``steps`` env steps, or ``hours`` of wall clock if
    given."""
    by_hours = hours is not None and last_eval.get("wall_s", 0.0) >= 3600.0 * hours
    return last_eval["env_steps"] >= steps or by_hours


# ------------------------------------------------------------------------------------------------------------------
# Status and the lock
# ------------------------------------------------------------------------------------------------------------------
_HELD_LOCKS: dict[Path, int] = {}
"""Run folders whose lock this process holds, with how many ``run_lock`` blocks hold it (the lock is reentrant within
a process: a sweep worker that holds it may call ``train``, which takes it too)."""


class RunFolderBusy(OSError):
    """Another process holds the run folder's lock: it is training, resuming or testing that run now."""


@contextmanager
def run_lock(folder: PathLike) -> Iterator[bool]:
    """Hold an exclusive ``flock`` on ``folder/.sweep.lock`` (released when the process ends, even by SIGKILL, so a
    dead process never leaves a stale lock); yields False when another process holds it. Reentrant: a block inside
    another of the same process on the same folder yields True at once."""
    import fcntl

    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    key = folder.resolve()
    if _HELD_LOCKS.get(key):
        _HELD_LOCKS[key] += 1
        try:
            yield True
        finally:
            _HELD_LOCKS[key] -= 1
        return
    fd = os.open(folder / LOCK_NAME, os.O_RDWR | os.O_CREAT, 0o644)
    try:
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            yield False
            return
        _HELD_LOCKS[key] = 1
        try:
            yield True
        finally:
            del _HELD_LOCKS[key]
            fcntl.flock(fd, fcntl.LOCK_UN)
    finally:
        os.close(fd)


@contextmanager
def writing_run(folder: PathLike, what: str) -> Iterator[None]:
    """Hold ``folder``'s lock for ``what`` (one writer per run folder), or raise ``RunFolderBusy`` with one sentence
    before anything in the folder has changed."""
    with run_lock(folder) as mine:
        if not mine:
            raise RunFolderBusy(f"another process is writing to the run folder {str(folder)!r} (it holds "
                                f"{str(Path(folder) / LOCK_NAME)!r}), so {what} would mix two writers; wait for it "
                                f"to finish or choose another folder.")
        yield


def is_locked(folder: PathLike) -> bool:
    """Another process holds the folder's lock (it is training the run now)."""
    if not (Path(folder) / LOCK_NAME).exists():
        return False
    with run_lock(folder) as mine:
        return not mine


def run_status(folder: PathLike, steps: int, hours: float | None = None, check_lock: bool = True) -> str:
    """One of ``STATUSES`` for the run in ``folder`` configured for ``steps`` env steps.

    ``"budget-stopped"``: with ``hours``, its last evaluation's ``wall_s`` reached them; without, its metrics end
    with a ``budget_stop`` line. ``check_lock=False`` skips the lock (for the process that holds it)."""
    if check_lock and is_locked(folder):
        return RUNNING
    rows = read_metrics(Path(folder) / METRICS_NAME)
    evals = eval_lines(rows)
    if evals and evals[-1]["env_steps"] >= steps:
        return FINISHED
    if evals and (reached_budget(evals[-1], steps, hours) if hours is not None else budget_stop(rows) is not None):
        return BUDGET_STOPPED
    return INTERRUPTED if has_checkpoint(folder) else NEW


# ------------------------------------------------------------------------------------------------------------------
# Archive: a finished run's small files, kept in the repository
# ------------------------------------------------------------------------------------------------------------------
ARCHIVE_FILES: tuple[str, ...] = (CONFIG_NAME, PROVENANCE_NAME, METRICS_NAME, FINAL_TEST_NAME)
"""What an archived run keeps: everything the tables, curves and chapters read, not the checkpoint."""
ARCHIVE_MANIFEST = "archive.json"
"""Written in each archived run folder: source folder, time, and the sha256 of every archived file."""


def _archived_unchanged(target: Path, source: Path, sha: dict[str, str]) -> bool:
    """Whether ``target`` already holds an archive of ``source`` whose files have the sha256 ``sha``."""
    try:
        manifest = json.loads((target / ARCHIVE_MANIFEST).read_text())
    except (OSError, json.JSONDecodeError):
        return False
    return (manifest.get("source") == os.fspath(source) and manifest.get("sha256") == sha
            and all((target / name).is_file() and file_sha256(target / name) == digest for name, digest in sha.items()))


def _check_final_test_is_of_checkpoint(folder: Path, final_test: bytes) -> None:
    """Raise ``ValueError`` when the cached final test of the run ``folder`` is not of that run: the folder still
    holds a checkpoint other than the one the test was made with (replaced or copied in afterwards), or the test
    names another run id than the folder's ``provenance.json`` (a test copied in with its checkpoint). Archiving
    would ship a test of another policy. ``evaluation.final_test`` checks that a checkpoint belongs to its folder
    before it tests it and records its run id, so a test that passes both checks is of this run (tests written
    before run ids were recorded are checked by the sha256 alone)."""
    try:
        test = json.loads(final_test)
        tested, tested_run = test.get("checkpoint_sha256"), test.get("run_id")
    except (json.JSONDecodeError, AttributeError):
        tested, tested_run = None, None
    if (folder / CHECKPOINT_NAME).is_file() and tested != file_sha256(folder / CHECKPOINT_NAME):
        raise ValueError(f"the final test in {str(folder)!r} is not of the checkpoint now in that folder, so it "
                         f"cannot be archived as that run's; aggregate the runs again (which tests the checkpoint "
                         f"after checking it belongs there) or put the run's own checkpoint back.")
    mine = provenance_run_id(folder)
    if tested_run is not None and mine is not None and tested_run != mine:
        raise ValueError(f"the final test in {str(folder)!r} is of another run (run id {str(tested_run)[:12]}...) "
                         f"than the folder's ({str(mine)[:12]}...), so it cannot be archived as that run's; put the "
                         f"run's own checkpoint back and aggregate again.")


def provenance_run_id(folder: PathLike) -> str | None:
    """The run id in ``folder``'s provenance.json, or None where there is none or it cannot be read."""
    try:
        value = json.loads((Path(folder) / PROVENANCE_NAME).read_text()).get("run_id")
    except (OSError, json.JSONDecodeError, AttributeError):
        return None
    return value if isinstance(value, str) else None


def archive_runs(root: PathLike, dest: PathLike, only_changed: bool = False) -> list[Path]:
    """Copy every finished, final-tested run folder below ``root`` (one holding ``final_test.json``) to the same
    relative path below ``dest``, with ``ARCHIVE_FILES`` only (a few kB, where the checkpoint is 100 MB) and an
    ``archive.json`` of their sha256. Aggregating ``dest`` then gives the same tables as ``root``: the final test is
    read from its cache (``evaluation.final_test``). A run folder is machine-local and dies with its checkout; the
    archive is committed. A folder whose checkpoint is not the one its final test was made with is refused
    (``ValueError``). Returns the archived folders; one whose files and source are unchanged is left as it is
    (its manifest keeps the time it was first archived), so re-archiving a root makes no diff; with
    ``only_changed`` such folders are left out of the returned list, which then names only the copies written now."""
    root, dest = Path(root), Path(dest)
    if not root.is_dir():
        raise ValueError(f"{str(root)!r} is not a folder of runs.")
    archived = []
    for cfg in sorted(root.rglob(CONFIG_NAME)):
        folder = cfg.parent
        if not (folder / FINAL_TEST_NAME).is_file():
            continue
        with run_lock(folder) as mine:  # a run another process is writing is left for a later archive
            if not mine:
                continue
            files = {name: (folder / name).read_bytes() for name in ARCHIVE_FILES if (folder / name).is_file()}
            _check_final_test_is_of_checkpoint(folder, files[FINAL_TEST_NAME])
        target = dest / folder.relative_to(root)
        sha = {name: hashlib.sha256(data).hexdigest() for name, data in files.items()}
        if _archived_unchanged(target, folder, sha):
            if not only_changed:
                archived.append(target)
            continue  # the same files from the same source: leave the copy and its manifest's time as they are
        archived.append(target)
        target.mkdir(parents=True, exist_ok=True)
        for name, data in files.items():
            tmp = temp_path(target / name)
            tmp.write_bytes(data)
            os.replace(tmp, target / name)
        write_json_atomic(target / ARCHIVE_MANIFEST, {
            "source": os.fspath(folder), "archived": time.strftime("%Y-%m-%dT%H:%M:%S%z"), "sha256": sha})
    return archived


__all__ = ["ARCHIVE_FILES", "ARCHIVE_MANIFEST", "BUDGET_STOPPED", "CHECKPOINT_NAME", "CODE_PATHS", "CONFIG_NAME", "FINAL_TEST_EPISODES", "FINAL_TEST_NAME", "read_final_test",
           "FINAL_TEST_SEED_OFFSET", "FINISHED",
           "INTERRUPTED", "LOCK_NAME", "METRICS_NAME", "NEW", "PROVENANCE_NAME", "RUNNING", "STATUSES",
           "append_metrics", "archive_runs", "budget_stop", "check_output_file", "config_sha256", "edited_config", "eval_lines",
           "file_sha256", "git_commit", "has_checkpoint", "is_locked", "metrics_lines", "metrics_mark",
           "metrics_mark_now", "read_config", "read_evals", "read_metrics", "reached_budget", "remove_stale_temps",
           "RunFolderBusy", "run_lock", "run_provenance", "writing_run", "run_status", "write_json_atomic"]
