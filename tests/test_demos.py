"""Scripted demonstrators and demo files."""

from __future__ import annotations

import json
import os
import subprocess
import sys

import numpy as np
import pytest

from ddpgfd_core.run.demos import (
    DemoFileError,
    collect_demos,
    episode_images,
    load_demos,
    save_demos,
)


@pytest.mark.parametrize(
    "task, action_dims, at_least",
    [("pick_and_place", 5, 10), ("pick_and_place", 4, 9), ("stack", 5, 9), ("irregular", 5, 9)],
)
def test_demonstrator_succeeds(task: str, action_dims: int, at_least: int) -> None:
    demos = collect_demos(task, action_dims, episodes=10, seed=2024)
    assert sum(e.success for e in demos.episodes) >= at_least
    for ep in demos.episodes:
        assert ep.actions.shape[1] == action_dims
        assert np.all(np.abs(ep.actions) <= 1.0)
        assert ep.success == bool(ep.rewards[-1])


@pytest.fixture(scope="module")
def small_set(tmp_path_factory: pytest.TempPathFactory) -> tuple[str, object]:
    demos = collect_demos("pick_and_place", 5, episodes=3, seed=1)
    path = str(tmp_path_factory.mktemp("demos") / "pp.npz")
    save_demos(demos, path, command="test")
    return path, demos


def test_round_trip(small_set: tuple[str, object]) -> None:
    path, demos = small_set
    loaded = load_demos(path)
    assert loaded.env_kwargs == {"task": "pick_and_place", "action_dims": 5}
    assert len(loaded) == len(demos)
    for a, b in zip(demos.episodes, loaded.episodes):
        assert a.seed == b.seed and a.success == b.success
        np.testing.assert_array_equal(a.actions, b.actions)
        np.testing.assert_array_equal(a.rewards, b.rewards)
        for k in a.obs:
            np.testing.assert_array_equal(a.obs[k], b.obs[k])
            assert b.obs[k].shape[0] == len(b) + 1
    manifest = json.load(open(path + ".manifest.json"))
    assert manifest["command"] == "test" and len(manifest["sha256"]) == 64 and manifest["schema_version"] == 1


def test_images_regenerate_by_replay(small_set: tuple[str, object]) -> None:
    path, _ = small_set
    demos = load_demos(path)
    images = episode_images(demos, 0, image_size=24)
    assert images.shape == (len(demos.episodes[0]) + 1, 24, 24, 3) and images.dtype == np.uint8
    np.testing.assert_array_equal(images, episode_images(demos, 0, image_size=24))


