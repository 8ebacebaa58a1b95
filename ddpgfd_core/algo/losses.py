"""Losses and priorities as pure functions, in the paper's notation.

Shapes: B = batch, K = number of critics (2 twin, 1 plain), A = action dims. Nothing here holds state or draws
random numbers; ``agent.py`` wires these together.

- ``td_target``: y = r + d * min_k Q'_k(s', pi'(s'))  (Eq. 4 with the TD3 min of twin targets), where
  d = gamma (1-step) or gamma^n (n-step) times (1 - terminal); clipped to the feasible return range
  [0, 1/(1-gamma)] for rewards in {0, 1}.
- ``critic_loss``: sum_k [ mean_i w_i (y1_i - Q_k(s_i, a_i))^2 + lambda_n mean_i w_i (yn_i - Q_k(s_i, a_i))^2 ]
  (Eq. 3, importance-weighted, 1-step + n-step) + critic_l2 * sum ||W||^2.
- ``bc_loss``: Eq. 6 with the Q-filter: on demo samples where Q1(s, a_D) > Q1(s, pi(s)), mean_j (pi_j - a_D,j)^2,
  summed and divided by the number of demo samples in the batch.
- ``detection_loss``: sum over {object, gripper, target} of mean_i ||p_hat_i - p_i||^2 (metres^2).
- ``actor_loss``: lambda_q * (-mean Q1(s, pi(s))) + lambda_bc * BC + lambda_det * detection
  + lambda_action_l2 * mean pi^2.
- ``priorities``: p_i = delta_i^2 + lambda |grad_a Q1(s_i, a_i)|^2 + eps (+ eps_D for demos), with
  delta_i^2 = (1-step TD error)^2 + lambda_n (n-step TD error)^2 of critic 1, i.e. the sample's own TD loss.
"""

from __future__ import annotations

from typing import NamedTuple, Sequence

import torch
from torch import Tensor


class CriticTerms(NamedTuple):
    """Named critic-loss terms (scalars) and per-sample TD errors of critic 1 (B,), detached."""

    loss: Tensor
    loss_1: Tensor
    loss_n: Tensor
    l2: Tensor
    td_1: Tensor
    td_n: Tensor


class ActorTerms(NamedTuple):
    """Named actor-loss terms (scalars) and diagnostics (detached)."""

    loss: Tensor
    policy: Tensor
    bc: Tensor
    detection: Tensor
    action_l2: Tensor
    q_filter_pass: Tensor
    """Fraction of demo samples where Q1(s, a_D) > Q1(s, pi(s)) (NaN when the batch holds no demo)."""
    q_demo: Tensor
    """Mean Q1(s, a_D) over demo samples (NaN without demos)."""
    q_pi_demo: Tensor
    """Mean Q1(s, pi(s)) over demo samples (NaN without demos)."""
    det_errors: Tensor
    """(3,) mean Euclidean error of the predicted object, gripper and target positions, metres (NaN if none)."""


def td_target(reward: Tensor, discount: Tensor, next_q: Tensor, clip: tuple[float, float] | None) -> Tensor:
    """y (B,) = reward (B,) + discount (B,) * min over critics of next_q (K, B), clipped to ``clip`` if given."""
    y = reward + discount * next_q.min(dim=0).values
    return y.clamp(clip[0], clip[1]) if clip is not None else y


def feasible_return_range(gamma: float) -> tuple[float, float]:
    """[0, 1/(1-gamma)]: every discounted return of rewards in {0, 1} lies here."""
    return 0.0, 1.0 / (1.0 - gamma)


def critic_loss(
    q: Tensor,
    target_1: Tensor,
    target_n: Tensor | None,
    *,
    weights: Tensor,
    lambda_n: float,
    critic_l2: float,
    weight_matrices: Sequence[Tensor],
) -> CriticTerms:
    """Importance-weighted 1-step + n-step TD loss (Eq. 3) of each critic q (K, B), plus critic_l2 * sum ||W||^2.
    ``target_n`` may be None (no n-step term); targets must already be detached. The agent passes critic_l2 = 0 and
    adds the L2 term's gradient, 2 critic_l2 W, as Adam's coupled weight decay in its fused step (``Agent``; the
    test ``test_critic_l2_as_weight_decay_equals_the_loss_term`` checks that the two give the same update)."""
    err_1 = target_1.unsqueeze(0) - q  # (K, B)
    loss_1 = (weights * err_1.pow(2)).mean(dim=1).sum()
    if target_n is not None and lambda_n > 0:
        err_n = target_n.unsqueeze(0) - q
        loss_n = (weights * err_n.pow(2)).mean(dim=1).sum()
        td_n = err_n[0].detach()
    else:
        loss_n = q.new_zeros(())
        td_n = torch.zeros_like(err_1[0]).detach()
    l2 = sum((w.pow(2).sum() for w in weight_matrices), q.new_zeros(())) if critic_l2 > 0 else q.new_zeros(())
    loss = loss_1 + lambda_n * loss_n + critic_l2 * l2
    return CriticTerms(loss=loss, loss_1=loss_1.detach(), loss_n=loss_n.detach(), l2=l2.detach(), td_1=err_1[0].detach(),
                       td_n=td_n)


