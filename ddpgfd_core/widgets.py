"""Thin ``interact_manual`` wrappers used by the notebooks.

Every widget here runs nothing until its button is pressed (``ipywidgets.interactive`` with ``manual=True``), so
opening or executing a chapter never starts a training run by accident, and nbval executes the cell in
milliseconds. The function behind each button is an ordinary function of :mod:`ddpgfd_core.book`; the cell after
each widget calls that same function with small arguments and checks the result, so the logic is tested headless.

A value the library rejects (a negative learning rate, an unknown rule) is reported in the widget's output area
as one sentence starting with ``Not run:``, never as a traceback. Training widgets draw their curves live, after
every evaluation, in an ``Output`` widget (``clear_output(wait=True)`` + ``display``).
"""

from __future__ import annotations

from typing import Any, Callable, Sequence

import ipywidgets as W
from IPython.display import clear_output, display

from ddpgfd_core import book

STYLE = {"description_width": "initial"}


def manual(fn: Callable[..., Any], description: str = "Run", **controls: Any) -> W.interactive:
    """``interact_manual(fn, **controls)`` as a widget to display; bad values give one line, not a traceback.

    ``fn``'s return value is kept in ``widget.last`` (it is not displayed: ``fn`` shows what it wants itself).
    """

    def guarded(**kwargs: Any) -> None:
        try:
            widget.last = fn(**kwargs)
        except ValueError as exc:  # ddpgfd_core's bad-input errors are one sentence each
            print(f"Not run: {exc}")
        except TypeError as exc:  # a value of the wrong kind that no check named
            print(f"Not run: a value has the wrong type ({exc}).")

    guarded.__name__ = getattr(fn, "__name__", "run")
    guarded.__doc__ = fn.__doc__
    widget = W.interactive(guarded, {"manual": True, "manual_name": description}, **controls)
    widget.last = None
    return widget


class LiveCurve:
    """A figure redrawn in its own ``Output`` widget each time it is called with a :class:`book.RunResult`."""

    def __init__(self, keys: Sequence[str] = ("success_rate",), title: str = "") -> None:
        self.keys, self.title = tuple(keys), title
        self.out = W.Output()

    def show(self) -> LiveCurve:
        display(self.out)
        return self

    def __call__(self, result: book.RunResult) -> None:
        import matplotlib.pyplot as plt

        step = result.metrics[-1].get("env_steps", 0) if result.metrics else 0
        fig = book.plot_run(result, self.keys, title=f"{self.title} (live: {step} env steps, {result.seconds:.0f} s)")
        with self.out:
            clear_output(wait=True)
            display(fig)
        plt.close(fig)


def _float(value: float, description: str) -> W.FloatText:
    return W.FloatText(value=value, description=description, style=STYLE)


def _int(value: int, description: str) -> W.IntText:
    return W.IntText(value=value, description=description, style=STYLE)


# ------------------------------------------------------------------------------------------------------ chapter 02
def ddpg_widget() -> W.interactive:
    """Chapter 02: train plain DDPG on PointReach with your learning rates, tau and exploration noise."""

    def run(lr_actor: float, lr_critic: float, tau: float, noise_sigma: float, steps: int, seed: int) -> book.RunResult:
        config = book.ddpg_config(lr_actor, lr_critic, tau, noise_sigma, steps, seed)  # checks every value first
        live = LiveCurve(("success_rate", "q_mean", "critic_loss"), "DDPG on PointReach").show()
        result = book.run_config(config, live=live)
        live(result)
        book.plot_q_map(result.trainer.agent, goal=(0.5, 0.5))
        print(f"final success rate {result.metrics[-1]['success_rate']:.2f} after {result.seconds:.0f} s")
        return result

    return manual(
        run, "Train",
        lr_actor=_float(1e-3, "actor learning rate"), lr_critic=_float(1e-3, "critic learning rate"),
        tau=_float(0.01, "tau (target update rate)"), noise_sigma=_float(0.2, "exploration noise sigma"),
        steps=_int(book.by_size(1500, 8000), "env steps"), seed=_int(0, "seed"),
    )


# ------------------------------------------------------------------------------------------------------ chapter 03
def sampling_widget(demo_episodes: Sequence[Any], agent_episodes: Sequence[Any]) -> W.interactive:
    """Chapter 03: how often demo transitions are sampled, for your alpha, eps_D and TD-error sizes."""

    def run(alpha: float, eps_demo: float, td_sq_demo: float, td_sq_agent: float, seed: int) -> dict[str, float]:
        import matplotlib.pyplot as plt

        shares = book.sampling_shares(demo_episodes, agent_episodes, alpha, eps_demo, td_sq_demo, td_sq_agent,
                                      seed=seed)
        fig, ax = plt.subplots(figsize=(5.5, 2.2))
        names = ["uniform sampling", "exact P(demo)", "measured (200 batches)"]
        ax.barh(names, [shares["uniform"], shares["exact"], shares["measured"]], color=["0.6", "tab:orange", "tab:blue"])
        ax.set(xlim=(0, 1), xlabel="share of sampled transitions that are demo transitions",
               title=f"alpha={alpha:g}, eps_D={eps_demo:g}, mean delta^2 demo {td_sq_demo:g} / agent {td_sq_agent:g}")
        ax.title.set_fontsize(9)
        fig.tight_layout()
        return shares

    return manual(
        run, "Sample",
        alpha=W.FloatSlider(value=0.8, min=0.0, max=1.0, step=0.05, description="alpha", style=STYLE),
        eps_demo=_float(0.1, "eps_D (demo bonus)"), td_sq_demo=_float(0.01, "mean delta^2, demos"),
        td_sq_agent=_float(0.01, "mean delta^2, agent"), seed=_int(0, "seed"),
    )


# ------------------------------------------------------------------------------------------------------ chapter 04
def demo_reward_widget() -> W.interactive:
    """Chapter 04: train the paper's agent on PointReach with a demo-reward rule, BC weight and Q-filter of your
    choice; watch success, the critic's value of demo actions and the Q-filter pass rate."""

    def run(demo_reward: str, lambda_bc: float, q_filter: bool, steps: int, seed: int) -> book.RunResult:
        keys = ("success_rate", "q_demo", "q_filter_pass")
        config = book.demo_reward_config(demo_reward, steps, seed, lambda_bc, q_filter)  # checks every value first
        live = LiveCurve(keys, f"demo reward {demo_reward}").show()
        result = book.run_config(config, live=live)
        live(result)
        print(f"final success rate {result.metrics[-1]['success_rate']:.2f} after {result.seconds:.0f} s")
        return result

    return manual(
        run, "Train",
        demo_reward=W.Dropdown(options=["all_ones", "sparse_last", "env"], value="all_ones", description="demo reward",
                               style=STYLE),
        lambda_bc=_float(5.0, "BC weight lambda_bc"), q_filter=W.Checkbox(value=True, description="Q-filter"),
        steps=_int(book.by_size(600, 3000), "env steps"), seed=_int(0, "seed"),
    )


__all__ = ["LiveCurve", "ddpg_widget", "demo_reward_widget", "manual", "sampling_widget"]