def test_corrupt_file_fails_with_one_sentence(small_set: tuple[str, object], tmp_path) -> None:
    path, _ = small_set
    raw = bytearray(open(path, "rb").read())
    raw[len(raw) // 2] ^= 0xFF
    bad = tmp_path / "bad.npz"
    bad.write_bytes(bytes(raw))
    with pytest.raises(DemoFileError, match="is not a readable demo file|fails its content checksum"):
        load_demos(str(bad))
    # the same bytes beside the original manifest: the manifest's sha256 catches it first
    (tmp_path / "bad.npz.manifest.json").write_text(open(path + ".manifest.json").read())
    with pytest.raises(DemoFileError, match="does not match the sha256 in its manifest"):
        load_demos(str(bad))
    with pytest.raises(DemoFileError, match="does not exist"):
        load_demos(str(tmp_path / "missing.npz"))
    (tmp_path / "text.npz").write_text("not a zip")
    with pytest.raises(DemoFileError, match="is not a readable demo file"):
        load_demos(str(tmp_path / "text.npz"))


def test_wrong_schema_version_is_refused(small_set: tuple[str, object], tmp_path) -> None:
    path, _ = small_set
    with np.load(path) as z:
        data = {k: z[k] for k in z.files}
    header = json.loads(str(data["header"]))
    header["schema_version"] = 99
    data["header"] = np.asarray(json.dumps(header))
    out = tmp_path / "v99.npz"
    np.savez_compressed(out, **data)
    with pytest.raises(DemoFileError, match="schema version 99"):
        load_demos(str(out))


def test_cli_writes_a_demo_file(tmp_path) -> None:
    out = tmp_path / "cli.npz"
    cmd = [sys.executable, "-m", "ddpgfd_core", "demos", "--task", "stack", "--action-dims", "4",
           "--episodes", "2", "--seed", "3", "--out", str(out), "--quiet"]
    res = subprocess.run(cmd, capture_output=True, text=True, check=True)
    summary = json.loads(res.stdout.strip().splitlines()[-1])
    assert summary["episodes"] == 2
    assert load_demos(str(out)).env_kwargs["action_dims"] == 4
    assert os.path.isfile(str(out) + ".manifest.json")
    bad = subprocess.run(cmd[:5] + ["juggle"] + cmd[6:], capture_output=True, text=True)
    assert bad.returncode == 2 and "invalid choice: 'juggle'" in bad.stderr.replace('"', "'")


def test_a_pixel_run_stores_the_replay_of_a_demo_that_drifts_from_its_stored_states(small_set, tmp_path) -> None:
    """On a CPU whose floating point takes a contact-rich demo elsewhere, the stored states and the regenerated
    images would describe two trajectories; the run takes that episode's replay whole (and says so), and keeps the
    stored episode where the replay matches it."""
    from ddpgfd_core.run.build import load_demo_episodes
    from ddpgfd_core.presets import make_config
    from ddpgfd_core.run.demos import replay_drift, replay_episode, replayed_with_images

    path, _ = small_set
    demos = load_demos(path)
    demos.episodes[1].obs["state"] = demos.episodes[1].obs["state"] + 0.05  # as if recorded on another CPU
    drifting = str(tmp_path / "drifting.npz")
    save_demos(demos, drifting, command="test")
    config = make_config("ours", task="pick_and_place", obs="pixels", image_size=16, demo_path=drifting,
                         demo_episodes=3, drop_failed_demos=False)
    with pytest.warns(UserWarning, match="1 of 3 demo episodes .* replay up to 5.00e-02 away from their stored states"):
        episodes = load_demo_episodes(config)
    replayed = replay_episode(demos, 1, 16)
    assert replay_drift(demos.episodes[1], replayed) == pytest.approx(0.05, abs=1e-4)
    np.testing.assert_array_equal(episodes[1].obs["state"], replayed.obs["state"])
    np.testing.assert_array_equal(episodes[1].obs["image"], replayed.obs["image"])
    np.testing.assert_array_equal(episodes[0].obs["state"], demos.episodes[0].obs["state"])  # exact: stored kept
    assert episodes[0].obs["image"].shape == (len(demos.episodes[0]) + 1, 16, 16, 3)
    with pytest.raises(DemoFileError, match="Replaying episode 1 drifts 5.00e-02 from the stored states"):
        episode_images(demos, 1, 16)
    taken, images, drift = replayed_with_images(demos, 1, 16)  # the one rule both the run and chapter 08 use
    assert taken is not demos.episodes[1] and drift == pytest.approx(0.05, abs=1e-4)
    np.testing.assert_array_equal(images, replayed.obs["image"])
    kept, _, exact = replayed_with_images(demos, 0, 16)
    assert kept is demos.episodes[0] and exact <= 1e-4


def _write_raw_demo_file(path, arrays, env_kwargs=None, compress=True):
    """A demo file with exactly these arrays and a matching content checksum (what a damaged writer could leave)."""
    import io
    import json as _json

    from ddpgfd_core.run.demos import SCHEMA_VERSION, content_sha256

    header = {"schema_version": SCHEMA_VERSION, "meta": {}}
    if env_kwargs is not None:
        header["env_kwargs"] = env_kwargs
    buf = io.BytesIO()
    (np.savez_compressed if compress else np.savez)(
        buf, header=np.asarray(_json.dumps(header)), content_sha256=np.asarray(content_sha256(arrays)), **arrays)
    path.write_bytes(buf.getvalue())


def test_a_malformed_demo_file_is_refused_in_one_sentence(tmp_path):
    from ddpgfd_core.run.demos import OBS_KEYS, DemoFileError, load_demos

    def good():
        t, n = 3, 2
        arrays = {"lengths": np.array([t, t]), "seeds": np.array([1, 2]), "success": np.array([True, False]),
                  "actions": np.zeros((n * t, 5), np.float32), "rewards": np.zeros(n * t, np.float32)}
        for k in OBS_KEYS:
            arrays[f"obs/{k}"] = np.zeros((n * (t + 1), 3), np.float32)
        return arrays

    kwargs = {"task": "pick_and_place", "action_dims": 5}
    _write_raw_demo_file(tmp_path / "ok.npz", good(), kwargs)
    assert len(load_demos(str(tmp_path / "ok.npz")).episodes) == 2
    cases = {
        "no env_kwargs": (good(), None, "has no env_kwargs in its header"),
        "no lengths": ({k: v for k, v in good().items() if k != "lengths"}, kwargs, "lacks the array\\(s\\) lengths"),
        "no rewards": ({k: v for k, v in good().items() if k != "rewards"}, kwargs, "lacks the array\\(s\\) rewards"),
        "lengths too long": ({**good(), "lengths": np.array([3, 4])}, kwargs,
                             "has 6 rows of actions where its episode lengths add up to 7"),
        "lengths not ints": ({**good(), "lengths": np.array([3.0, 3.0])}, kwargs, "not positive integers"),
        "wrong width": ({**good(), "actions": np.zeros((6, 4), np.float32)}, kwargs,
                        "has actions of shape \\(6, 4\\) for action_dims=5"),
        "nan": ({**good(), "rewards": np.array([0, 0, np.nan, 0, 0, 0], np.float32)}, kwargs,
                "holds a non-finite number in rewards"),
    }
    for name, (arrays, env_kwargs, message) in cases.items():
        path = tmp_path / f"{name.replace(' ', '_')}.npz"
        _write_raw_demo_file(path, arrays, env_kwargs)
        with pytest.raises(DemoFileError, match=f"Demo file .*{path.name}.* {message}"):
            load_demos(str(path))
    # a damaged deflate stream inside the zip: zlib's own error becomes the same kind of sentence
    data = bytearray((tmp_path / "ok.npz").read_bytes())
    data[len(data) // 2: len(data) // 2 + 64] = bytes(64)
    (tmp_path / "deflate.npz").write_bytes(bytes(data))
    with pytest.raises(DemoFileError, match="is not a readable demo file"):
        load_demos(str(tmp_path / "deflate.npz"))