def bc_loss(
    pi: Tensor, a_demo: Tensor, *, is_demo: Tensor, q_demo: Tensor, q_pi: Tensor, q_filter: bool
) -> tuple[Tensor, Tensor]:
    """Behaviour cloning with the Q-filter (Eq. 6).

    pi, a_demo (B, A); is_demo (B,) bool; q_demo = Q1(s, a_D), q_pi = Q1(s, pi(s)) (B,) (only compared, no
    gradient). Returns (loss scalar, mask (B,) float: 1 where BC applies). BC applies on demo samples where
    Q1(s, a_D) > Q1(s, pi(s)) -- the demo action looks better than the policy's -- or on every demo sample
    when ``q_filter`` is False.
    """
    mask = is_demo.clone()
    if q_filter:
        mask &= q_demo.detach() > q_pi.detach()
    per_sample = (pi - a_demo).pow(2).mean(dim=-1)  # (B,)
    n_demo = is_demo.sum().clamp(min=1)
    return (per_sample * mask).sum() / n_demo, mask.float()


def detection_loss(pred: Tensor, target: Tensor) -> tuple[Tensor, Tensor]:
    """pred, target (B, 9) = [object, gripper, target] x (x, y, z) metres -> (loss, errors (3,) metres)."""
    sq = (pred - target).pow(2).view(-1, 3, 3).sum(dim=-1)  # (B, 3) squared distances
    return sq.mean(dim=0).sum(), sq.detach().sqrt().mean(dim=0)


def actor_loss(
    q_pi: Tensor,
    pi: Tensor,
    *,
    a_demo: Tensor,
    is_demo: Tensor,
    q_demo: Tensor,
    det_pred: Tensor | None = None,
    det_target: Tensor | None = None,
    lambda_q: float = 1.0,
    lambda_bc: float = 0.0,
    q_filter: bool = True,
    lambda_det: float = 0.0,
    lambda_action_l2: float = 0.0,
) -> ActorTerms:
    """lambda_q * (-mean Q1(s, pi(s))) (Eq. 5) + lambda_bc * BC (Eq. 6) + lambda_det * detection + action L2.

    q_pi (B,) carries the gradient to the actor; q_demo (B,) is Q1(s, a_D), used only by the Q-filter.
    """
    zero = q_pi.new_zeros(())
    nan = q_pi.new_full((), float("nan"))
    policy = -q_pi.mean()
    if lambda_bc > 0 or q_filter:
        bc, mask = bc_loss(pi, a_demo, is_demo=is_demo, q_demo=q_demo, q_pi=q_pi, q_filter=q_filter)
    else:
        bc, mask = zero, is_demo.float()
    if det_pred is not None and det_target is not None and lambda_det > 0:
        det, det_errors = detection_loss(det_pred, det_target)
    elif det_pred is not None and det_target is not None:
        det, det_errors = zero, detection_loss(det_pred.detach(), det_target)[1]
    else:
        det, det_errors = zero, q_pi.new_full((3,), float("nan"))
    action_l2 = pi.pow(2).mean()
    loss = lambda_q * policy + lambda_bc * bc + lambda_det * det + lambda_action_l2 * action_l2
    n_demo = int(is_demo.sum())
    if n_demo:
        demo = is_demo
        q_filter_pass = (mask[demo]).mean() if q_filter else (q_demo[demo] > q_pi[demo]).float().mean()
        q_demo_mean, q_pi_demo_mean = q_demo[demo].mean(), q_pi[demo].mean()
    else:
        q_filter_pass = q_demo_mean = q_pi_demo_mean = nan
    return ActorTerms(
        loss=loss, policy=policy.detach(), bc=bc.detach(), detection=det.detach(), action_l2=action_l2.detach(),
        q_filter_pass=q_filter_pass.detach(), q_demo=q_demo_mean.detach(), q_pi_demo=q_pi_demo_mean.detach(),
        det_errors=det_errors,
    )


def action_gradient_sq(grad_a: Tensor) -> Tensor:
    """|grad_a Q1(s_i, a_i)|^2 (B,): the priority's gradient term, from the per-sample action gradient ``grad_a``
    (B, A) of the first critic.

    ``TwinCritic.forward_with_action_grad`` gives ``grad_a`` with Q in one forward pass, with no second backward
    through the critic; samples are independent, so the gradient of sum_i Q1_i with respect to the batch of
    actions is the per-sample gradient (``tests/test_losses.py`` checks it against autograd sample by sample)."""
    return grad_a.float().pow(2).sum(dim=-1)


def priorities(
    td_1: Tensor,
    td_n: Tensor,
    grad_sq: Tensor,
    is_demo: Tensor,
    *,
    lambda_n: float,
    lambda_grad: float,
    eps: float,
    eps_demo: float,
) -> Tensor:
    """p_i (B,) = delta_i^2 + lambda |grad_a Q(s_i, a_i)|^2 + eps + eps_D * is_demo_i (the paper, after DDPGfD)."""
    delta_sq = td_1.pow(2) + lambda_n * td_n.pow(2)
    return delta_sq + lambda_grad * grad_sq + eps + eps_demo * is_demo.float()


__all__ = ["ActorTerms", "CriticTerms", "action_gradient_sq", "actor_loss", "bc_loss", "critic_loss",
           "detection_loss", "feasible_return_range", "priorities", "td_target"]
