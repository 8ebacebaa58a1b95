"""A grid of training runs (tasks x methods x obs x action dims x seeds), run in parallel, resumable, aggregated.

    python -m ddpgfd_core sweep --tasks pick_and_place stack --methods ours her --seeds 0-4 --obs state \\
        --steps 200000 --out runs/sweep [--action-dims 4 5] [--workers 2] [--backend local|ray] [--set KEY=VALUE]

Each run has its own folder ``<out>/<task>_<method>_<obs>_<A>d_s<seed>`` (``A`` = action dims). Before running, a
run is classified from its folder:

- *finished*: the last evaluation line of ``metrics.jsonl`` has ``env_steps >= steps`` (or, with ``hours``, a
  ``wall_s`` of at least that many hours: the run used its wall-clock budget): skipped;
- *interrupted*: ``checkpoint.pt`` exists but the run is not finished: continued with ``train.resume``, which
  picks up exactly where the checkpoint stopped;
- *new*: anything else: started with ``train.train``.

An existing run whose ``config.json`` differs from what the sweep would configure (another ``--steps`` or
``--set``) is refused before anything starts, so one folder never mixes two settings. So the same command can be
repeated (after a crash, a reboot, in another session) until every run is finished. A run that fails (an
exception, a crashed worker) does not stop the others: its error is recorded, the sweep goes on, and
``run_sweep`` reports the failures at the end (the CLI then exits with status 1). Every outcome is also appended
to ``<out>/sweep_log.jsonl``. A worker that finishes a run also runs its final test (``evaluation.final_test``: the
last checkpoint on ``final_episodes`` new episodes, cached in the run folder). Afterwards
``ddpgfd_core.analysis.results.aggregate``, passed in by the caller, writes the summary, curves and tables.

Backends:

- ``local`` (default): ``workers`` processes at a time, each run in a fresh process started with the ``spawn``
  context (so a crash of one run cannot take down the sweep), each with one torch thread.
- ``ray``: each run is a ``ray.remote`` task (``num_cpus``/``num_gpus`` per run) calling the same ``run_one``;
  ``ray.init(address=address)`` connects to a cluster (None starts a local instance whose workers run at the
  sweep's own priority, ``RAY_SYSTEM_CONFIG``; an already initialised Ray is used as it is). The run folders must be on a file system that every Ray node sees at the same path. Ray is
  an optional extra: ``pip install -e '.[ray]'``.

Two sweeps on the same run at once are kept apart by a lock file per run folder (``.sweep.lock``, ``flock``): the
second one reports the run as busy instead of training it twice (busy is not a failure: the other process is
training it). SIGINT, SIGTERM or SIGHUP to a sweep is passed on to its runs, which checkpoint and stop as on
Ctrl-C (the Ray backend cancels its tasks without force, and Ray interrupts each running one with SIGINT).
"""

from __future__ import annotations

import json
import os
import platform
import sys
import time
import traceback
from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager
from pathlib import Path
from typing import Any

from ddpgfd_core.presets import RunConfig
from ddpgfd_core.run.runs import (BUDGET_STOPPED, CONFIG_NAME, FINISHED, INTERRUPTED, LOCK_NAME,
                              NEW, has_checkpoint, read_config, read_evals, reached_budget)
from ddpgfd_core.run.runs import run_lock as _run_lock
from ddpgfd_core.run.runs import run_status as folder_status
from ddpgfd_core.run.grid import Grid, RunSpec

BACKENDS = ("local", "ray")
RAY_VERSION = "2.60.0"
"""The Ray version pinned by the ``ray`` extra of pyproject.toml."""
LOG_NAME = "sweep_log.jsonl"
_IGNORED_CONFIG_FIELDS = {("train", "progress"), ("train", "checkpoint_every"), ("train", "checkpoint_minutes")}
"""Config fields that may differ between an existing run and the sweep without refusing it (they change how
often a run shows progress or saves, not what it learns)."""


