"""Command line: ``python -m ddpgfd_core <command> ...`` (also installed as ``ddpgfd``).

Commands:
    book    open the notebooks in JupyterLab, or (headless) execute them all in order
    demos   record scripted demonstrations to a demo file (``ddpgfd_core.run.demos``)
    train   train an agent (``ddpgfd_core.run.train``)
    resume  continue a training run from its last checkpoint
    eval    evaluate a checkpoint or exported policy; the last line printed is one JSON object
    export  write a run's actor (with its input normalisers) to a small policy file that eval loads
    sweep   run a grid of runs (tasks x methods x obs x action dims x seeds), resumable, in parallel
            (``ddpgfd_core.run.sweep``), then aggregate them into summary.json, curves and the paper's tables

Bad arguments (and every other error a user can cause: files, folders, checkpoints, demo files) end with one
sentence on stderr and exit status 2; a run that diverges ends with one sentence and status 1. ``train`` and
``resume`` print their summary as one JSON line; a run stopped by Ctrl-C (SIGINT) or SIGTERM checkpoints, says so
on stderr and exits with 128 + the signal's number (130, 143).
"""

from __future__ import annotations

import argparse
import errno
import json
import os
import shlex
import signal
import sys
from collections.abc import Callable
from typing import Any

from ddpgfd_core.book.runtime import SIZES
from ddpgfd_core.presets import ABLATIONS, METHODS
from ddpgfd_core.envs import ACTION_DIMS, KUKA_ENV_IDS, OBS_MODES, TOY_ENV_IDS
from ddpgfd_core.run.sweep import BACKENDS


def _demos(args: argparse.Namespace) -> int:
    import time

    from ddpgfd_core.run.demos import DemoSet, SaveSchedule, check_output_file, collect_demos, load_demos, save_demos
    from ddpgfd_core.run.loop_state import StopFlag

    check_output_file(args.out)  # before minutes of recording
    extra = {}
    if args.split is not None:
        if args.task != "irregular":
            raise ValueError(f"--split is only for the irregular task (its train and test objects); leave it out "
                             f"for {args.task}.")
        extra["split"] = args.split
    recorded = None
    if args.resume:
        if not os.path.exists(args.out):
            raise ValueError(f"--resume continues the recording in {args.out!r}, which does not exist; leave "
                             f"--resume out to start one.")
        recorded = load_demos(args.out, check_manifest=False)  # a kill between file and manifest: a stale manifest
    command = "python -m ddpgfd_core " + " ".join(shlex.quote(a) for a in sys.argv[1:])
    schedule = SaveSchedule(args.save_seconds)

    def save_now_and_then(so_far: DemoSet) -> None:
        if schedule.due():
            started = time.monotonic()
            save_demos(so_far, args.out, command=command)
            schedule.wrote(started)

    with StopFlag() as flag:  # SIGINT, SIGTERM, SIGHUP: keep the episodes so far, as a valid file
        demos = collect_demos(args.task, args.action_dims, args.episodes, args.seed, progress=not args.quiet,
                              should_stop=lambda: flag.stop, recorded=recorded, after_episode=save_now_and_then,
                              **extra)
    manifest = save_demos(demos, args.out, command=command)
    print(json.dumps({k: manifest[k] for k in ("file", "episodes", "successful_episodes", "success_rate", "sha256")}))
    if flag.stop:
        print(f"error: interrupted by {flag.signal} after {len(demos)} of {args.episodes} episodes; they are in "
              f"{args.out!r}, a valid demo file (add --resume to the same command to go on).", file=sys.stderr)
        return 128 + int(signal.Signals[flag.signal])
    return 0


