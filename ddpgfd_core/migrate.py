"""Reading what older versions of the package wrote: every conversion of a stored format to today's, in one place.

A run folder, a checkpoint or an exported policy outlives the code that wrote it (the shipped runs in ``data/``
go back to the first fidelity runs). Where a stored format lacks something today's code needs, the loaders call
one function here, which fills in what that older code *did*, not today's default, so that an old run resumes,
evaluates and aggregates as it ran:

- ``config_dict``: a run's configuration (``config.json``, a checkpoint's ``config``) before ``actor_inputs``,
  ``encoder``, the bf16 encoder, the fidelity fixes (the demo share of the batch, beta's end, resets only before a
  demo's first success, lost objects terminal) and detection pre-training (``LEGACY_DEFAULTS``);
- ``critic_opt_state``: a critic optimiser from before the critic's L2 term became Adam's weight decay (one
  parameter group instead of weights and biases apart);
- ``agent_state``: an agent from before detection pre-training and the Polyak-averaged acting actor;
- ``replay_data``: a replay buffer from before it stamped each transition with its env step and its demo starts.

Each conversion has a test that builds the old format by hand (``tests/test_migrate.py``). This module imports
nothing of the package above the envs (and NumPy only inside the function that needs it), so the config, the agent
and the buffer can all call it.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

from ddpgfd_core.envs import KUKA_ENV_IDS

if TYPE_CHECKING:
    import numpy as np

LEGACY_DEFAULTS: dict[str, dict[str, Any]] = {
    "agent": {"bf16_encoder": False, "actor_inputs": "robot", "encoder": "end_to_end"},
    "replay": {"demo_fraction": 0.0, "beta_end": 1.0},
    "train": {"demo_reset_before_success": False, "detection_pretrain_steps": 0},
}
"""What a stored configuration without these fields did: the behaviour before the field existed, where today's
default differs from it (an old fp32 pixel policy stays fp32, an old run resumes with its old sampling)."""

NEVER_PRETRAINED = 10**9
"""``detection_updates`` of an agent stored before detection pre-training existed: beyond any configured
``detection_pretrain_steps``, so the resumed run does not start pre-training half-way."""


def config_dict(sections: dict[str, dict[str, Any]]) -> dict[str, dict[str, Any]]:
    """The four sections (``env``, ``agent``, ``replay``, ``train``) of a stored configuration, completed in
    place with what the code that wrote it did (see the module docstring); returns them."""
    agent = sections["agent"]
    if "actor_goal" in agent:  # written before actor_inputs: the pixel actor saw the robot's numbers (and the goal)
        goal = agent.pop("actor_goal")
        agent.setdefault("actor_inputs", "robot_goal" if goal else "robot")
    before_fixes = "demo_fraction" not in sections["replay"]
    for section, fields in LEGACY_DEFAULTS.items():
        for name, value in fields.items():
            sections[section].setdefault(name, value)
    if before_fixes and sections["env"].get("task") in KUKA_ENV_IDS:
        # written before the fidelity fixes, when a Kuka episode that lost its object was truncated
        sections["env"]["env_kwargs"] = {"lost_terminal": False, **sections["env"].get("env_kwargs", {})}
    return sections


def critic_opt_state(opt: dict[str, Any], weight_tensors: int, weight_decay: float) -> dict[str, Any]:
    """A stored critic-optimiser state as today's optimiser holds it: two parameter groups, the critic's
    ``weight_tensors`` weight matrices (with ``weight_decay``) and then its biases (none). A state from before the
    split has one group (weights, then biases, in ``critic.parameters()`` order): it is split there, and the Adam
    moments carry over unchanged. A state that already has two groups is returned as it is."""
    if len(opt["param_groups"]) == 1:
        (old,) = opt["param_groups"]
        opt["param_groups"] = [
            {**old, "params": old["params"][:weight_tensors], "weight_decay": weight_decay},
            {**old, "params": old["params"][weight_tensors:], "weight_decay": 0.0},
        ]
    return opt


def agent_state(state: dict[str, Any], averaged_actor: bool) -> dict[str, Any]:
    """A stored agent completed in place: no ``detection_updates`` (stored before detection pre-training: its run
    never pre-trains, ``NEVER_PRETRAINED``); no ``actor_average`` where the agent now keeps one (``averaged_actor``:
    the average starts from the stored actor)."""
    state.setdefault("detection_updates", NEVER_PRETRAINED)
    if averaged_actor:
        state.setdefault("actor_average", state["actor"])
    return state


def replay_data(data: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    """A stored replay buffer's arrays completed in place: buffers from before the env-step stamps and the demo
    starts get 0 and False for every slot (unknown; they only feed the logged ``buffer_span`` and
    ``buffer_demo_start``)."""
    import numpy as np  # here: the command line's --help reads the presets, which import this module, without NumPy

    if data and "stored_at" not in data:
        n = next(iter(data.values())).shape[0]
        data["stored_at"] = np.zeros(n, np.int64)
        data["demo_start"] = np.zeros(n, bool)
    return data


__all__ = ["LEGACY_DEFAULTS", "NEVER_PRETRAINED", "agent_state", "config_dict", "critic_opt_state", "replay_data"]
