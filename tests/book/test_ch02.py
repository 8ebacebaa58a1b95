"""Chapter 02's training-loop exercise: a reader's loop is held to its budget, must update the agent, and (at the
class size) must train PointReach; the library's own loop is refused."""

from __future__ import annotations

from ddpgfd_core import book


def reader_loop(env, agent, replay, recorder, steps, seed, store=True):
    obs, info = env.reset(seed=seed)
    recorder.start(obs, info)
    for t in range(steps):
        action = agent.act(obs, explore=True)
        obs, reward, terminated, truncated, info = env.step(action)
        recorder.step(action, obs, reward, info)
        if terminated or truncated:
            episode = recorder.finish(terminated=terminated, success=bool(info.get("is_success", False)))
            if store:
                replay.add_episode(episode)
                agent.observe(episode.obs)
            obs, info = env.reset()
            recorder.start(obs, info)
        if len(replay) >= 500 and t % 2 == 0:
            agent.learn_step(replay, batch_size=64, beta=1.0)


def test_a_loop_that_trains_passes_and_one_that_never_learns_does_not(capsys):
    assert book.check_training_loop(reader_loop, steps=700) is True
    assert "Correct." in capsys.readouterr().out
    forgetful = lambda *args: reader_loop(*args, store=False)  # noqa: E731 - stores nothing, so never updates
    assert book.check_training_loop(forgetful, steps=700) is False
    assert "updated 0 times" in capsys.readouterr().out
    assert book.check_training_loop(lambda *args: None, steps=700) is False
    assert "took 0 env steps" in capsys.readouterr().out
    assert book.check_training_loop(book.train_ddpg, steps=700) is False
    assert "the library's own" in capsys.readouterr().out
    assert book.check_training_loop(None) is None