# ------------------------------------------------------------------------------------------------------------------
# One run
# ------------------------------------------------------------------------------------------------------------------
def _config_differences(stored: dict[str, Any], expected: dict[str, Any], prefix: str = "") -> list[str]:
    """``section.field`` names whose values differ, over the keys both hold (a field added later is no clash)."""
    diffs = []
    for key in sorted(set(stored) & set(expected)):
        a, b = stored[key], expected[key]
        path = f"{prefix}.{key}" if prefix else key
        if isinstance(a, dict) and isinstance(b, dict) and prefix == "":
            diffs += _config_differences(a, b, key)
        elif tuple(path.split(".", 1)) not in _IGNORED_CONFIG_FIELDS and a != b:
            diffs.append(f"{path} is {a!r}, the sweep's {b!r}")
    return diffs


def run_status(spec: RunSpec) -> str:
    """``"finished"``, ``"interrupted"`` or ``"new"`` (see the module docstring), from ``runs.run_status`` (a run
    stopped at the sweep's ``hours`` is finished; one stopped at another budget is resumed). An existing run
    configured otherwise than ``spec`` raises ``ValueError``. The caller holds the run's lock."""
    folder = Path(spec.folder)
    status = folder_status(folder, spec.steps, spec.hours, check_lock=False)
    if (read_evals(folder) or has_checkpoint(folder)) and (folder / CONFIG_NAME).exists():
        try:
            stored = read_config(folder)
        except json.JSONDecodeError:
            stored = {}
        try:  # every field, those the stored file lacks as the value that reproduces that run (its legacy default)
            stored = RunConfig.from_dict(stored).to_dict()
        except ValueError:
            pass
        diffs = _config_differences(stored, spec.config_dict())
        if diffs:
            raise ValueError(f"{str(folder)!r} holds a run configured otherwise than this sweep ("
                             + "; ".join(diffs[:3]) + "), so use another --out or the run's own settings.")
    if status == FINISHED or (status == BUDGET_STOPPED and spec.hours is not None):
        return FINISHED
    return NEW if status == NEW else INTERRUPTED


def _done(last_eval: dict[str, Any], spec: RunSpec) -> bool:
    """The run reached its env steps, or its wall-clock budget when it has one."""
    return reached_budget(last_eval, spec.steps, spec.hours)


def _result(spec: RunSpec, **fields: Any) -> dict[str, Any]:
    base = {"name": spec.name, "folder": spec.folder, "status": None, "action": None, "ok": False, "error": None,
            "env_steps": None, "success_rate": None, "final_test": None, "seconds": 0.0, "host": platform.node(),
            "pid": os.getpid()}
    return {**base, **fields}


def _error_text(exc: BaseException) -> str:
    return f"{type(exc).__name__}: {exc}"


