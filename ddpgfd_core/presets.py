"""A whole run's configuration (``RunConfig``: a method, its ablations and the four parts of ``config``), the method
presets and the ablation switches, and ``make_config``, which builds one from a method name.

One default everywhere: state observations and 5-D actions. ``make_config(method)``, ``python -m ddpgfd_core
train`` / ``sweep`` and a bare ``gymnasium.make`` of a Kuka env all give ``obs="state"`` (the state actor, what a
laptop CPU trains in minutes) and 5-D actions (the paper's), except where a method is defined by its pixels:
``aac`` (Pinto et al.'s asymmetric actor-critic) keeps its pixel actor. The paper's own agent with pixels is
``make_config("ours", obs="pixels")`` / ``--obs pixels``.

Each baseline of the paper is a configuration of the same agent (``make_config(method, ...)``):

==================  =========================================================================================
method              what it is
==================  =========================================================================================
``ours``            the paper: pixel actor + detection loss, twin critics on full state, PER, 10-step returns,
                    pre-training on demos, BC with Q-filter (Eq. 6), episodes reset to demo states (rate 0.9
                    annealed to 0.1 over 4e4 steps, only before a demo's first success; from Rainbow-DDPG, whose
                    improvements the paper adopts), a quarter of every batch from the demos, and every
                    successful demo step rewarded 1.
``rainbow_ddpg``    the same agent with the fair Eq. 7 demo reward (``demo_reward="env"``, below).
``aac``             asymmetric actor-critic (Pinto et al.): pixel actor (given the goal as numbers too), single
                    critic on full state, HER ("future", k = 4), uniform replay, 1-step returns, 30 % random
                    actions, no demonstrations (the paper does not say how its AAC was set up). In state mode
                    both networks see the full state, so there it is the same agent as ``her``.
``her``             DDPG + HER ("future", k = 4): state actor, single critic, uniform replay, no demos.
``ddpg``            plain DDPG: state actor, single critic, uniform replay, 1-step, no demos, sparse reward.
==================  =========================================================================================

The fair Eq. 7 baseline. Eq. 7 rewards a demo 1 only at its last step T. In Rainbow-DDPG's code every episode,
demo or agent, ends at its first success, so there "1 at the last step" is exactly what the env pays: demo and
agent transitions in the same state carry the same label. Our envs never end on success (a goal in the air must be
held, the paper scores the final state, HER needs a fixed horizon), and the shipped demos hold the goal for 7-43
steps after first reaching it (``benchmarks/fidelity_probe.py``); ``sparse_last`` labels those at-goal steps 0 where the env, and the agent's own
transitions, pay 1: a baseline learning from contradictory labels. ``rainbow_ddpg`` therefore uses ``env``: each
demo step keeps the reward the env paid (Eq. 8), 0 before the goal and 1 at it, the labels the agent's own
transitions get. ``sparse_cut`` (cut the demo at its first success, terminal) agrees on the reward but not on the
bootstrap (its last target is 1 where the agent's is 1 + gamma Q), so it stays a selectable variant, as does
``sparse_last`` (ablations ``eq7_sparse_cut``, ``eq7_sparse_last``).

Departures from Rainbow-DDPG's published defaults, each a field to change (the README's "Training" section lists
them too): ``gamma`` 0.98 (not 0.999: horizons here are 50-100 steps); critic L2 ``1e-4`` (not 1e-2, which dominates the
critic loss at the feasible Q scale of 50); ``lambda_det`` 100 on squared errors in metres (Rainbow's 5e5 is for
its own units); priorities use the paper's formula (not delta_1^2 + delta_n^2).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from typing import Any

from ddpgfd_core import migrate
from ddpgfd_core.config import AgentConfig, EnvConfig, ReplayConfig, TrainConfig, check_choice, reject
from ddpgfd_core.envs import KUKA_ENV_IDS

METHODS = ("ours", "rainbow_ddpg", "aac", "her", "ddpg")
"""The paper's agent and its baselines, each a preset of the same agent (the table above)."""


