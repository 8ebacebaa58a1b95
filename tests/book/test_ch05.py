"""Chapter 05's helpers: code excerpts, the exercise references and suspects, the bad demonstrator, the runs with
its demos, the Q-gap over demo states, the shipped full-run pass rates and the widget."""

from __future__ import annotations

import json

import numpy as np
import pytest
import torch

from ddpgfd_core import book
from ddpgfd_core.algo import losses


def test_source_excerpt_picks_the_lines_between_two_markers():
    text = book.source_excerpt(losses.bc_loss, "mask = is_demo.clone()", "return (per_sample")
    lines = text.splitlines()
    assert lines[0] == "mask = is_demo.clone()" and lines[-1].startswith("return (per_sample * mask)")
    assert "q_demo.detach() > q_pi.detach()" in text  # the filter is in what the chapter shows
    shown = str(book.source_of(losses.bc_loss))  # what book.show_source displays in the page
    assert "ddpgfd_core/algo/losses.py" in shown and "def bc_loss(" in shown
    with pytest.raises(ValueError, match="start='no such line' is not in the source of bc_loss"):
        book.source_excerpt(losses.bc_loss, "no such line")
    with pytest.raises(ValueError, match="end='nowhere' is not in the source"):
        book.source_excerpt(losses.bc_loss, "mask = is_demo.clone()", "nowhere")


def test_the_reference_is_eq6_as_the_library_writes_it():
    pi = torch.tensor([[0.5, 0.0], [0.0, 0.0], [1.0, 1.0], [0.2, 0.2]])
    a_demo = torch.tensor([[0.0, 0.0], [1.0, 0.0], [0.0, 0.0], [0.9, -0.9]])
    is_demo = torch.tensor([True, True, True, False])
    q_demo, q_pi = torch.tensor([10.0, 5.0, 3.0, 9.0]), torch.tensor([8.0, 6.0, 3.0, 1.0])
    # row 0 passes (10 > 8); row 1 fails; row 2 ties (dropped); row 3 is not a demo: 0.125 / 3 demo rows
    assert book.filtered_bc_reference(pi, a_demo, is_demo, q_demo, q_pi) == pytest.approx(0.125 / 3)
    cases = book.bc_loss_cases(seed=0)
    assert any(not c[2].any() for c in cases) and any(c[2].all() for c in cases)
    assert any(torch.equal(c[3], c[4]) for c in cases)  # a batch of ties
    assert book.filtered_bc_reference(*next(c for c in cases if not c[2].any())) == 0.0
    assert all(np.isfinite(book.filtered_bc_reference(*c)) for c in cases)


def test_a_wrong_bc_loss_gets_the_hint_and_no_expected_value(capsys):
    def by_passing_rows(pi, a_demo, is_demo, q_demo, q_pi):  # divides by the rows that pass: a common mistake
        mask = is_demo & (q_demo > q_pi)
        return float(((pi - a_demo).pow(2).mean(-1) * mask).sum() / mask.sum().clamp(min=1))

    def right(pi, a_demo, is_demo, q_demo, q_pi):
        mask = is_demo & (q_demo > q_pi)
        return float(((pi - a_demo).pow(2).mean(-1) * mask).sum() / is_demo.sum().clamp(min=1))

    cases = book.bc_loss_cases(seed=0)
    assert book.check_function(by_passing_rows, book.filtered_bc_reference, cases, "my_bc_loss", show_case=False,
                               hint="HINT") is False
    out = capsys.readouterr().out
    assert "HINT" in out and "hidden case" in out and "expected" not in out and "tensor" not in out
    assert book.check_function(right, book.filtered_bc_reference, cases, "my_bc_loss", show_case=False) is True


def test_the_smooth_filter_leaks_a_gradient_into_q_pi_and_the_library_does_not():
    pi, a_demo, is_demo, q_demo, q_pi = book.bug_case()
    book.smooth_q_filter_bc_loss(pi, a_demo, is_demo, q_demo, q_pi).backward()
    leaked = q_pi.grad.clone()
    assert leaked[:2].abs().min() > 0 and leaked[2] == 0  # demo rows only: agent rows carry no weight
    q_pi.grad = None
    loss, _ = losses.bc_loss(pi.requires_grad_(), a_demo, is_demo=is_demo, q_demo=q_demo, q_pi=q_pi, q_filter=True)
    loss.backward()
    assert q_pi.grad is None and pi.grad is not None