def run_one(spec: RunSpec, threads: int = 1) -> dict[str, Any]:
    """Bring one run to ``spec.steps`` env steps: skip it if finished, resume it if interrupted, else start it; then
    run its final test (``spec.final_episodes``).

    Never raises for a failing run: returns a dict with ``name``, ``folder``, ``status`` (before: new,
    interrupted, finished), ``action`` (started, resumed, skipped, interrupted, busy, failed), ``ok``, ``error``
    (one line, or None), ``traceback`` (failures only), ``env_steps`` (of the last evaluation, or trained so far if
    interrupted), ``success_rate`` (last evaluation), ``final_test`` (its success rate, once the run finished here),
    ``seconds`` (wall clock), ``host``, ``pid``. Sets ``threads``
    torch threads first (and ``OMP_NUM_THREADS`` if unset).
    """
    start = time.perf_counter()
    os.environ.setdefault("OMP_NUM_THREADS", str(threads))
    status = None
    try:
        import torch

        torch.set_num_threads(threads)
        from ddpgfd_core.run import train
        from ddpgfd_core.run.evaluation import final_test

        folder = Path(spec.folder)
        with _run_lock(folder) as locked:
            if not locked:
                return _result(spec, action="busy", seconds=time.perf_counter() - start,
                               error=f"another process holds {str(folder / LOCK_NAME)!r}, so this run is being "
                                     f"trained elsewhere.")
            status = run_status(spec)
            if status == "finished":
                summary = None
                action = "skipped"
            elif status == "interrupted":
                action = "resumed"
                summary = train.resume(folder, max_hours=spec.hours)
            else:
                action = "started"
                summary = train.train(task=spec.task, method=spec.method, obs=spec.obs, steps=spec.steps,
                                      seed=spec.seed, out=folder, action_dims=spec.action_dims, max_hours=spec.hours,
                                      **spec.overrides)
        evals = read_evals(folder)
        last = evals[-1] if evals else {}
        fields: dict[str, Any] = {"status": status, "action": action, "env_steps": last.get("env_steps"),
                                  "success_rate": last.get("success_rate"), "seconds": time.perf_counter() - start}
        if summary is not None and summary.get("interrupted"):
            fields.update(action="interrupted", env_steps=summary["env_steps"])
            return _result(spec, **fields, error=f"interrupted at {summary['env_steps']} env steps "
                                                 f"({summary.get('signal') or 'SIGINT'}); the next sweep resumes it.")
        if not evals or not _done(last, spec):
            return _result(spec, **fields, error=f"stopped at {last.get('env_steps', 0)} of {spec.steps} env steps "
                                                 f"without an error.")
        if spec.final_episodes:  # here, so that the workers test in parallel; aggregation finds it cached
            test = final_test(folder, spec.seed, spec.final_episodes)
            fields.update(final_test=None if test is None else test["success_rate"],
                          seconds=time.perf_counter() - start)
        return _result(spec, **fields, ok=True)
    except Exception as exc:  # noqa: BLE001 -- one failing run must not stop the sweep
        return _result(spec, status=status, action="failed", error=_error_text(exc),
                       traceback=traceback.format_exc()[-4000:], seconds=time.perf_counter() - start)


# ------------------------------------------------------------------------------------------------------------------
# Backends
# ------------------------------------------------------------------------------------------------------------------
def _child(spec: RunSpec, conn: Any, threads: int, parent: int) -> None:
    """Entry point of a local worker process: run ``spec`` and send the result back.

    The worker leaves the sweep's process group, so that a terminal's Ctrl-C reaches only the sweep, which passes it
    on once (a run that received it twice would stop without its checkpoint); and it asks the kernel for SIGTERM
    when the sweep dies, however it dies, so it checkpoints and stops instead of training on as an orphan."""
    import signal

    try:
        os.setpgrp()
    except OSError:
        pass
    _term_when_parent_dies()
    if os.getppid() != parent:  # the sweep died before the request was in place
        os.kill(os.getpid(), signal.SIGTERM)
    try:
        conn.send(run_one(spec, threads))
    except (BrokenPipeError, EOFError, OSError):  # the sweep is gone: its result has no reader, the run its checkpoint
        pass
    finally:
        conn.close()


def _term_when_parent_dies() -> None:
    """Linux ``prctl(PR_SET_PDEATHSIG, SIGTERM)`` for this process (elsewhere nothing)."""
    import ctypes
    import signal

    if not sys.platform.startswith("linux"):
        return
    try:
        ctypes.CDLL(None, use_errno=True).prctl(1, int(signal.SIGTERM), 0, 0, 0)  # 1 = PR_SET_PDEATHSIG
    except (OSError, AttributeError):
        pass


STOP_SIGNALS = ("SIGINT", "SIGTERM", "SIGHUP")
"""The signals a local sweep passes on to its runs (each checkpoints and stops) before it stops itself."""