@dataclass
class RunConfig:
    """A whole run: method name plus the four parts."""

    method: str = "ours"
    """Preset this run started from (informative; the fields below are what counts)."""
    ablations: tuple[str, ...] = ()
    """Ablation switches applied on top of the preset (keys of ``ABLATIONS``; informative, like ``method``)."""
    env: EnvConfig = field(default_factory=EnvConfig)
    agent: AgentConfig = field(default_factory=AgentConfig)
    replay: ReplayConfig = field(default_factory=ReplayConfig)
    train: TrainConfig = field(default_factory=TrainConfig)

    def __post_init__(self) -> None:
        check_choice("method", self.method, METHODS)
        self.ablations = tuple(self.ablations)
        for name in self.ablations:
            check_choice("ablation", name, tuple(ABLATIONS))
        if self.replay.her_k > 0 and self.env.obs == "pixels" and self.agent.actor_inputs == "robot":
            reject("her_k", self.replay.her_k, "HER with pixels needs the goal among the actor's numbers (a goal "
                  "cannot be relabelled inside an image), so set actor_inputs='full_state' or 'robot_goal', or her_k=0")
        if self.env.obs == "pixels" and self.agent.encoder == "frozen" and (
                self.train.detection_pretrain_steps == 0 or self.agent.lambda_det == 0):
            reject("encoder", "frozen", "a frozen encoder is trained only by the detection pre-training, so it needs "
                  "detection_pretrain_steps >= 1 and lambda_det > 0 (or use encoder='end_to_end')")
        if self.train.detection_demonstrator_scenes and self.env.task not in KUKA_ENV_IDS:
            reject("detection_demonstrator_scenes", self.train.detection_demonstrator_scenes,
                  "only the Kuka tasks have a scripted demonstrator to play scenes, so use 0 on " + self.env.task)
        needs_demos = self.train.pretrain_steps > 0 or self.train.demo_reset_start > 0 or self.train.demo_reset_end > 0
        if needs_demos and self.train.demo_episodes == 0:
            reject("demo_episodes", 0, "pre-training and demo resets need demo_episodes >= 1 (or set "
                  "pretrain_steps=0 and demo_reset_start=demo_reset_end=0)")

    @property
    def label(self) -> str:
        """``method`` with its ablations, e.g. ``ours+no_bc+no_per`` (what sweeps and tables call the variant)."""
        return "+".join((self.method, *self.ablations))

    def changes_from_preset(self) -> dict[str, Any]:
        """``{"section.field": value}`` for every field that differs from the preset of ``label`` on the same task,
        observations and action dims (seed and step budget aside): what a run changed by hand."""
        env = self.env
        preset = make_config(self.method, self.ablations, task=env.task, obs=env.obs,
                             action_dims=env.action_dims).to_dict()
        mine = self.to_dict()
        return {f"{sec}.{k}": v for sec in _SECTIONS for k, v in mine[sec].items()
                if preset[sec].get(k) != v and (sec, k) not in (("train", "seed"), ("train", "steps"))}

    def to_dict(self) -> dict[str, Any]:
        """Plain dict of str/int/float/bool/list/dict (JSON- and ``weights_only``-safe)."""
        d = dataclasses.asdict(self)
        d["ablations"] = list(self.ablations)
        for key in ("actor_hidden", "critic_hidden"):
            d["agent"][key] = list(d["agent"][key])
        return d

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> RunConfig:
        """Inverse of ``to_dict``; unknown keys raise ``ValueError``. A field the stored configuration lacks (it was
        written before the field existed) takes the value that reproduces what that run did (``migrate.config_dict``),
        not today's default: an old fp32 pixel policy stays fp32, an old run resumes with its old sampling."""
        try:
            sections = migrate.config_dict({sec: dict(d[sec]) for sec in _SECTIONS})
            return cls(
                method=d["method"],
                ablations=tuple(d.get("ablations", ())),
                env=EnvConfig(**sections["env"]),
                agent=AgentConfig(**sections["agent"]),
                replay=ReplayConfig(**sections["replay"]),
                train=TrainConfig(**sections["train"]),
            )
        except (KeyError, TypeError) as exc:
            raise ValueError(f"the stored configuration does not match this version of ddpgfd_core ({exc}).") from None