def _add_demos(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("demos", help="record scripted demonstrations")
    p.add_argument("--task", required=True, choices=sorted(KUKA_ENV_IDS))
    p.add_argument("--action-dims", type=int, choices=ACTION_DIMS, default=5)
    p.add_argument("--episodes", type=int, required=True,
                   help="episodes to attempt, at most 100,000 (all are kept, with success flags; a stop signal keeps "
                        "those recorded so far as a valid file)")
    p.add_argument("--seed", type=int, required=True, help="seed from which every episode's seed is derived")
    p.add_argument("--out", required=True, help="path of the .npz demo file to write")
    p.add_argument("--split", choices=("train", "test"), default=None, help="object split (irregular task only)")
    p.add_argument("--resume", action="store_true",
                   help="continue the partial recording in --out (left by a stopped or killed run of the same "
                        "command); the finished file equals one uninterrupted recording")
    p.add_argument("--save-seconds", type=float, default=60.0,
                   help="while recording, write the episodes so far to --out about this often (default 60; never "
                        "more often than ten times a write takes), so a killed run loses at most that much")
    p.add_argument("--quiet", action="store_true")
    p.set_defaults(func=_demos)


def parse_overrides(pairs: list[str]) -> dict[str, object]:
    """``["batch_size=128", "demo_reward=sparse_last"]`` -> ``{"batch_size": 128, "demo_reward": "sparse_last"}``.

    Values are read as JSON when they parse (numbers, true/false, lists), else kept as strings.
    """
    out: dict[str, object] = {}
    for pair in pairs:
        key, sep, value = pair.partition("=")
        if not sep or not key:
            raise ValueError(f"--set takes key=value, got {pair!r}.")
        try:
            out[key] = json.loads(value)
        except json.JSONDecodeError:
            out[key] = value
    return out


OWN_OPTIONS = ("task", "method", "obs", "steps", "seed", "out", "max_hours", "ablations")
"""Settings ``train`` takes as its own options, not as ``--set``."""


def _report(summary: dict[str, object]) -> int:
    """Print a run's summary; an interrupted run also says so on stderr and gives 128 + the signal's number."""
    print(json.dumps(summary))
    if not summary.get("interrupted"):
        return 0
    name = str(summary.get("signal") or "SIGINT")
    print(f"error: interrupted by {name} at env step {summary['env_steps']}; the checkpoint "
          f"{summary['checkpoint']!r} holds it, so continue it with "
          f"'python -m ddpgfd_core resume {shlex.quote(str(summary['out']))}'.", file=sys.stderr)
    return 128 + int(signal.Signals[name])


def _train(args: argparse.Namespace) -> int:
    from ddpgfd_core.run import train

    overrides = parse_overrides(args.set)
    own = [k for k in overrides if k in OWN_OPTIONS]
    if own:
        raise ValueError(f"--set {own[0]}=... is not allowed; use the option --{own[0].replace('_', '-')} "
                         f"(or --ablate) instead.")
    return _report(train.train(task=args.task, method=args.method, obs=args.obs, steps=args.steps, seed=args.seed,
                               out=args.out, max_hours=args.hours, ablations=tuple(args.ablate), **overrides))


def _resume(args: argparse.Namespace) -> int:
    from ddpgfd_core.run import train

    return _report(train.resume(args.dir, max_hours=args.hours))


def _eval(args: argparse.Namespace) -> int:
    from ddpgfd_core.run import train

    result = train.evaluate(args.checkpoint, episodes=args.episodes, seed=args.seed)
    print(json.dumps(result))
    return 0


def _export(args: argparse.Namespace) -> int:
    from ddpgfd_core.run import train

    command = "python -m ddpgfd_core " + " ".join(shlex.quote(a) for a in sys.argv[1:])
    manifest = train.export_policy(args.checkpoint, args.out, command=command)
    print(json.dumps({k: manifest[k] for k in ("file", "bytes", "sha256", "env_steps")}))
    return 0


def _add_training(sub: argparse._SubParsersAction) -> None:
    tasks = sorted(KUKA_ENV_IDS) + sorted(TOY_ENV_IDS)
    p = sub.add_parser("train", help="train an agent")
    p.add_argument("--task", required=True, choices=tasks)
    p.add_argument("--method", default="ours", metavar="METHOD",
                   help="one of " + ", ".join(METHODS) + " (default ours), optionally followed by +ABLATION, "
                        "e.g. ours+no_bc")
    p.add_argument("--obs", choices=OBS_MODES, default=None,
                   help="what the actor sees (default: the method's own, state for all but aac; see ddpgfd_core.config)")
    p.add_argument("--steps", type=int, required=True, help="environment steps")
    p.add_argument("--seed", type=int, required=True)
    p.add_argument("--out", required=True, help="run folder (metrics, checkpoints)")
    p.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                   help="override a config field, e.g. --set demo_reward=sparse_last --set batch_size=128")
    p.add_argument("--ablate", action="append", default=[], metavar="NAME",
                   help="switch off one component (repeatable): " + ", ".join(ABLATIONS))
    p.add_argument("--hours", type=float, default=None,
                   help="wall-clock budget: evaluate, checkpoint and stop once the run has trained this long")
    p.set_defaults(func=_train)
    p = sub.add_parser("resume", help="continue a run from its last checkpoint")
    p.add_argument("dir")
    p.add_argument("--hours", type=float, default=None,
                   help="wall-clock budget of the whole run (earlier segments included)")
    p.set_defaults(func=_resume)
    p = sub.add_parser("eval", help="evaluate a checkpoint or an exported policy")
    p.add_argument("--checkpoint", required=True, help="checkpoint.pt, run folder, or exported policy file")
    p.add_argument("--episodes", type=int, default=20)
    p.add_argument("--seed", type=int, default=0)
    p.set_defaults(func=_eval)
    p = sub.add_parser("export", help="write a run's actor to a small policy file that eval loads")
    p.add_argument("--checkpoint", required=True, help="checkpoint.pt or run folder")
    p.add_argument("--out", required=True, help="policy file to write (a .manifest.json is written beside it)")
    p.set_defaults(func=_export)