@contextmanager
def _on_stop_signals(handler: Callable[[int, Any], None]) -> Iterator[None]:
    """``handler`` for each of ``STOP_SIGNALS`` while the block runs (main thread only; a signal the process ignores,
    as nohup's SIGHUP, stays ignored); the previous handlers afterwards."""
    import signal
    import threading

    signums = [getattr(signal, name) for name in STOP_SIGNALS if hasattr(signal, name)]
    previous = {s: signal.signal(s, handler) for s in signums if signal.getsignal(s) is not signal.SIG_IGN} \
        if threading.current_thread() is threading.main_thread() else {}
    try:
        yield
    finally:
        for s, old in previous.items():
            signal.signal(s, signal.SIG_DFL if old is None else old)


def _run_local(specs: Sequence[RunSpec], workers: int, threads: int,
               on_result: Callable[[dict[str, Any]], None]) -> str | None:
    """Each run in its own ``spawn``ed process, ``workers`` at a time. On SIGINT, SIGTERM or SIGHUP the signal is
    passed on to every running run (each checkpoints and stops), no new run starts, and the running ones are waited
    for; a second signal stops the sweep at once (its runs still get SIGTERM from the kernel as it dies). Returns the
    name of the first such signal, or None."""
    import signal

    active: dict[Any, tuple[Any, Any, RunSpec]] = {}  # sentinel -> (process, receiving end, spec)
    stopped: list[str] = []

    def stop(signum: int, frame: Any) -> None:
        stopped.append(signal.Signals(signum).name)
        for proc, _, _ in list(active.values()):
            if proc.is_alive():
                try:
                    os.kill(proc.pid, signum)
                except ProcessLookupError:
                    pass
        raise KeyboardInterrupt

    with _on_stop_signals(stop):
        _wait_local(specs, workers=workers, threads=threads, on_result=on_result, active=active)
    return stopped[0] if stopped else None


def _wait_local(specs: Sequence[RunSpec], *, workers: int, threads: int, on_result: Callable[[dict[str, Any]], None],
                active: dict[Any, tuple[Any, Any, RunSpec]]) -> None:
    """The loop of ``_run_local``: ``active`` (sentinel -> (process, receiving end, spec)) is shared with its
    SIGTERM handler."""
    import multiprocessing as mp
    from multiprocessing.connection import wait

    ctx = mp.get_context("spawn")
    queue = list(specs)
    received: dict[Any, dict[str, Any]] = {}  # sentinel -> result
    stopping = False
    while (queue and not stopping) or active:
        while queue and not stopping and len(active) < workers:
            spec = queue.pop(0)
            recv, send = ctx.Pipe(duplex=False)
            proc = ctx.Process(target=_child, args=(spec, send, threads, os.getpid()), name=f"sweep:{spec.name}",
                               daemon=False)
            proc.start()
            send.close()
            active[proc.sentinel] = (proc, recv, spec)
        conns = {v[1]: s for s, v in active.items() if s not in received}
        try:
            ready = wait(list(active) + list(conns))
        except KeyboardInterrupt:
            if stopping:
                raise
            stopping = True
            for spec in queue:
                on_result(_result(spec, action="not started", error="not started: the sweep was interrupted."))
            queue = []
            continue
        for obj in ready:
            if obj in conns:  # a result (or end of file from a dead worker)
                try:
                    received[conns[obj]] = obj.recv()
                except EOFError:
                    received[conns[obj]] = {}
        for obj in ready:
            if obj in active:
                proc, recv, spec = active.pop(obj)
                proc.join()
                result = received.pop(obj, None)
                if not result and recv.poll():
                    try:
                        result = recv.recv()
                    except EOFError:
                        result = None
                recv.close()
                if not result and stopping:  # a stop signal reached it before its run could answer it
                    result = _result(spec, action="interrupted", error=f"stopped by a signal (exit code "
                                                                       f"{proc.exitcode}) before its run could "
                                                                       f"checkpoint; the next sweep resumes it.")
                on_result(result or _result(spec, action="failed", error=f"the worker process died with exit code "
                                                                         f"{proc.exitcode} before reporting."))


