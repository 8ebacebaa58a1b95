"""Chapter 05's exercises (``notebooks/05_bc_loss_and_q_filter.ipynb``): the references the checkers compare a
reader's functions with, their hidden cases, the silent-bug suspect, and the checkers themselves."""

from __future__ import annotations

from typing import Any

import numpy as np

from ddpgfd_core.book.checks import AnswerCheck, FunctionCheck


# --------------------------------------------------------------------------------------------- exercises
def filtered_bc_reference(pi: Any, a_demo: Any, is_demo: Any, q_demo: Any, q_pi: Any) -> float:
    """The reference of the "write the Q-filtered BC loss" exercise: ``losses.bc_loss`` with the filter on."""
    from ddpgfd_core.algo.losses import bc_loss

    return float(bc_loss(pi, a_demo, is_demo=is_demo, q_demo=q_demo, q_pi=q_pi, q_filter=True)[0])


def bc_loss_cases(seed: int = 0) -> list[tuple[Any, ...]]:
    """Cases ``(pi (B, A), a_demo (B, A), is_demo (B,) bool, q_demo (B,), q_pi (B,))`` for that exercise: random
    batches of several sizes, a batch without demos, one with only demos, and ties Q1(s, a_D) = Q1(s, pi(s))."""
    import torch

    gen = torch.Generator().manual_seed(seed)
    cases = []
    for b, a, share in ((8, 2, 0.5), (32, 5, 0.25), (1, 4, 1.0), (6, 2, 0.0), (16, 3, 1.0), (64, 5, 0.3)):
        pi = torch.rand(b, a, generator=gen) * 2 - 1
        a_demo = torch.rand(b, a, generator=gen) * 2 - 1
        is_demo = torch.rand(b, generator=gen) < share if 0 < share < 1 else torch.full((b,), share > 0)
        q_demo = torch.randn(b, generator=gen) * 5 + 20
        q_pi = torch.randn(b, generator=gen) * 5 + 20
        cases.append((pi, a_demo, is_demo, q_demo, q_pi))
    pi, a_demo, is_demo, q_demo, _ = cases[-1]
    cases.append((pi, a_demo, is_demo, q_demo, q_demo.clone()))  # every row a tie: nothing passes
    return cases


def smooth_q_filter_bc_loss(pi: Any, a_demo: Any, is_demo: Any, q_demo: Any, q_pi: Any,
                            temperature: float = 0.5) -> Any:
    """A "smooth" Q-filter, the suspect of the find-the-silent-bug exercise: instead of the step
    1[Q1(s, a_D) > Q1(s, pi(s))], each demo row's squared error is weighted by sigmoid((Q1(s, a_D) - Q1(s, pi(s)))
    / temperature), and the sum is divided by the number of demo rows. In the agent, ``q_pi`` is the critic's
    value of the actor's action and carries the actor's gradient; ``q_demo`` is detached."""
    import torch

    weight = torch.sigmoid((q_demo - q_pi) / temperature) * is_demo.float()
    per_sample = (pi - a_demo).pow(2).mean(dim=-1)
    return (weight * per_sample).sum() / is_demo.sum().clamp(min=1)


def bug_case() -> tuple[Any, ...]:
    """A small batch for the silent-bug exercise: (pi, a_demo, is_demo, q_demo, q_pi) with ``q_pi`` a leaf tensor
    that requires a gradient (as the critic's value of the actor's action does in the agent)."""
    import torch

    pi = torch.tensor([[0.2, -0.5], [0.9, 0.1], [0.0, 0.3]])
    a_demo = torch.tensor([[0.6, -0.1], [0.9, 0.0], [-0.4, 0.8]])
    is_demo = torch.tensor([True, True, False])
    q_demo = torch.tensor([30.0, 25.0, 20.0])
    q_pi = torch.tensor([29.8, 26.0, 21.0], requires_grad=True)
    return pi, a_demo, is_demo, q_demo, q_pi


check_bc_loss = FunctionCheck(
    filtered_bc_reference, lambda: bc_loss_cases(seed=0), "my_bc_loss",
    doc="Exercise 1: ``my_bc_loss(pi, a_demo, is_demo, q_demo, q_pi)`` -> scalar L_BC, on hidden batches.",
    hint="Average the squared error over the action dimensions; keep demo rows where Q1(s, a_D) is strictly greater "
         "than Q1(s, pi(s)); sum them and divide by the number of demo rows in the batch (at least 1), not by the "
         "number that pass.")
check_batch_bc_loss = AnswerCheck(
    lambda: 3 * 0.5 / 16, doc="Exercise 2: L_BC of the batch described in the exercise.",
    hint="Only passing rows contribute to the sum; the divisor counts every demo row of the batch.",
    explain="3 x 0.5 / 16: the divisor is the 16 demo rows, not the 3 that pass.")