def _sweep(args: argparse.Namespace) -> int:
    from ddpgfd_core.analysis.results import aggregate
    from ddpgfd_core.run.grid import Grid, parse_seeds
    from ddpgfd_core.run.sweep import run_sweep

    command = "python -m ddpgfd_core " + " ".join(shlex.quote(a) for a in sys.argv[1:])
    if args.aggregate_only:
        record = aggregate(args.out, args.results, last_k=args.last_k, command=command,
                           final_episodes=args.final_episodes)
        print(json.dumps({"entries": len(record["entries"]), "runs_found": record["runs_found"],
                          "results": args.results}))
        return 0
    missing = [flag for flag, value in (("--tasks", args.tasks), ("--methods", args.methods), ("--seeds", args.seeds),
                                        ("--steps", args.steps)) if value is None]
    if missing:
        raise ValueError(f"sweep needs {', '.join(missing)} (only --aggregate-only runs without them).")
    grid = Grid(tasks=args.tasks, methods=args.methods, seeds=parse_seeds(args.seeds), steps=args.steps, out=args.out,
                obs=args.obs, action_dims=args.action_dims, overrides=parse_overrides(args.set), hours=args.hours,
                final_episodes=args.final_episodes)
    report = run_sweep(grid, workers=args.workers, backend=args.backend, ray_address=args.ray_address,
                       ray_cpus_per_run=args.ray_cpus_per_run, ray_gpus_per_run=args.ray_gpus_per_run,
                       aggregate=None if args.results is None else lambda out: aggregate(
                           out, args.results, last_k=args.last_k, command=command, final_episodes=grid.final_episodes),
                       echo=lambda line: print(line, flush=True))
    for r in report["runs"]:
        if r["name"] in report["failed"]:
            print(f"failed: {r['name']}: {r['error']}", file=sys.stderr)
        elif r["name"] in report["busy"]:
            print(f"busy: {r['name']}: {r['error']}", file=sys.stderr)
    print(json.dumps({"counts": report["counts"], "failed": report["failed"], "busy": report["busy"],
                      "interrupted": report["interrupted"], "results": args.results}))
    if report.get("signal"):  # stopped, not failed: a requeue script can tell the two apart by the status
        name = report["signal"]
        print(f"error: interrupted by {name}; {len(report['interrupted'])} run(s) checkpointed or not started, "
              f"and the same sweep command resumes them.", file=sys.stderr)
        return 128 + int(signal.Signals[name])
    return 1 if report["failed"] else 0


def _add_sweep(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("sweep", help="run a resumable grid of runs in parallel, then aggregate them")
    p.add_argument("--tasks", nargs="+", default=None, metavar="TASK",
                   help="some of " + ", ".join(sorted(KUKA_ENV_IDS) + sorted(TOY_ENV_IDS)))
    p.add_argument("--methods", nargs="+", default=None, metavar="METHOD",
                   help="some of " + ", ".join(METHODS) + ", each optionally followed by +ABLATION")
    p.add_argument("--seeds", nargs="+", default=None, metavar="SEED",
                   help="seeds and inclusive ranges, e.g. 0-4 or 0 1 2")
    p.add_argument("--obs", nargs="+", default=["state"], choices=OBS_MODES)
    p.add_argument("--action-dims", nargs="+", type=int, default=[5], metavar="A", help="e.g. 4 5 (default 5)")
    p.add_argument("--steps", type=int, default=None, help="environment steps per run")
    p.add_argument("--hours", type=float, default=None,
                   help="wall-clock budget per run: a run that trained this long counts as finished")
    p.add_argument("--out", required=True, help="root of the run folders <task>_<method>_<obs>_<A>d_s<seed>")
    p.add_argument("--workers", type=int, default=2, help="parallel runs of the local backend (default 2)")
    p.add_argument("--backend", choices=BACKENDS, default="local")
    p.add_argument("--ray-address", default=None, help="Ray cluster address (default: start a local instance)")
    p.add_argument("--ray-cpus-per-run", type=float, default=1.0)
    p.add_argument("--ray-gpus-per-run", type=float, default=0.0)
    p.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                   help="override a config field of every run, e.g. --set eval_every=10000")
    p.add_argument("--results", default="data/results", help="where summary.json, the curves and tables go")
    p.add_argument("--last-k", type=int, default=1, help="final success = mean of the last K evaluations (default 1)")
    p.add_argument("--final-episodes", type=int, default=100,
                   help="episodes of each finished run's final test of its last checkpoint (default 100; 0: none)")
    p.add_argument("--aggregate-only", action="store_true", help="only aggregate the runs under --out")
    p.set_defaults(func=_sweep)
    p = sub.add_parser("archive", help="copy finished runs' small files (no checkpoints) to a folder to commit; a "
                                       "final test from older code is first run again for its per-episode outcomes")
    p.add_argument("--out", required=True, help="root of the run folders (as given to sweep)")
    p.add_argument("--to", required=True, help="archive root, e.g. data/runs/table1_v3 (aggregate it with sweep "
                                               "--aggregate-only --out)")
    p.set_defaults(func=_archive)


