"""Command-line parsing that needs no simulator."""

import pytest

from ddpgfd_core.cli import build_parser, parse_overrides


def test_overrides_are_read_as_json_or_strings() -> None:
    assert parse_overrides(["batch_size=128", "demo_reward=sparse_last", "bf16=true", "lr_actor=1e-4"]) == {
        "batch_size": 128, "demo_reward": "sparse_last", "bf16": True, "lr_actor": 1e-4}
    with pytest.raises(ValueError, match="--set takes key=value, got 'batch_size'"):
        parse_overrides(["batch_size"])


def test_train_parser_collects_repeated_sets() -> None:
    args = build_parser().parse_args(["train", "--task", "point_reach", "--steps", "10", "--seed", "0", "--out", "x",
                                      "--set", "batch_size=8", "--set", "obs_hidden=16"])
    assert args.set == ["batch_size=8", "obs_hidden=16"] and args.method == "ours"


def test_bad_override_name_is_one_sentence(tmp_path) -> None:
    from ddpgfd_core.cli import main

    code = main(["train", "--task", "point_reach", "--steps", "10", "--seed", "0", "--out", str(tmp_path / "r"),
                 "--set", "no_such_field=1"])
    assert code == 2