RAY_SYSTEM_CONFIG: dict[str, Any] = {"worker_niceness": 0}
"""The settings of a Ray instance the sweep starts itself. Ray starts its workers at niceness 15 by default, so that
beside any other work (a second sweep, a notebook, the tests) a run gets almost no CPU: importing torch in a worker
took 65 s instead of 3.7 s beside two training processes on a 2-core machine. A run is the work, so its worker runs
at the niceness of the sweep that started it. (To start a cluster by hand with the same setting:
``ray.init(_system_config={"worker_niceness": 0})`` or ``RAY_worker_niceness=0 ray start --head``.)"""


def _ray_module() -> Any:
    try:
        import ray
    except ImportError:
        raise ValueError(f"the Ray backend needs Ray, which is not installed; install it with "
                         f"pip install -e '.[ray]' (or pip install ray=={RAY_VERSION}).") from None
    return ray


def _run_ray(specs: Sequence[RunSpec], *, address: str | None, num_cpus: float, num_gpus: float, threads: int,
             on_result: Callable[[dict[str, Any]], None]) -> str | None:
    """Each run a ``ray.remote`` task; results reported as they arrive. On SIGINT, SIGTERM or SIGHUP every task is
    cancelled without force: Ray delivers SIGINT to a running task, whose run checkpoints and stops (``StopFlag``),
    and drops the tasks not yet started; the running ones are waited for. A second signal force-cancels them (each
    keeps its last regular checkpoint). Returns the name of the first such signal, or None."""
    import signal

    ray = _ray_module()
    stopped: list[str] = []

    def stop(signum: int, frame: Any) -> None:
        stopped.append(signal.Signals(signum).name)
        raise KeyboardInterrupt

    started_here = not ray.is_initialized()
    if started_here:
        if address is None:  # a local instance of our own: its workers at the sweep's own priority
            ray.init(_system_config=RAY_SYSTEM_CONFIG)
        else:  # a running cluster keeps the settings it was started with
            ray.init(address=address)
    try:
        with _on_stop_signals(stop):
            task = ray.remote(num_cpus=num_cpus, num_gpus=num_gpus, max_retries=0)(run_one)
            refs = {task.remote(spec, threads): spec for spec in specs}
            pending = list(refs)
            while pending:
                try:
                    done, pending = ray.wait(pending, num_returns=1)
                except KeyboardInterrupt:
                    for ref in pending:
                        ray.cancel(ref, force=len(stopped) > 1)
                    continue
                for ref in done:
                    try:
                        result = ray.get(ref)
                    except ray.exceptions.TaskCancelledError:  # cancelled by a stop signal before it started
                        result = _result(refs[ref], action="not started",
                                         error="not started: the sweep was interrupted.")
                    except ray.exceptions.RayError as exc:  # the worker died, or Ray itself failed
                        first = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
                        action = "interrupted" if stopped else "failed"
                        result = _result(refs[ref], action=action, error=f"{type(exc).__name__}: {first}")
                    on_result(result)
    finally:
        if started_here:
            ray.shutdown()
    return stopped[0] if stopped else None


# ------------------------------------------------------------------------------------------------------------------
# The sweep
# ------------------------------------------------------------------------------------------------------------------
def _check_positive(name: str, value: Any, integer: bool) -> None:
    kind = int if integer else (int, float)
    if isinstance(value, bool) or not isinstance(value, kind) or value < (1 if integer else 0):
        raise ValueError(f"{name}={value!r} is not allowed; use " + ("an integer >= 1." if integer else
                                                                      "a number >= 0."))