def _archive(args: argparse.Namespace) -> int:
    from ddpgfd_core.run.evaluation import complete_test_outcomes
    from ddpgfd_core.run.runs import archive_runs

    for folder, before, now in complete_test_outcomes(args.out):  # tests from older code kept no outcomes
        said = "as recorded" if now == before else f"NOT as recorded ({before}): the acting code changed"
        print(f"final test run again for its per-episode outcomes: {folder}: {now} {said}")
    written = archive_runs(args.out, args.to, only_changed=True)
    for folder in written:
        print(f"archived: {folder}")
    print(f"{len(written)} run(s) archived into {args.to}; copies already up to date were left as they are")
    return 0


def _book(args: argparse.Namespace) -> int:
    from ddpgfd_core.book.runtime import (check_book_extras, check_book_files, execute_notebooks, notebook_paths,
                                          open_jupyterlab, run_size)

    headless = args.headless or not sys.stdin.isatty()
    check_book_files()
    check_book_extras(headless)
    if headless:
        if args.size is None:
            run_size()  # DDPGFD_SIZE checked before any kernel starts (a bad value is one sentence, exit 2)
        paths = notebook_paths()
        if args.chapters:
            chosen = [p for p in paths if any(os.path.basename(p).startswith(c) for c in args.chapters)]
            unknown = [c for c in args.chapters if not any(os.path.basename(p).startswith(c) for p in paths)]
            if unknown:
                raise ValueError(f"--chapters {' '.join(unknown)} is not allowed; use chapter numbers or names such "
                                 f"as 08 or 08_detection_loss (the notebooks in notebooks/).")
            paths = chosen
        _writable_folder(args.out)
        results = execute_notebooks(paths, out_dir=args.out, size=args.size)
        for r in results:
            print(f"{r['notebook']}: {r['status']} in {r['seconds']:.1f} s")
        return 0 if all(r["status"] == "ok" for r in results) else 1
    return open_jupyterlab()


def _writable_folder(path: str) -> None:
    """Make ``path`` and write a file in it, or raise ``OSError`` with one sentence: found before any work starts."""
    import tempfile

    try:
        os.makedirs(path, exist_ok=True)
        with tempfile.TemporaryFile(dir=path):
            pass
    except OSError as exc:
        raise OSError(f"--out {path!r} cannot be written ({exc.strerror or exc}); pass a folder you can write to.") \
            from None


