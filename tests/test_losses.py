"""Losses on hand-computed batches: Q-filter, priorities' gradient term, target clipping, critic terms."""

from __future__ import annotations

import pytest
import torch

from ddpgfd_core.algo import losses as L
from ddpgfd_core.algo.networks import TwinCritic

torch.set_num_threads(1)


def test_bc_q_filter_mask_and_value_by_hand():
    pi = torch.tensor([[0.0, 0.0], [0.5, 0.5], [1.0, -1.0], [0.2, 0.2]])
    a_d = torch.tensor([[1.0, 1.0], [0.5, -0.5], [0.0, 0.0], [0.0, 0.0]])
    is_demo = torch.tensor([True, True, True, False])
    q_demo = torch.tensor([2.0, 1.0, 5.0, 9.0])
    q_pi = torch.tensor([1.0, 3.0, 4.0, 0.0])
    # BC applies where the demo action looks better: Q(s, a_D) > Q(s, pi(s)) -> rows 0 and 2 (row 3: not a demo)
    loss, mask = L.bc_loss(pi, a_d, is_demo=is_demo, q_demo=q_demo, q_pi=q_pi, q_filter=True)
    assert mask.tolist() == [1.0, 0.0, 1.0, 0.0]
    # per-sample mean squared error: row0 (1+1)/2 = 1, row2 (1+1)/2 = 1; divided by the 3 demos in the batch
    assert loss.item() == pytest.approx(2.0 / 3.0)
    loss_nf, mask_nf = L.bc_loss(pi, a_d, is_demo=is_demo, q_demo=q_demo, q_pi=q_pi, q_filter=False)
    assert mask_nf.tolist() == [1.0, 1.0, 1.0, 0.0]
    assert loss_nf.item() == pytest.approx((1.0 + 0.5 + 1.0) / 3.0)  # row1: (0 + 1) / 2
    terms = L.actor_loss(q_pi, pi, a_demo=a_d, is_demo=is_demo, q_demo=q_demo, lambda_q=1.0, lambda_bc=2.0, q_filter=True)
    assert terms.q_filter_pass.item() == pytest.approx(2.0 / 3.0)
    assert terms.loss.item() == pytest.approx(-q_pi.mean().item() + 2.0 * 2.0 / 3.0)
    assert terms.q_demo.item() == pytest.approx(8.0 / 3.0) and terms.q_pi_demo.item() == pytest.approx(8.0 / 3.0)


def test_bc_gradient_reaches_policy_only_on_filtered_rows():
    pi = torch.zeros(2, 1, requires_grad=True)
    loss, _ = L.bc_loss(pi, torch.ones(2, 1), is_demo=torch.tensor([True, True]), q_demo=torch.tensor([1.0, 0.0]),
                        q_pi=torch.tensor([0.0, 1.0]), q_filter=True)
    loss.backward()
    assert pi.grad[:, 0].tolist() == [pytest.approx(-1.0), 0.0]  # d/dpi (pi - 1)^2 / 2 demos


def test_priority_gradient_term_matches_autograd_on_tiny_critic():
    torch.manual_seed(0)
    critic = TwinCritic(3, 2, (5, 4), n_critics=2)
    state, action = torch.randn(6, 3), torch.randn(6, 2)
    grad_sq = L.action_gradient_sq(critic.forward_with_action_grad(state, action)[1])
    for i in range(6):  # per sample, autograd of Q1 alone
        a_i = action[i : i + 1].detach().requires_grad_(True)
        (g,) = torch.autograd.grad(critic(state[i : i + 1], a_i)[0].sum(), a_i)
        assert grad_sq[i].item() == pytest.approx(g.pow(2).sum().item(), rel=1e-5)
    td_1, td_n = torch.tensor([1.0, 2, 0, 0, 0, 0]), torch.tensor([2.0, 0, 0, 0, 0, 1])
    is_demo = torch.tensor([True, False, False, False, False, False])
    p = L.priorities(td_1, td_n, grad_sq, is_demo, lambda_n=0.5, lambda_grad=0.3, eps=1e-3, eps_demo=0.1)
    expected = td_1**2 + 0.5 * td_n**2 + 0.3 * grad_sq + 1e-3 + 0.1 * is_demo.float()
    assert torch.allclose(p, expected)


def test_td_target_min_of_twins_and_clipping():
    gamma = 0.98
    lo, hi = L.feasible_return_range(gamma)
    assert (lo, hi) == (0.0, pytest.approx(50.0))
    reward = torch.tensor([1.0, 0.0, 1.0])
    discount = torch.tensor([gamma, gamma, 0.0])  # last one terminal
    next_q = torch.tensor([[60.0, -5.0, 7.0], [70.0, 3.0, 8.0]])
    y = L.td_target(reward, discount, next_q, (lo, hi))
    assert y.tolist() == [pytest.approx(50.0), 0.0, 1.0]  # 1 + 0.98 * 60 clipped; min(-5, 3) -> clipped at 0
    y_raw = L.td_target(reward, discount, next_q, None)
    assert y_raw.tolist() == [pytest.approx(1 + gamma * 60), pytest.approx(-5 * gamma), 1.0]


def test_critic_loss_terms_by_hand():
    q = torch.tensor([[1.0, 2.0], [0.0, 2.0]], requires_grad=True)  # K=2 critics, B=2
    y1, yn = torch.tensor([2.0, 2.0]), torch.tensor([1.0, 4.0])
    w = torch.tensor([1.0, 0.5])
    weight = torch.tensor([[1.0, 2.0]])
    c = L.critic_loss(q, y1, yn, weights=w, lambda_n=0.5, critic_l2=0.1, weight_matrices=[weight])
    # 1-step: critic1 mean(1*1, 0.5*0) = 0.5, critic2 mean(1*4, 0) = 2 -> 2.5
    # n-step: critic1 mean(0, 0.5*4) = 1, critic2 mean(1*1, 0.5*4) = 1.5 -> 2.5
    assert c.loss_1.item() == pytest.approx(2.5) and c.loss_n.item() == pytest.approx(2.5)
    assert c.l2.item() == pytest.approx(5.0)
    assert c.loss.item() == pytest.approx(2.5 + 0.5 * 2.5 + 0.1 * 5.0)
    assert c.td_1.tolist() == [1.0, 0.0] and c.td_n.tolist() == [0.0, 2.0]  # y - Q1


def test_detection_loss_per_target_errors():
    pred = torch.zeros(2, 9)
    target = torch.tensor([[3.0, 4, 0, 0, 0, 1, 0, 0, 0], [0, 0, 0, 0, 0, 1, 0, 0, 2]])
    loss, errors = L.detection_loss(pred, target)
    assert errors.tolist() == [pytest.approx(2.5), pytest.approx(1.0), pytest.approx(1.0)]
    assert loss.item() == pytest.approx(25 / 2 + 1 + 4 / 2)
