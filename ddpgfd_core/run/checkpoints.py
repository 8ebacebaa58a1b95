"""Checkpoint files: written atomically with a sha256 of their own contents, read with ``weights_only=True``.

A checkpoint (``CHECKPOINT_FORMAT``) holds everything a run needs to continue bit for bit: configuration, agent,
replay buffer, loop state, the run id and the mark of ``metrics.jsonl`` it was saved with. An exported policy
(``POLICY_FORMAT``) holds the configuration, the actor and its normalisers: what ``evaluate`` needs. The Trainer
(``ddpgfd_core.run.trainer``) fills them; ``ddpgfd_core.run.runs`` names the file in a run folder.
"""

from __future__ import annotations

import hashlib
import json
import os
from pathlib import Path
from typing import Any

import torch

from ddpgfd_core.run.runs import CHECKPOINT_NAME, check_output_file, remove_stale_temps, temp_path

CHECKPOINT_FORMAT = "ddpgfd_core.checkpoint"
CHECKPOINT_VERSION = 1
POLICY_FORMAT = "ddpgfd_core.policy"
"""A policy file (``export_policy``): configuration, actor and input normalisers only -- what ``eval`` needs."""


class CheckpointError(ValueError):
    """A checkpoint that cannot be used: missing, corrupt, truncated, or from another format/configuration."""


def read_json(path: Path, what: str) -> Any:
    """The JSON in ``path`` (None when there is no such file); unreadable JSON raises ``CheckpointError``."""
    if not path.exists():
        return None
    try:
        return json.loads(path.read_text())
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise CheckpointError(f"{str(path)!r} is not a readable {what} ({exc}), so restore it to resume the "
                              f"run.") from None


CHECKSUM_KEY = "payload_sha256"
"""The key under which ``save_checkpoint`` stores the sha256 of everything else in the payload."""

TOP_LEVEL_KEYS = frozenset({"format", "version", "config", "agent", "replay", "loop", "demo_sha256", "run_id",
                            "metrics", "policy", "provenance", CHECKSUM_KEY})
"""Every top-level entry a checkpoint or an exported policy has held, in any version (a payload without a checksum
and with another entry was damaged, not written before checksums existed)."""


def _digest(h: Any, obj: Any) -> None:
    """Feed ``obj`` (the nested dicts, lists, tensors and scalars of a payload) into the hash ``h``, order-free for
    dict keys and exact for tensors (dtype, shape and bytes)."""
    if isinstance(obj, torch.Tensor):
        flat = obj.detach().cpu().contiguous().reshape(-1)
        h.update(f"T{flat.dtype}{tuple(obj.shape)}|".encode())
        h.update(memoryview(flat.view(torch.uint8).numpy()))
    elif isinstance(obj, dict):
        h.update(f"D{len(obj)}|".encode())
        for key in sorted(obj, key=lambda k: (type(k).__name__, str(k))):
            _digest(h, key)
            _digest(h, obj[key])
    elif isinstance(obj, (list, tuple)):
        h.update(f"L{len(obj)}|".encode())
        for item in obj:
            _digest(h, item)
    elif isinstance(obj, float):
        h.update(f"F{obj.hex()}|".encode())
    elif obj is None or isinstance(obj, (bool, int, str)):
        text = repr(obj).encode()
        h.update(f"{type(obj).__name__}{len(text)}|".encode() + text)
    else:
        h.update(f"O{type(obj).__qualname__}|{obj!r}|".encode())


def payload_sha256(payload: dict[str, Any]) -> str:
    """sha256 over a checkpoint payload's contents (tensor bytes included), its own checksum key left out."""
    h = hashlib.sha256()
    _digest(h, {k: v for k, v in payload.items() if k != CHECKSUM_KEY})
    return h.hexdigest()


def save_checkpoint(path: str | Path, payload: dict[str, Any]) -> None:
    """Write ``payload`` atomically with its checksum (``payload_sha256``): temp file in the same folder, fsync,
    ``os.replace``, fsync the folder. A failed write removes its temp file; stale ones of killed writes go first."""
    path = Path(path)
    check_output_file(path)
    remove_stale_temps(path)
    payload = {**payload, CHECKSUM_KEY: payload_sha256(payload)}
    tmp = temp_path(path)
    try:
        with open(tmp, "wb") as f:
            torch.save(payload, f)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
    dir_fd = os.open(path.parent, os.O_RDONLY)
    try:
        os.fsync(dir_fd)
    finally:
        os.close(dir_fd)


def load_checkpoint(path: str | Path) -> dict[str, Any]:
    """Load a checkpoint with ``weights_only=True`` and verify its checksum; a bad file raises ``CheckpointError``
    with one sentence. (A checkpoint written before checksums existed has none to verify.)"""
    path = Path(path)
    if path.is_dir():
        path = path / CHECKPOINT_NAME
    if not path.is_file():
        raise CheckpointError(f"there is no checkpoint at {str(path)!r}.")
    try:
        payload = torch.load(path, map_location="cpu", weights_only=True)
    except Exception as exc:  # noqa: BLE001 - any failure to unpickle means the file is unusable
        raise CheckpointError(f"{str(path)!r} is not a readable checkpoint (corrupt or truncated file: "
                              f"{type(exc).__name__}).") from None
    if not isinstance(payload, dict) or payload.get("format") not in (CHECKPOINT_FORMAT, POLICY_FORMAT):
        raise CheckpointError(f"{str(path)!r} is not a ddpgfd_core checkpoint.")
    if payload.get("version") != CHECKPOINT_VERSION:
        raise CheckpointError(f"{str(path)!r} has checkpoint version {payload.get('version')!r}; this ddpgfd_core "
                              f"reads version {CHECKPOINT_VERSION}.")
    stored = payload.get(CHECKSUM_KEY)
    unknown = sorted(str(k) for k in payload if k not in TOP_LEVEL_KEYS)
    if stored is None and unknown:  # not an old checkpoint without a checksum: one whose checksum's name was damaged
        raise CheckpointError(f"{str(path)!r} has no checksum but an entry no checkpoint has ({unknown[0]!r}): it "
                              f"was damaged after it was written, so restore it from a copy or start the run again.")
    if stored is not None and stored != payload_sha256(payload):
        raise CheckpointError(f"{str(path)!r} fails its checksum: its contents changed after it was written (a "
                              f"damaged disk or copy), so restore it from a copy or start the run again.")
    return payload


PARTS = {CHECKPOINT_FORMAT: ("config", "agent", "replay", "loop"), POLICY_FORMAT: ("config", "policy", "loop")}
"""The parts each kind of checkpoint must hold to be evaluated or resumed."""


def require_parts(payload: dict[str, Any], path: str | Path) -> None:
    """Raise ``CheckpointError`` when the checkpoint lacks one of the parts its format needs."""
    for part in PARTS[payload["format"]]:
        if not isinstance(payload.get(part), dict):
            raise CheckpointError(f"{str(path)!r} lacks {part!r}, so it is not a complete ddpgfd_core checkpoint.")


__all__ = ["CHECKPOINT_FORMAT", "CHECKPOINT_NAME", "CHECKPOINT_VERSION", "CHECKSUM_KEY", "CheckpointError", "PARTS",
           "POLICY_FORMAT", "load_checkpoint", "payload_sha256", "read_json", "require_parts", "save_checkpoint"]