def test_bad_demos_with_no_noise_and_no_turn_are_the_scripted_ones():
    from ddpgfd_core.envs.toy import collect_demos

    kw = {"goal_threshold": 0.2}
    mine, library = book.bad_demos(3, 5, kw, demo_noise=0.0, demo_turn=0.0), collect_demos(3, 5, kw)
    for a, b in zip(mine, library):
        np.testing.assert_array_equal(a.actions, b.actions)
        assert a.seed == b.seed and a.success == b.success
    bad = book.demonstrator_score(**book.BAD_DEMONSTRATOR, episodes=40)
    good = book.demonstrator_score(demo_noise=0.0, demo_turn=0.0, episodes=40)
    assert good["success_rate"] == 1.0 and bad["success_rate"] < 0.9 and bad["return_mean"] < good["return_mean"]
    with pytest.raises(ValueError, match=r"demo_turn=200 is not allowed; use a number in \[-180, 180\]"):
        book.bad_demos(1, 0, kw, demo_noise=0.0, demo_turn=200)
    with pytest.raises(ValueError, match=r"demo_noise=nan is not allowed"):
        book.bad_demos(1, 0, kw, demo_noise=float("nan"), demo_turn=0.0)


def test_a_run_with_the_bad_demonstrator_trains_on_its_successful_demos():
    from ddpgfd_core.run.build import DEMO_SEED_BASE

    result = book.train_bc(5.0, True, demo_noise=0.3, demo_turn=60.0, steps=60, seed=0)
    cfg = result.config
    assert cfg.train.demo_episodes == 10 and cfg.train.pretrain_steps > 0 and result.summary["env_steps"] == 60
    raw = book.bad_demos(10, DEMO_SEED_BASE, {"goal_threshold": 0.2}, demo_noise=0.3, demo_turn=60.0)
    kept = [d for d in raw if d.success]
    assert 0 < result.summary["demos_kept"] == len(kept) < 10
    stored = result.trainer.replay.demo_transitions
    assert stored == sum(len(d) for d in kept)
    for episode, d in zip(result.trainer.demos, kept):
        np.testing.assert_array_equal(episode.actions, d.actions)
    x, y = book.run_curve(result, "success_rate")
    assert x[0] == 0 and result.metrics[0]["kind"] == "pretrain" and len(x) == len(y)


def test_q_gap_uses_the_inputs_the_agent_acts_on():
    result = book.train_bc(5.0, True, steps=30, seed=1)
    agent, demos = result.trainer.agent, result.trainer.demos
    d = book.q_gap(agent, demos[:2])
    n = sum(len(e) for e in demos[:2])
    assert d["gap"].shape == d["distance"].shape == d["kept"].shape == (n,)
    assert np.array_equal(d["kept"], d["gap"] > 0)
    # the distance is to the action the agent takes (normalised inputs), not to the actor on raw states
    first = demos[0]
    action = agent.act({"state": first.obs["state"][0]}, explore=False)
    assert d["distance"][0] == pytest.approx(float(np.linalg.norm(action - first.actions[0])), abs=1e-5)
    book.plot_q_gap({"demo states": d})


def test_fidelity_pass_rates_come_from_the_shipped_files(tmp_path):
    data = book.fidelity_q_filter()
    assert {r["method"] for r in data["rows"]} == {"ours", "rainbow_ddpg"}
    assert all(r["task"] == "pick_and_place" and 0 <= r["q_filter_pass"] <= 1 for r in data["rows"])
    assert len(data["commit"]) == 40 and set(data["entries"]) == {"ours", "rainbow_ddpg"}
    summary = json.load(open(f"{book.BUFFER_5E4_DIR}/summary.json"))
    assert data["commit"] == summary["commit"]
    assert data["entries"]["ours"]["seeds"] == [0, 1, 2] and data["entries"]["rainbow_ddpg"]["seeds"] == [0, 1, 2, 3, 4]
    assert {int(r["seed"]) for r in data["rows"] if r["method"] == "rainbow_ddpg"} == {0, 1, 2, 3, 4}
    book.plot_fidelity_q_filter(data)
    with pytest.raises(ValueError, match="lacks curves.csv or summary.json"):
        book.fidelity_q_filter(folder=str(tmp_path))


def test_fidelity_pass_rates_leave_runs_in_progress_out(tmp_path):
    header = "task,method,obs,action_dims,seed,env_steps,eval_episodes,success_rate,q_filter_pass,actor_bc\n"
    (tmp_path / "curves.csv").write_text(header + "stack,ours,state,5,0,10,20,0.5,0.3,0.1\n"
                                         "stack,rainbow_ddpg,state,5,0,10,20,0.1,0.9,0.1\n"
                                         "stack,ours,pixels,5,0,10,20,0.0,0.5,0.1\n")
    base = {"task": "stack", "obs": "state", "action_dims": 5, "seeds": [0], "env_steps": [10],
            "target_steps": [10], "final_success": [0.5]}
    entries = [{**base, "method": "ours", "finished": [True], "final_test": [0.4]},
               {**base, "method": "rainbow_ddpg", "finished": [False], "final_test": [None], "target_steps": [50]},
               {**base, "method": "ours", "obs": "pixels", "finished": [True], "final_test": [0.0]}]
    (tmp_path / "summary.json").write_text(json.dumps({"command": "c", "commit": "0" * 40, "entries": entries}))
    data = book.fidelity_q_filter(folder=str(tmp_path), task="stack")
    assert set(data["entries"]) == {"ours"} and [r["q_filter_pass"] for r in data["rows"]] == [0.3]  # state only
    assert data["unfinished"] == ["stack, rainbow_ddpg, state, 5-D: 1 seed, 0 finished; seed 0 at 10 of 50 env steps"]
    with pytest.raises(ValueError, match=r"no finished entry for task='stack'.*\(in progress: stack, rainbow_ddpg"):
        book.fidelity_q_filter(folder=str(tmp_path), task="stack", methods=("rainbow_ddpg",))