_SECTIONS = ("env", "agent", "replay", "train")


def _preset(method: str) -> dict[str, dict[str, Any]]:
    """Field values of each method that differ from the dataclass defaults (which are ``ours``)."""
    no_demos = {"pretrain_steps": 0, "demo_episodes": 0, "learning_starts": 1000}
    demo_resets = {"demo_reset_start": 0.9, "demo_reset_end": 0.1}
    plain = {"twin_critics": False, "lambda_bc": 0.0, "q_filter": False, "lambda_det": 0.0, "lambda_n": 0.0,
             "priority_lambda": 0.0, "policy_delay": 1}
    presets: dict[str, dict[str, dict[str, Any]]] = {
        "ours": {"train": demo_resets},
        # the fair Eq. 7 (see the module docstring): demo steps labelled as the env labels the agent's own
        "rainbow_ddpg": {"replay": {"demo_reward": "env"}, "train": demo_resets},
        # Pinto et al.'s AAC with HER: its pixel actor sees what ours sees (actor_inputs), which holds the goal as
        # numbers for hindsight relabelling; no detection loss
        "aac": {"env": {"obs": "pixels"}, "agent": {**plain, "lambda_det": 0.0, "random_eps": 0.3},
                "replay": {"prioritized": False, "n_step": 1, "her_k": 4}, "train": no_demos},
        "her": {"env": {"obs": "state"}, "agent": {**plain, "random_eps": 0.3},
                "replay": {"prioritized": False, "n_step": 1, "her_k": 4}, "train": no_demos},
        "ddpg": {"env": {"obs": "state"}, "agent": plain,
                 "replay": {"prioritized": False, "n_step": 1}, "train": no_demos},
    }
    if method not in presets:
        reject("method", method, "use one of " + ", ".join(repr(m) for m in METHODS))
    return presets[method]


ABLATIONS: dict[str, dict[str, Any]] = {
    "no_relabel": {"demo_reward": "env"},  # the fair Eq. 7 (env rewards) instead of the paper's all-ones demo reward
    "eq7_sparse_last": {"demo_reward": "sparse_last"},  # Eq. 7 read literally: at-goal demo steps labelled 0
    "eq7_sparse_cut": {"demo_reward": "sparse_cut"},  # Eq. 7 as Rainbow-DDPG's code: demo ends at first success
    "no_bc": {"lambda_bc": 0.0, "q_filter": False},  # no behaviour cloning (so no Q-filter either)
    "no_q_filter": {"q_filter": False},  # BC on every demo sample
    "no_per": {"prioritized": False},  # uniform replay
    "no_nstep": {"lambda_n": 0.0, "n_step": 1},  # 1-step TD only
    "no_detection": {"lambda_det": 0.0},  # no auxiliary detection loss (pixel actor)
    "no_demo_resets": {"demo_reset_start": 0.0, "demo_reset_end": 0.0},  # every episode from the initial state
    "no_pretrain": {"pretrain_steps": 0},  # no pre-training on demos
    # the fidelity fixes, each off in turn (issue 14)
    "no_demo_share": {"demo_fraction": 0.0},  # the paper's one sum tree over demos and agent transitions
    "beta_to_1": {"beta_end": 1.0},  # textbook PER: beta annealed to 1 over the run
    "old_resets": {"demo_reset_steps": 200_000, "demo_reset_before_success": False},  # annealed over 2e5, anywhere
    "lost_truncated": {"env_kwargs": {"lost_terminal": False}},  # an object off the table bootstraps (truncation)
    # candidates against the policy's swing between evaluations (issue 14): not ablations, additions
    "avg_policy": {"policy_average_tau": 0.001},  # evaluate a slow Polyak average of the actor
    "batch_256": {"batch_size": 256},  # 4x the batch (and so 4x the work per update)
    "target_smoothing": {"target_noise": 0.2},  # TD3's target-policy smoothing (noise 0.2, clip 0.5)
    "her4": {"her_k": 4},  # HER (future, k = 4) on the agent's own transitions, as Nair et al. (2018)
    "big_buffer": {"capacity": 200_000},  # a 2e5-slot buffer (the candidate that became the default, capacity 0)
    "small_buffer": {"capacity": 50_000},  # the last 5e4 transitions only: the default before the whole-run buffer
    # sensitivity, not ablation: how many demonstrations (the paper does not say; the presets have 20)
    "demos_50": {"demo_episodes": 50},
    "demos_100": {"demo_episodes": 100},  # Nair et al. (2018)'s count
    "4d": {"action_dims": 4},  # (x, y, z, gripper): no gripper yaw
    "5d": {"action_dims": 5},  # (x, y, z, rz, gripper)
}
"""One switch per component of the paper's agent: ``make_config(method, ablations=("no_bc",))`` or, on the command
line, ``--ablate no_bc``. Each maps to the config fields it changes; explicit overrides win over them."""


