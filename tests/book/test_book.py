"""The book plumbing: run sizes, headless execution of notebooks, showing the library's code, figures and the
animation player, and the exercise checkers of chapters 00-04."""

import os
import re
import sys

import nbformat
import numpy as np
import pytest

from ddpgfd_core import book
from ddpgfd_core.book import execute_notebooks, notebook_paths, run_size


def test_run_size(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.delenv("DDPGFD_SIZE", raising=False)
    assert run_size() == "class"
    monkeypatch.setenv("DDPGFD_SIZE", "quick")
    assert run_size() == "quick"
    monkeypatch.setenv("DDPGFD_SIZE", "huge")
    with pytest.raises(ValueError, match="DDPGFD_SIZE='huge' is not a run size"):
        run_size()


def test_headless_execution_reports_ok_and_errors(tmp_path, monkeypatch: pytest.MonkeyPatch) -> None:
    good = nbformat.v4.new_notebook(cells=[nbformat.v4.new_code_cell("import os; print(os.environ['DDPGFD_SIZE'])")])
    bad = nbformat.v4.new_notebook(cells=[nbformat.v4.new_code_cell("1 / 0")])
    nbformat.write(good, tmp_path / "00_good.ipynb")
    nbformat.write(bad, tmp_path / "01_bad.ipynb")
    monkeypatch.setenv("DDPGFD_SIZE", "class")
    paths = notebook_paths(str(tmp_path))
    assert [p.split("/")[-1] for p in paths] == ["00_good.ipynb", "01_bad.ipynb"]
    results = execute_notebooks(paths, out_dir=str(tmp_path / "out"), size="quick")
    assert results[0]["status"] == "ok" and results[1]["status"].startswith("error")
    executed = nbformat.read(tmp_path / "out" / "00_good.ipynb", as_version=4)
    assert executed.cells[0].outputs[0]["text"].strip() == "quick"


# --------------------------------------------------------------------------------------------- show_source
def test_source_of_names_file_and_lines_and_cuts_excerpts() -> None:
    import inspect

    from ddpgfd_core.algo import losses
    from ddpgfd_core.book import source_of
    from ddpgfd_core.run.trainer import Trainer

    src = source_of(losses.td_target)
    lines, first = inspect.getsourcelines(losses.td_target)
    assert src.path == "ddpgfd_core/algo/losses.py" and (src.first, src.last) == (first, first + len(lines) - 1)
    assert src.text.startswith("def td_target(") and src.header.endswith(": algo.losses.td_target")
    loop = source_of(Trainer.run, "# --- collect, store", "st.updates += 1")
    assert loop.text.splitlines()[0] == "# --- collect, store, update, evaluate, checkpoint ---"  # dedented
    assert loop.text.rstrip().endswith("st.updates += 1") and first < loop.first < loop.last
    with pytest.raises(ValueError, match="start='no such line' is not in the source of run.trainer.Trainer.run"):
        source_of(Trainer.run, "no such line")
    with pytest.raises(ValueError, match="has no Python source"):
        source_of(3)


def test_show_source_prints_outside_jupyter(capsys) -> None:
    from ddpgfd_core.algo import losses
    from ddpgfd_core.book import show_source

    assert show_source(losses.feasible_return_range) is None
    out = capsys.readouterr().out
    assert out.startswith("# ddpgfd_core/algo/losses.py, lines ") and "def feasible_return_range" in out


# ------------------------------------------------------------------------------------------------- figures
def test_figure_png_reduces_pictures_only() -> None:
    import io

    import matplotlib.pyplot as plt
    from PIL import Image

    from ddpgfd_core.book import figure_png

    rng = np.random.default_rng(0)
    fig = book.frame_strip([rng.integers(0, 255, (30, 40, 3), dtype=np.uint8) for _ in range(7)],
                           [f"t={t}" for t in range(7)], "strip", per_row=4)
    assert np.array(fig.axes).size == 8 and sum(bool(ax.images) for ax in fig.axes) == 7  # 2 rows of 4
    assert Image.open(io.BytesIO(figure_png(fig))).mode == "P"  # a palette of at most 256 colours
    plt.close(fig)
    fig, ax = plt.subplots()
    ax.plot([0, 1], [1, 0])
    assert Image.open(io.BytesIO(figure_png(fig))).mode == "RGBA"  # plots keep every colour
    plt.close(fig)
    with pytest.raises(ValueError, match="at least one frame"):
        book.frame_strip([])


def test_animate_frames_embeds_one_jpeg_per_frame() -> None:
    frames = [np.full((24, 32, 3), 20 * i, np.uint8) for i in range(5)]
    html = book.animate_frames(frames, [f"step {i}" for i in range(5)]).data
    assert html.count("data:image/jpeg;base64") == 5 and "<script" in html
    with pytest.raises(ValueError, match="titles has 2 entries for 5 frames"):
        book.animate_frames(frames, ["a", "b"])
    with pytest.raises(ValueError, match="frame_format='gif' is not allowed"):
        book.animate_frames(frames, frame_format="gif")


def test_shipped_policy_plays_the_same_episode_twice() -> None:
    """The policy chapter 00 plays: its manifest and evaluation, and a deterministic rollout with a picture per step."""
    info = book.shipped_policy()
    assert info["manifest"]["method"] == "ours" and info["manifest"]["obs"] == "state"
    assert info["evaluation"]["episodes"] == 50 and 0.0 <= info["evaluation"]["success_rate"] <= 1.0
    a = book.policy_episode(book.SHIPPED_POLICY, seed=1000700000, size=(32, 24))
    b = book.policy_episode(book.SHIPPED_POLICY, seed=1000700000, size=(32, 24))
    assert len(a.frames) == len(a) + 1 == 51 and a.frames[0].shape == (24, 32, 3)
    assert np.array_equal(a.rewards, b.rewards) and a.success == b.success
    with pytest.raises(FileNotFoundError, match="no policy file at"):
        book.shipped_policy("/nonexistent/policy.pt")


# ----------------------------------------------------------------------------------------------- chapter 00
def test_tcp_target_is_what_the_env_commands(monkeypatch: pytest.MonkeyPatch) -> None:
    import gymnasium as gym

    env = gym.make("ddpgfd/KukaPickAndPlace-v0", action_dims=5).unwrapped
    asked = []
    real_apply = env.robot.apply
    monkeypatch.setattr(env.robot, "apply", lambda target, *rest: (asked.append(np.array(target)),
                                                                     real_apply(target, *rest))[1])
    try:
        env.reset(seed=0)
        for action in ([1.0, 0.0, 0.0, 0.0, 1.0], [0.0, -2.0, -1.0, 0.5, -1.0], [0.3, 0.3, 3.0, 0.0, 0.0]):
            tcp = env.robot.tcp_position().copy()
            env.step(np.array(action, np.float32))
            np.testing.assert_allclose(asked[-1], book.tcp_target(tcp, np.array(action, np.float32)), atol=1e-9)
    finally:
        env.close()


def test_check_tcp_target_hides_its_cases(capsys) -> None:
    assert book.check_tcp_target(None) is None
    assert book.check_tcp_target(lambda *a: book.tcp_target(*a)) is True
    assert book.check_tcp_target(lambda tcp, a: np.asarray(tcp) + 0.025 * np.asarray(a)[:3]) is False  # no clip
    out = capsys.readouterr().out
    assert "hidden case" in out and "expected" not in out and "kuka_env.py" in out


def test_check_function_wants_the_same_shape(capsys) -> None:
    assert book.check_function(lambda x: 1.0, lambda x: np.ones(3), [(0,)], "f") is False  # a scalar broadcasts


# ------------------------------------------------------------------------------------------ DDPGFD_SIZE=full
_OPENED: list[str] | None = None


def _audit(event: str, args: tuple) -> None:
    if _OPENED is not None and event == "open" and isinstance(args[0], (str, bytes)):
        _OPENED.append(os.path.realpath(os.fsdecode(args[0])))


def _shipped_data_cells() -> list[tuple[str, int, str]]:
    cells = []
    for path in notebook_paths():
        name = os.path.basename(path)
        if not name[:2] in ("00", "01", "02", "03", "04"):
            continue
        nb = nbformat.read(path, as_version=4)
        for i, cell in enumerate(nb.cells):
            if cell.cell_type == "code" and "shipped-data" in cell.metadata.get("tags", []):
                cells.append((name, i, cell.source))
    return cells


def test_the_chapters_that_show_full_runs_mark_those_cells() -> None:
    names = sorted({name for name, _, _ in _shipped_data_cells()})
    assert names == ["00_setup_and_tour.ipynb", "03_demonstrations_and_prioritized_replay.ipynb",
                     "04_demo_reward_relabelling.ipynb"]


@pytest.mark.parametrize("name,index,source", _shipped_data_cells(), ids=lambda v: str(v)[:40])
def test_shipped_data_cells_read_the_shipped_files_at_full_size(name, index, source, monkeypatch, capsys) -> None:
    """Each cell tagged ``shipped-data`` names the files it reads (``# reads data/...``); run at
    ``DDPGFD_SIZE=full``, it opens every one of them (the README: ``full`` reads the shipped runs in data/)."""
    global _OPENED
    import re

    import matplotlib.pyplot as plt

    monkeypatch.setenv("DDPGFD_SIZE", "full")
    declared = re.findall(r"data/[\w./-]+\w", "\n".join(l for l in source.splitlines() if l.startswith("# reads")))
    assert declared, f"cell {index} of {name} does not say which shipped files it reads (# reads data/...)"
    if not hasattr(_audit, "installed"):
        sys.addaudithook(_audit)
        _audit.installed = True
    namespace: dict = {}
    exec("import os, json\nimport numpy as np\nimport gymnasium as gym\nfrom ddpgfd_core import book", namespace)
    _OPENED = []
    try:
        exec(compile(source, f"{name}[{index}]", "exec"), namespace)
    finally:
        opened, _OPENED = set(_OPENED), None
        plt.close("all")
    for rel in declared:
        assert os.path.realpath(os.path.join(book.ROOT, rel)) in opened, f"{name} cell {index} did not read {rel}"


# ----------------------------------------------------------------------------------------------- chapter 01
def test_corridor_q_is_the_chapters_table_and_tends_to_the_time_free_q() -> None:
    q4 = book.corridor_q(("right", "right", "right"), 0.9, 4)
    np.testing.assert_allclose(q4, [[1.539, 2.439], [1.539, 3.439], [2.439, 3.439]], atol=1e-12)
    assert book.corridor_q(("right",) * 3, 0.9, 0).tolist() == [[0.0, 0.0]] * 3
    np.testing.assert_allclose(book.corridor_q(("right",) * 3, 0.9, 400)[:, 1], [9.0, 10.0, 10.0])  # 1/(1-gamma)
    with pytest.raises(ValueError, match="policy=.* is not allowed"):
        book.corridor_q(("up", "right", "right"), 0.9, 1)


def test_chapter_01_checkers(capsys) -> None:
    def greedy(policy, gamma, k):  # the optimal Q instead of the policy's: differs where the policy goes left
        q = np.zeros((3, 2))
        for _ in range(k):
            q = np.array([[float(max(0, s - 1) == 2) + gamma * q[max(0, s - 1)].max(),
                           float(min(2, s + 1) == 2) + gamma * q[min(2, s + 1)].max()] for s in range(3)])
        return q

    assert book.check_corridor_q(lambda *a: book.corridor_q(*a)) is True
    assert book.check_corridor_q(greedy) is False
    assert book.check_return(lambda *a: book.discounted_return(*a)) is True
    assert book.check_return(lambda r, g: sum(g ** (i + 1) * x for i, x in enumerate(r))) is False  # off by one
    out = capsys.readouterr().out
    assert out.count("Not yet.") == 2 and "expected" not in out


# ----------------------------------------------------------------------------------------------- chapter 02
def test_policy_and_q_see_the_normalised_inputs_the_agent_acts_on() -> None:
    """The Q-map and chapter 04's demo values go through the agent's normaliser, as Agent.act and Agent.update do."""
    from ddpgfd_core.algo.agent import Agent, AgentSpec
    from ddpgfd_core.config import AgentConfig

    agent = Agent(AgentConfig(actor_hidden=(16,), critic_hidden=(16,)), AgentSpec(2, 4, 2, False), seed=0)
    rng = np.random.default_rng(0)
    agent.observe({"state": rng.normal(3.0, 0.2, (100, 4)).astype(np.float32)})  # far from mean 0, std 1
    states = rng.normal(3.0, 0.2, (5, 4)).astype(np.float32)
    pi, q = book.policy_and_q(agent, states)
    acted = np.stack([agent.act({"state": s}, explore=False) for s in states])
    np.testing.assert_allclose(pi, acted, atol=1e-6)
    raw = agent.actor({"state": __import__("torch").from_numpy(states)})[0].detach().numpy()
    assert not np.allclose(raw, acted, atol=1e-3)  # the raw states would have given other actions
    xs, qmap = book.q_value_map(agent, goal=(0.5, 0.5), n=5)
    assert xs.shape == (5,) and qmap.shape == (5, 5) and np.isfinite(qmap).all()


def test_the_suspect_critic_loss_is_right_only_for_a_batch_of_one(capsys) -> None:
    one = (np.array([[2.0]]), np.array([1.0]), np.array([0.0]), np.array([[3.0]]), 0.9)
    assert book.suspect_critic_loss(*one) == pytest.approx(book.one_critic_loss(*one)) == pytest.approx(1.7**2)
    rng = np.random.default_rng(0)
    three = (rng.random((3, 1)), np.array([0.0, 1.0, 1.0]), np.array([0.0, 0.0, 1.0]), rng.random((3, 1)), 0.98)
    assert book.suspect_critic_loss(*three) != pytest.approx(book.one_critic_loss(*three))
    assert book.check_critic_loss_fix(lambda *a: book.suspect_critic_loss(*a)) is False
    assert book.check_critic_loss_fix(lambda *a: book.one_critic_loss(*a)) is True
    assert "hidden case" in capsys.readouterr().out


# ----------------------------------------------------------------------------------------------- chapter 03
def _toy_replay(rewards: list[float], n_step: int, demo_fraction: float = 0.0):
    from ddpgfd_core.algo.replay import Episode, PrioritizedReplay

    t = len(rewards)
    episode = Episode(obs={"state": np.arange(t + 1, dtype=np.float32)[:, None]},
                      actions=np.zeros((t, 1), np.float32), rewards=np.array(rewards, np.float32))
    replay = PrioritizedReplay(4 * (t + 1), 0.9, np.random.default_rng(0), n_step=n_step, demo_reward="env",
                               demo_fraction=demo_fraction)
    replay.add_demos([episode])
    for _ in range(3):
        replay.add_episode(episode)
    return replay


def test_n_step_target_is_what_the_buffer_stores() -> None:
    rewards = [0, 0, 1, 0, 1, 1, 1]
    replay = _toy_replay(rewards, n_step=3)
    batch = replay.get(np.arange(len(rewards)))  # the demo episode's slots 0..T-1
    for t in range(len(rewards)):
        r, d = book.n_step_target(rewards, t, 3, 0.9)
        assert batch.reward_n[t].item() == pytest.approx(r, abs=1e-6)
        assert batch.discount_n[t].item() == pytest.approx(d, abs=1e-6)
    with pytest.raises(ValueError, match="t=7 is not a step"):
        book.n_step_target(rewards, 7, 3, 0.9)


def test_importance_weights_are_the_buffers() -> None:
    replay = _toy_replay([0, 1, 1, 0, 1], n_step=1)
    idx = np.flatnonzero(replay.data["valid"])
    replay.update_priorities(idx, np.linspace(0.1, 2.0, idx.size))
    batch = replay.sample(8, beta=0.4)
    probs = replay.tree[batch.indices] / replay.tree.total
    np.testing.assert_allclose(batch.weights.numpy(), book.importance_weights(probs, len(replay), 0.4), rtol=1e-5)


def test_sampling_shares_with_a_fixed_demo_fraction() -> None:
    from ddpgfd_core.algo.replay import Episode

    def episode(t: int) -> Episode:
        return Episode(obs={"state": np.zeros((t + 1, 2), np.float32)}, actions=np.zeros((t, 2), np.float32),
                       rewards=np.zeros(t, np.float32))

    demos, agent = [episode(4) for _ in range(2)], [episode(4) for _ in range(6)]
    big_agent = book.sampling_shares(demos, agent, alpha=0.8, eps_demo=0.1, td_sq_agent=10.0, batches=20, seed=0)
    fixed = book.sampling_shares(demos, agent, alpha=0.8, eps_demo=0.1, td_sq_agent=10.0, batches=20, seed=0,
                                 demo_fraction=0.25)
    assert big_agent["exact"] < 0.1  # one sum tree: large agent TD errors push the demos out
    assert fixed["exact"] == fixed["measured"] == 16 / 64
    with pytest.raises(ValueError, match="demo_fraction=2 is not allowed"):
        book.sampling_shares(demos, agent, alpha=0.8, eps_demo=0.1, demo_fraction=2)


def test_chapter_03_checkers(capsys) -> None:
    assert book.check_probabilities(lambda *a: book.sampling_probabilities(*a)) is True
    assert book.check_probabilities(lambda p, a: np.asarray(p) ** a / np.sum(p)) is False
    assert book.check_importance_weights(lambda *a: book.importance_weights(*a)) is True
    assert book.check_importance_weights(lambda P, n, b: (n * np.asarray(P)) ** (-b)) is False  # not normalised
    assert book.check_n_step_target(lambda *a: book.n_step_target(*a)) is True
    off_by_one = lambda r, t, n, g: (book.n_step_target(r, t, n, g)[0], book.n_step_target(r, t, n, g)[1] / g)  # noqa: E731
    assert book.check_n_step_target(off_by_one) is False  # Rainbow-DDPG's gamma^(k-1)
    assert "expected" not in capsys.readouterr().out


# ----------------------------------------------------------------------------------------------- chapter 04
def test_fidelity_runs_are_the_shipped_comparison_of_the_two_rules() -> None:
    import json

    import matplotlib.pyplot as plt

    assert book.preset_differences("ours", "rainbow_ddpg") == {"replay.demo_reward": ("all_ones", "env")}
    fid = book.fidelity_runs()  # the 5e4-buffer rerun, kept as shipped
    summary = json.load(open(os.path.join(book.BUFFER_5E4_DIR, "summary.json")))
    finished = [e for e in summary["entries"] if book.entry_finished(e)]
    by_key = {(r["task"], r["method"]): r for r in fid["runs"]}
    assert sorted(by_key) == sorted((e["task"], e["method"]) for e in finished)
    assert {("pick_and_place", "ours"), ("pick_and_place", "rainbow_ddpg")} <= set(by_key)
    for entry in finished:
        run = by_key[(entry["task"], entry["method"])]
        assert run["entry"]["final_test"] == entry["final_test"] and None not in entry["final_test"]
        assert sorted({int(r["seed"]) for r in run["rows"]}) == entry["seeds"]
        last = {int(r["seed"]): r["success_rate"] for r in run["rows"] if r["env_steps"] == max(entry["env_steps"])}
        assert [last[s] for s in entry["seeds"]] == entry["final_success"]  # curves.csv agrees with summary.json
    assert by_key[("pick_and_place", "ours")]["entry"]["final_test"] == [0.71, 0.82, 0.72]
    assert by_key[("pick_and_place", "rainbow_ddpg")]["entry"]["final_test"] == [0.59, 0.71, 0.87, 0.84, 0.67]
    # entries still in progress are set apart with a line saying how far they are, never in "runs"
    progress = [u["progress"] for u in fid["unfinished"]]
    assert len(progress) == len(summary["entries"]) - len(finished)
    assert all(re.match(r"[a-z_]+, [a-z_+0-9]+, (state|pixels), [45]-D: \d+ seeds?, \d+ finished; seed \d+ at ", p)
               for p in progress), progress
    assert all(not book.entry_finished(u["entry"]) for u in fid["unfinished"])
    fig = book.plot_full_runs(fid["runs"], keys=("success_rate", "q_mean"))
    assert fig.axes[0].get_ylim() == (-0.03, 1.03) and fig.axes[1].get_ylim()[1] > 1.5  # q_mean is not a rate
    plt.close(fig)


def test_fidelity_runs_keep_a_cell_in_progress_apart(tmp_path) -> None:
    import json

    header = "task,method,obs,action_dims,seed,env_steps,success_rate,q_filter_pass,actor_bc\n"
    (tmp_path / "curves.csv").write_text(header + "stack,ours,state,5,0,10,0.5,0.3,0.1\n"
                                         "stack,ours,state,5,1,10,0.0,0.2,0.1\n"
                                         "pick_and_place,ours,state,5,0,20,1.0,0.4,0.1\n")
    entry = {"task": "stack", "method": "ours", "obs": "state", "action_dims": 5, "seeds": [0, 1],
             "env_steps": [10, 10], "target_steps": [10, 20], "finished": [True, False], "final_test": [0.4, None],
             "final_success": [0.5, 0.0]}
    done = {**entry, "task": "pick_and_place", "seeds": [0], "env_steps": [20], "target_steps": [20],
            "finished": [True], "final_test": [0.9], "final_success": [1.0]}
    (tmp_path / "summary.json").write_text(json.dumps({"command": "c", "commit": "0" * 40, "machine": {},
                                                       "entries": [entry, done]}))
    fid = book.fidelity_runs(str(tmp_path))
    assert [(r["task"], len(r["rows"])) for r in fid["runs"]] == [("pick_and_place", 1)]
    (u,) = fid["unfinished"]
    assert len(u["rows"]) == 2 and u["progress"] == ("stack, ours, state, 5-D: 2 seeds, 1 finished; seed 0 at 10 of "
                                                     "10 env steps; seed 1 at 10 of 20 env steps")


def test_discounted_values_and_the_relabel_checker(capsys) -> None:
    np.testing.assert_allclose(book.discounted_values([0, 0, 1], 0.5), [0.25, 0.5, 1.0])
    np.testing.assert_allclose(book.discounted_values(np.ones(3), 0.5), book.demo_value_if_terminal("all_ones", 3, 0.5))
    from ddpgfd_core.algo.replay import relabel_demo_rewards

    assert book.check_relabel(lambda *a: relabel_demo_rewards(*a)) is True
    assert book.check_relabel(relabel_demo_rewards) is False  # the library's own function is not an answer
    assert "the library's own ddpgfd_core.algo.replay.relabel_demo_rewards" in capsys.readouterr().out
    sloppy = lambda r, ok, rule: np.ones_like(r) if rule == "all_ones" else relabel_demo_rewards(r, ok, rule)  # noqa: E731
    assert book.check_relabel(sloppy) is False  # relabels failed demos too
    assert "hidden case" in capsys.readouterr().out


def test_setup_says_what_full_does_and_sets_readable_figures(monkeypatch, capsys) -> None:
    import matplotlib.pyplot as plt

    monkeypatch.setenv("DDPGFD_SIZE", "full")
    with plt.rc_context():
        assert book.setup() == "full"
        assert plt.rcParams["figure.dpi"] >= 100 and plt.rcParams["savefig.dpi"] >= 100
        assert plt.rcParams["legend.fontsize"] >= 8 and plt.rcParams["axes.labelsize"] >= 9
    out = capsys.readouterr().out
    assert "run size: full" in out and "read it from data/" in out and "class size" in out
    assert book.by_size(1, 2, size="full") == 2 and book.by_size(1, 2, 3, size="full") == 3


def test_no_two_chapter_modules_export_different_objects_under_one_name():
    """``book`` re-exports every chapter module's names: a name two modules define differently would make one
    chapter call the other's function (chapter 10's plot_runs once shadowed the widgets' curve overlay)."""
    import importlib
    import pkgutil

    import ddpgfd_core.book as package

    seen: dict[str, tuple[str, object]] = {}
    clashes = []
    for info in pkgutil.iter_modules(package.__path__):
        module = importlib.import_module(f"ddpgfd_core.book.{info.name}")
        for name in getattr(module, "__all__", []):
            obj = getattr(module, name)
            if name in seen and seen[name][1] is not obj:
                clashes.append(f"{name}: {seen[name][0]} and {info.name}")
            seen.setdefault(name, (info.name, obj))
    assert not clashes, clashes
    # every module but the widget machinery (``book.widgets``, which imports ipywidgets) is re-exported, and the
    # library's statistics module beside them (the book has no statistics of its own)
    assert set(package.MODULES) == ({info.name for info in pkgutil.iter_modules(package.__path__)} - {"widgets"}
                                    | {"ddpgfd_core.analysis.statistics"})
    for name, (where, obj) in seen.items():
        if where != "widgets":
            assert getattr(package, name) is obj, f"book.{name} is not {where}.{name}"


def test_a_failing_chapter_reports_its_error_without_colour_codes(tmp_path) -> None:
    import nbformat

    from ddpgfd_core.book.runtime import execute_notebook

    nb = nbformat.v4.new_notebook(cells=[nbformat.v4.new_code_cell("raise ValueError('a clear sentence')")])
    path = tmp_path / "broken.ipynb"
    nbformat.write(nb, str(path))
    _, status, _ = execute_notebook(str(path), "quick", timeout=60)
    assert status == "error: ValueError: a clear sentence"