def test_bc_only_kuka_refuses_too_few_demos_and_keeps_held_out_demos_apart():
    path = book.shipped_demo_path("pick_and_place", 5)
    if path is None:
        pytest.skip("no shipped pick-and-place demo file")
    with pytest.raises(ValueError, match=r"needs 1010 demos"):
        book.bc_only_kuka(path, demo_counts=(1000,), held_out=10)
    runs = book.bc_only_kuka(path, demo_counts=(2, 3), updates=4, chunks=2, eval_episodes=1, held_out=1)
    assert list(runs) == [2, 3] and [r["updates"] for r in runs[3]] == [2, 4]
    assert all(np.isfinite(r["train_bc"]) and np.isfinite(r["held_out_bc"]) for rows in runs.values() for r in rows)


def test_grid_table_reads_the_runs():
    def fake(seed: int, final: float) -> book.RunResult:
        return book.RunResult(config=book.bc_config(steps=100, seed=seed), trainer=None, seconds=2.0, metrics=[
            {"kind": "pretrain", "env_steps": 0, "success_rate": 0.0, "q_filter_pass": 0.9, "actor_bc": 0.5,
             "return_mean": 0.0},
            {"kind": "eval", "env_steps": 50, "success_rate": 0.5, "q_filter_pass": 0.4, "actor_bc": 0.2,
             "return_mean": 1.0},
            {"kind": "eval", "env_steps": 100, "success_rate": final, "q_filter_pass": 0.2, "actor_bc": 0.1,
             "return_mean": 2.0}])

    rows = book.grid_table({"BC + Q-filter": [fake(0, 1.0), fake(1, 0.5)]})
    assert rows[0]["final"] == [1.0, 0.5] and rows[0]["after_pretraining"] == [0.0, 0.0]
    assert rows[0]["q_filter_pass"] == pytest.approx(0.3) and rows[0]["seconds"] == 4.0  # step 0 left out


def test_the_widget_runs_nothing_until_pressed_and_reports_bad_values_in_one_line(capsys):
    w = book.bc_widget()
    assert w.last is None and w.manual_button.description == "Train"
    w.f(lambda_bc=-1.0, q_filter=True, demo_noise=0.0, demo_turn=0.0, steps=100, seed=0)
    w.f(lambda_bc=5.0, q_filter=True, demo_noise=0.0, demo_turn=400.0, steps=100, seed=0)
    w.f(lambda_bc=5.0, q_filter=True, demo_noise=0.0, demo_turn=0.0, steps=0, seed=0)
    assert capsys.readouterr().out.strip().splitlines() == [
        "Not run: BC weight lambda_bc = -1.0 is not allowed; use a number in [0.0, inf].",
        "Not run: demo turn (degrees) = 400.0 is not allowed; use a number in [-180, 180].",
        "Not run: env steps = 0 is not allowed; use an integer >= 1.",
    ]
    assert w.last is None


def test_each_press_adds_a_curve_a_second_keeps_the_first_and_clear_forgets(capsys):
    import matplotlib.pyplot as plt

    w = book.bc_widget()
    assert w.clear_button.description == "Clear curves" and any(w.clear_button in getattr(c, "children", ())
                                                                 for c in w.children)
    for lambda_bc in (5.0, 0.5):
        w.f(lambda_bc=lambda_bc, q_filter=True, demo_noise=0.0, demo_turn=0.0, steps=30, seed=0)
        plt.close("all")
    w.f(lambda_bc=-1.0, q_filter=True, demo_noise=0.0, demo_turn=0.0, steps=30, seed=0)  # rejected: not added
    assert [label for _, label, _ in w.history.labelled()] == ["run 1: lambda_bc=5", "run 2: lambda_bc=0.5"]
    first, second = (r for _, _, r in w.history.runs)
    assert first.config.agent.lambda_bc == 5.0 and second is w.last and second.config.agent.lambda_bc == 0.5
    out = capsys.readouterr().out
    assert "run 1: " in out and "run 2: " in out and "(2 curves drawn)" in out
    assert out.strip().splitlines()[-1].startswith("Not run: BC weight lambda_bc = -1.0 is not allowed")
    w.clear_button.click()
    assert len(w.history) == 0 and w.history.labelled() == []
    assert "Cleared 2 earlier runs" in capsys.readouterr().out