def _add_book(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("book", help="open the notebooks in JupyterLab (headless: execute them all, in order)")
    p.add_argument("--headless", action="store_true", help="execute the notebooks instead of opening JupyterLab")
    p.add_argument("--size", choices=SIZES, default=None, help="run size (default: DDPGFD_SIZE or class)")
    p.add_argument("--out", default="runs/book", help="folder for the executed copies (headless)")
    p.add_argument("--chapters", nargs="+", metavar="CHAPTER",
                   help="headless: only these chapters, by number or name (e.g. 08 10), in book order")
    p.set_defaults(func=_book)


class _Parser(argparse.ArgumentParser):
    """argparse, but a bad argument is one line on stderr (status 2), not the usage text."""

    def error(self, message: str) -> None:  # type: ignore[override]
        self.exit(2, f"error: {message} (see: {self.prog} --help).\n")


EXAMPLES = """examples:
  ddpgfd book                                   open the chapters in JupyterLab
  ddpgfd book --headless --size quick           execute every chapter, in order
  ddpgfd train --task pick_and_place --method ours --steps 200000 --seed 0 --out runs/pp_ours_s0
  ddpgfd train --task stack --method ours+no_bc --steps 200000 --seed 1 --out runs/stack_no_bc_s1
  ddpgfd resume runs/pp_ours_s0
  ddpgfd eval --checkpoint runs/pp_ours_s0 --episodes 100
  ddpgfd sweep --tasks pick_and_place stack --methods ours her --seeds 0-2 --steps 200000 --out runs/sweep
  ddpgfd demos --task pick_and_place --action-dims 5 --episodes 20 --seed 0 --out demos.npz

(ddpgfd is installed by pip; python -m ddpgfd_core is the same command.)"""


class _Version(argparse.Action):
    """``--version``: the installed version, looked up only when asked (importlib.metadata costs tens of ms)."""

    def __init__(self, option_strings: list[str], dest: str = argparse.SUPPRESS, **kwargs: Any) -> None:
        super().__init__(option_strings, dest=dest, nargs=0, default=argparse.SUPPRESS,
                         help="print the version and exit", **kwargs)

    def __call__(self, parser: argparse.ArgumentParser, *args: Any, **kwargs: Any) -> None:
        import ddpgfd_core

        print(f"ddpgfd-core {ddpgfd_core.__version__}")
        parser.exit(0)


def build_parser() -> argparse.ArgumentParser:
    prog = "ddpgfd" if os.path.basename(sys.argv[0] or "") == "ddpgfd" else "python -m ddpgfd_core"
    parser = _Parser(prog=prog, description="The ddpgfd-book's command: read the book, record demonstrations, "
                                            "train, evaluate and export agents, run and aggregate sweeps.",
                     epilog=EXAMPLES,
                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--version", action=_Version)
    sub = parser.add_subparsers(dest="command", required=True)
    adders: list[Callable[[argparse._SubParsersAction], None]] = [_add_demos, _add_training, _add_sweep, _add_book]
    for add in adders:
        add(sub)
    return parser


class _OutlivesItsReader:
    """A text stream (stdout, stderr) that outlives its reader: once a write fails because nobody reads any more
    (a closed terminal or pipe: EPIPE, EIO), its file descriptor is pointed at /dev/null and the command goes on,
    so a run or sweep stopped by the SIGHUP of a closed terminal still checkpoints, logs and exits with its status
    instead of dying of a BrokenPipeError."""

    def __init__(self, stream: Any) -> None:
        self._stream = stream

    def write(self, text: str) -> int:
        try:
            return self._stream.write(text)
        except OSError as exc:
            self._lost(exc)
            return len(text)

    def flush(self) -> None:
        try:
            self._stream.flush()
        except OSError as exc:
            self._lost(exc)

    def _lost(self, exc: OSError) -> None:
        if exc.errno not in (errno.EPIPE, errno.EIO):
            raise exc
        devnull = os.open(os.devnull, os.O_WRONLY)
        try:
            os.dup2(devnull, self._stream.fileno())
        finally:
            os.close(devnull)
        try:
            self._stream.flush()  # what was buffered goes to /dev/null now
        except OSError:
            pass

    def __getattr__(self, name: str) -> Any:
        return getattr(self._stream, name)


def outlive_closed_terminal() -> None:
    """Make ``sys.stdout`` and ``sys.stderr`` survive a reader that went away (``python -m ddpgfd_core`` calls
    this first; ``main`` itself leaves the streams as it finds them, for callers that capture them)."""
    for name in ("stdout", "stderr"):
        stream = getattr(sys, name)
        if stream is not None and not isinstance(stream, _OutlivesItsReader):
            setattr(sys, name, _OutlivesItsReader(stream))


def _sentence(exc: BaseException) -> str:
    """One line for an error: ours are one sentence already; an OS error names its file."""
    if isinstance(exc, OSError) and exc.filename is not None:
        return f"{exc.strerror or type(exc).__name__}: {str(exc.filename)!r}."
    text = " ".join(str(exc).split())
    return text if text.endswith((".", ")")) else text + "."


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        return int(args.func(args))
    except RuntimeError as exc:
        from ddpgfd_core.run.train import TrainingDiverged

        if not isinstance(exc, TrainingDiverged):
            raise
        print(f"error: {_sentence(exc)}", file=sys.stderr)  # the run stopped itself, its last good checkpoint kept
        return 1
    except (ValueError, OSError) as exc:  # bad input, bad files and folders: one sentence each
        print(f"error: {_sentence(exc)}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:  # Ctrl-C outside a run, or a second Ctrl-C or SIGTERM inside one
        print("error: interrupted before it finished; a run keeps its last checkpoint, a file being written its old "
              "contents.", file=sys.stderr)
        return 130