def run_sweep(grid: Grid, workers: int = 2, backend: str = "local", ray_address: str | None = None,
              ray_cpus_per_run: float = 1.0, ray_gpus_per_run: float = 0.0, threads: int = 1,
              aggregate: Callable[[Path], dict[str, Any]] | None = None,
              echo: Callable[[str], None] | None = print) -> dict[str, Any]:
    """Run every unfinished run of ``grid``, then call ``aggregate(grid.out)`` (None: skip), which the caller
    supplies from the analysis layer above this one (``cli sweep`` passes ``analysis.results.aggregate`` with its
    ``--results`` folder): the sweep runs, it does not read results.

    ``workers``: parallel processes of the local backend; ``threads``: torch threads per run; ``echo``: called
    with one line per run as it ends (None: quiet). Returns ``{"runs": [run_one results in completion order],
    "counts": {action: n}, "failed": [names of runs not brought to their steps, busy and interrupted ones aside],
    "busy": [names of runs another process holds, so trains], "interrupted": [names of runs a signal stopped or kept
    from starting], "signal": the signal that stopped the sweep or None (then nothing is aggregated), "summary":
    aggregate's record or None}``. A bad argument, or an existing run configured otherwise, raises ``ValueError`` before any run starts.
    """
    if backend not in BACKENDS:
        raise ValueError(f"backend {backend!r} is not known; use one of " + ", ".join(map(repr, BACKENDS)) + ".")
    _check_positive("workers", workers, integer=True)
    _check_positive("threads", threads, integer=True)
    _check_positive("ray_cpus_per_run", ray_cpus_per_run, integer=False)
    _check_positive("ray_gpus_per_run", ray_gpus_per_run, integer=False)
    if backend == "ray":
        _ray_module()  # fail before anything starts
    specs = grid.runs()
    statuses = {spec.name: run_status(spec) for spec in specs}  # refuses mismatched runs up front
    out = Path(grid.out)
    out.mkdir(parents=True, exist_ok=True)
    results: list[dict[str, Any]] = []
    todo = []
    for spec in specs:
        if statuses[spec.name] == "finished":  # skipped here, without starting a worker
            last = read_evals(spec.folder)[-1]
            results.append(_result(spec, status="finished", action="skipped", ok=True, env_steps=last["env_steps"],
                                   success_rate=last["success_rate"]))
            _log(out, results[-1], echo)
        else:
            todo.append(spec)

    def on_result(result: dict[str, Any]) -> None:
        results.append(result)
        _log(out, result, echo)

    stopped_by = None
    if todo:
        if backend == "local":
            stopped_by = _run_local(todo, workers, threads, on_result)
        else:
            stopped_by = _run_ray(todo, address=ray_address, num_cpus=ray_cpus_per_run, num_gpus=ray_gpus_per_run,
                                  threads=threads, on_result=on_result)
    counts: dict[str, int] = {}
    for r in results:
        counts[r["action"]] = counts.get(r["action"], 0) + 1
    busy = [r["name"] for r in results if r["action"] == "busy"]  # trained by another process, not failed
    # stopped by a signal (checkpointed, or never started): not failures; the next sweep resumes them
    interrupted = [r["name"] for r in results if r["action"] in ("interrupted", "not started")]
    failed = [r["name"] for r in results if not r["ok"] and r["action"] != "busy" and r["name"] not in interrupted]
    summary = None
    if aggregate is not None and stopped_by is None:  # a stopped sweep leaves the aggregation to the next one
        summary = aggregate(out)
    return {"runs": results, "counts": counts, "failed": failed, "busy": busy, "interrupted": interrupted,
            "signal": stopped_by, "summary": summary}


def _log(out: Path, result: dict[str, Any], echo: Callable[[str], None] | None) -> None:
    """Append ``result`` to ``<out>/sweep_log.jsonl`` and echo one line."""
    line = {"time": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
            **{k: v for k, v in result.items() if k != "traceback"}}
    with open(out / LOG_NAME, "a") as f:
        f.write(json.dumps(line) + "\n")
    if echo is not None:
        text = f"{result['name']}: {result['action']}"
        if result.get("env_steps") is not None:
            text += f", {result['env_steps']} env steps"
        if result.get("success_rate") is not None:
            text += f", success {result['success_rate']:.2f}"
        if result.get("seconds"):
            text += f", {result['seconds']:.1f} s"
        if result.get("error"):
            text += f" -- {result['error']}"
        echo(text)


__all__ = ["BACKENDS", "RAY_VERSION", "run_one", "run_status", "run_sweep"]