def split_label(label: str) -> tuple[str, tuple[str, ...]]:
    """``"ours+no_bc+4d"`` -> ``("ours", ("no_bc", "4d"))``; a plain method name has no ablations."""
    method, *ablations = str(label).split("+")
    return method, tuple(ablations)


def make_config(method: str = "ours", ablations: tuple[str, ...] | list[str] = (), **overrides: Any) -> RunConfig:
    """The preset ``method`` with the ``ablations`` (keys of ``ABLATIONS``) and then ``overrides`` applied.

    ``method`` may carry ablations itself as a label, ``"ours+no_bc"`` (see ``RunConfig.label``).

    An override key is a field name (``batch_size=256``) when that name is unique across the sections, or
    ``section__field`` / ``"section.field"`` (``agent__gamma=0.99``). ``obs=...`` overrides the preset's obs.
    """
    if isinstance(ablations, str):
        ablations = (ablations,)
    method, in_label = split_label(method)
    ablations = tuple(dict.fromkeys((*in_label, *ablations)))
    values = {s: dict(v) for s, v in _preset(method).items()}
    switched: dict[str, Any] = {}
    for name in ablations:
        if name not in ABLATIONS:
            reject("ablation", name, "use one of " + ", ".join(repr(a) for a in ABLATIONS))
        switched.update(ABLATIONS[name])
    overrides = {**switched, **overrides}
    fields = {s: {f.name for f in dataclasses.fields(c)} for s, c in
              zip(_SECTIONS, (EnvConfig, AgentConfig, ReplayConfig, TrainConfig))}
    for key, value in overrides.items():
        if "__" in key or "." in key:
            section, name = key.replace(".", "__").split("__", 1)
            if section not in fields or name not in fields[section]:
                reject("override " + key, value, "name a field as section__field with a section of "
                      + ", ".join(_SECTIONS) + " and one of its fields")
        else:
            owners = [s for s in _SECTIONS if key in fields[s]]
            if len(owners) != 1:
                reject("override " + key, value, "name a field of EnvConfig, AgentConfig, ReplayConfig or TrainConfig")
            section, name = owners[0], key
        values.setdefault(section, {})[name] = value
    return RunConfig(
        method=method,
        ablations=ablations,
        env=EnvConfig(**values.get("env", {})),
        agent=AgentConfig(**values.get("agent", {})),
        replay=ReplayConfig(**values.get("replay", {})),
        train=TrainConfig(**values.get("train", {})),
    )


__all__ = ["ABLATIONS", "METHODS", "RunConfig", "make_config", "split_label"]