check_bug_statement = AnswerCheck(
    lambda: 3, doc="Exercise 3: the number of the statement that names the bug.",
    hint="Give q_pi requires_grad (book.bug_case() does), call backward() on the loss of each function, and compare "
         "q_pi.grad.",
    explain="losses.bc_loss leaves q_pi.grad empty (its mask is a detached comparison); the smooth weight sends a "
            "gradient into Q1(s, pi(s)), i.e. through the critic into the actor.")
check_old_filter_share = AnswerCheck(
    lambda panels: np.mean(panels["BC + Q-filter, after pre-training"]["gap"] < 0), rtol=0.02,
    doc="Exercise 4 (b): ``check_old_filter_share(answer, panels)``, the share of demo states the old comparison "
        "would have cloned after pre-training.",
    hint="The old code kept the rows where the critic rated the actor's action higher; count those rows in the "
         "panel's 'gap' array.",
    explain="The old sign clones exactly the rows the correct filter drops (ties aside).")
check_broadcast_products = AnswerCheck(
    lambda: 4 * 64,
    doc="Exercise 4 (c): non-zero products in the sum of the BC line, batch of 64, 4 passing demo rows.",
    hint="A (64, 1) column times a (64,) row broadcasts to a 64 x 64 matrix; which of its rows are non-zero?",
    explain="4 passing rows x 64 action errors: every row of the batch, agent rows included, is pulled towards its "
            "stored action, scaled by the number of passing rows.")

def ddpgfd_losses(batch: dict[str, Any]) -> np.ndarray:
    """The two losses of one DDPGfD update on a fixed batch (the reference of exercise 7), as ``Agent.update``
    computes them with ``losses.critic_loss`` and ``losses.actor_loss``: [critic loss, actor loss].

    ``batch`` holds ``q`` (K, B): Q_k(s_i, a_i) of the K critics; ``y_1`` and ``y_n`` (B,): the 1-step and n-step
    labels; ``weights`` (B,): the importance weights; ``q_pi`` (B,): Q_1(s_i, pi(s_i)); ``pi`` and ``a_demo``
    (B, A): the actor's and the stored actions; ``is_demo`` (B,) bool; ``q_demo`` (B,): Q_1(s_i, a_i); and the
    scalars ``lambda_n`` and ``lambda_bc`` (the Q-filter on, critic L2 and detection off)."""
    import torch

    from ddpgfd_core.algo import losses

    t = {k: torch.as_tensor(np.asarray(v)) for k, v in batch.items() if not np.isscalar(v)}
    critic = losses.critic_loss(t["q"].double(), t["y_1"].double(), t["y_n"].double(), weights=t["weights"].double(),
                                lambda_n=float(batch["lambda_n"]), critic_l2=0.0, weight_matrices=())
    actor = losses.actor_loss(t["q_pi"].double(), t["pi"].double(), a_demo=t["a_demo"].double(),
                              is_demo=t["is_demo"].bool(), q_demo=t["q_demo"].double(),
                              lambda_bc=float(batch["lambda_bc"]), q_filter=True)
    return np.array([float(critic.loss), float(actor.loss)])


def _ddpgfd_batches() -> list[tuple]:
    rng = np.random.default_rng(11)
    cases = []
    for b, k, a, demos in ((4, 2, 2, 2), (64, 2, 5, 16), (64, 1, 4, 0), (32, 2, 5, 32), (16, 2, 3, 5)):
        q = rng.uniform(0, 50, (k, b))
        is_demo = np.zeros(b, bool)
        is_demo[rng.choice(b, demos, replace=False)] = True
        q_pi = rng.uniform(0, 50, b)
        cases.append(({"q": q, "y_1": q[0] + rng.normal(0, 2, b), "y_n": q[0] + rng.normal(0, 4, b),
                       "weights": rng.uniform(0.2, 1.0, b), "q_pi": q_pi, "pi": rng.uniform(-1, 1, (b, a)),
                       "a_demo": rng.uniform(-1, 1, (b, a)), "is_demo": is_demo,
                       "q_demo": q_pi + rng.normal(0, 1, b), "lambda_n": float(rng.choice([0.0, 0.5, 1.0])),
                       "lambda_bc": float(rng.choice([1.0, 5.0]))},))
    return cases


check_ddpgfd_losses = FunctionCheck(
    ddpgfd_losses, _ddpgfd_batches, "my_ddpgfd_losses",
    doc="Exercise 7: ``fn(batch)`` -> [critic loss, actor loss] of one DDPGfD update, on hidden batches.",
    hint="the critic loss sums over the K critics the importance-weighted mean of (y_1 - q_k)^2, plus lambda_n times "
         "the same with y_n; the actor loss is -mean(q_pi) plus lambda_bc times exercise 1's filtered BC loss.")



__all__ = ["bc_loss_cases", "bug_case", "check_batch_bc_loss", "check_bc_loss", "check_broadcast_products", "check_bug_statement", "check_ddpgfd_losses", "check_old_filter_share", "ddpgfd_losses", "filtered_bc_reference", "smooth_q_filter_bc_loss"]
