"""Copy the measured tables from ``data/results/*.json`` into README.md and the teacher's guide, between markers.

    python -m benchmarks.readme_tables          # rewrite README.md and notebooks/TEACHING.md
    python -m benchmarks.readme_tables --check  # exit 1 if either differs from the JSON files

A block in the README looks like ``<!-- results:NAME -->`` ... ``<!-- /results:NAME -->`` and is filled from
``data/results/NAME.json`` (its ``markdown`` table, with the command, commit and machine that produced it), so no
number in the README is typed by hand. A sweep aggregated into its own folder, ``data/results/NAME/`` (a variant of
the main grid), fills the block from that folder's ``summary.json`` provenance and those of its ``table*.md`` that
hold at least one run.
"""

from __future__ import annotations

import argparse
import csv
import json
import os
import re
import sys

ROOT = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..")
FILES = [os.path.join(ROOT, "README.md"), os.path.join(ROOT, "notebooks", "TEACHING.md")]
"""The files whose ``<!-- results:NAME -->`` blocks are filled."""
TITLES = {
    "demonstrators": "Scripted demonstrator success",
    "env_speed": "Environment speed",
    "learning_pick_and_place_ours_state": "Learning: pick-and-place, ours, state observations, evaluated on 20 episodes every 10,000 steps",
    "learning_pick_and_place_ours_pixels": "Learning: pick-and-place, ours, pixel actor (64 x 64 RGB + robot state), evaluated on 20 episodes every 10,000 steps",
    "learning_pick_and_place_ours_state_d100": "Learning: pick-and-place, ours with 100 demonstrations, state observations",
    "learning_pick_and_place_ours_state_d100_her4": "Learning: pick-and-place, ours with 100 demonstrations and HER (k = 4) on the agent's transitions, state observations",
    "summary": "Tables 1 and 2 reproduced (data/results/summary.json, table1.md, table2.md)",
    "learning_pick_and_place_ours_state_bf16": "Learning: pick-and-place, ours under bf16 autocast, state observations",
    "policies": "Shipped policies in data/checkpoints/, each evaluated on fresh episodes",
    "update_speed": "Gradient updates per second, batch 256, one thread, beside stable-baselines3 TD3 (median of interleaved rounds)",
    "sb3_td3_her_pick_and_place": "External reference: stable-baselines3 TD3 + HER on our pick-and-place env",
    "demo_scenarios": "Demo scenarios against fresh ones: each run's last checkpoint from its own demos' states after k demo actions, and on its final test's new episodes",
    "grasp_precision": "How precisely the object and the goal must be located: the scripted demonstrator working from a position that is off by a few cm, beside the pixel runs' detection errors",
    "irregular_d100_her4": "Table 2 again with 100 demonstrations and HER (k = 4) on the agent's transitions (data/results/irregular_d100_her4/)",
    "fidelity_probe": "The fidelity fixes' mechanisms, measured before and after (synthetic buffer with the paper's priorities; the shipped demo files; the reset schedules over a 2e5-step run)",
    "demonstrators_elongated": "Scripted demonstrator on the elongated object set, 4-D (fixed yaw) against 5-D actions",
    "pixel_runs": "Pixel runs of ours on pick-and-place, one hour of this machine each: the actor's input and how its encoder learns (data/runs/pixels_*/)",
    "pixel_runs_seeds": "Pixel runs over seeds, ours, Rainbow-DDPG and AAC on the same inputs: the frozen encoder with the full state (data/runs/pixels_frozen_full_state*/, data/runs/pixels_aac_frozen*/)",
    "preset_diagnostics": "What the preset logged on the objects of Table 2, beside pick-and-place and the variants that learn them: means over seeds at the same env steps (20-episode evaluations; the rest are means over the steps since the last evaluation)",
    "irregular_hyp": "Irregular objects, 5-D, one ingredient of the 100-demo + HER variant at a time: ours + HER (k = 4) and ours + 100 demos, seed 0, 1e5 env steps (data/results/irregular_hyp/, archived in data/runs/irregular_hyp/)",
    "pixel_runs_robot": "Pixel runs of ours on pick-and-place with the image and the robot's own numbers only (actor_inputs=\"robot\"), frozen encoder, bf16 convolutions, seeds 0 and 1, one hour each (data/runs/pixels_frozen_robot_s*/)",
    "pixel_runs_stack": "Pixel stacking, ours and Rainbow-DDPG on the same inputs (frozen encoder, full state), seeds 0 and 1 each, a 1.1-hour wall-clock budget (data/runs/pixels_stack_frozen_full_state*/)",
    "policy_pixels_frozen_full_state_s2": "The shipped pixel policy of seed 2 (frozen encoder, full state) re-evaluated on 100 fresh episodes",
    "perceived_state_probe": "The shipped state policy told a detection head's positions in place of the true ones, on 50 new pick-and-place episodes, with the head's errors on those episodes' frames and on its last training batches",
    "detection_probe": "Detection pre-training of the pixel actor's head before RL: mean error on held-out demo frames, metres",
    "fidelity": "Table 1 rerun with the fidelity fixes and the whole-run replay buffer (data/results/fidelity/, aggregated from the archived runs in data/runs/fidelity/): state mode, the defaults",
    "fidelity_pixels": "A pixel run with the fidelity fixes and detection pre-training, seed 0, stopped at a 1.5-hour wall-clock budget (data/results/fidelity_pixels/, archived in data/runs/fidelity_pixels/): not a full-length run",
    "fidelity_5e4_buffer": "The earlier rerun with the fidelity fixes and a 5e4-slot replay buffer (data/results/fidelity_5e4_buffer/; its run folders were lost with their checkout, the aggregate is kept as shipped)",
    "chapter_times_quick": "Time per chapter at the quick size (what CI's nbval runs), each top to bottom in a fresh kernel",
    "chapter_times_class": "Time per chapter at the class size (the committed copies), each top to bottom in a fresh kernel",
    "compile_trial": "torch.compile against eager, the same updates in interleaved rounds, under the load of two training processes",
    "failure_modes": "Where the policies fail: each run's final test replayed, by goal kind and by whether the object was lifted",
    "grasp_yaw_elongated": "Yaw error at the grasp on the elongated set: each run's final-test episodes, its policy and the scripted demonstrator with the same action space",
    "grasp_yaw_irregular": "Yaw error at the grasp on the irregular set (pybullet's random_urdfs): each run's final-test episodes, its policy and the scripted demonstrator with the same action space",
}


def render(name: str, record: dict) -> str:
    machine = record.get("machine")
    seed = record.get("seed", record.get("seeds"))
    seeds = "" if seed is None else f"seed {seed}, "
    bf16 = "" if not machine or "native_bf16" not in machine else \
        f", bf16 in hardware: {'yes' if machine['native_bf16'] else 'no'}"
    where = f" on {machine['cpus']} CPUs ({machine['processor']}{bf16}, Python {machine['python']}, pybullet {machine['pybullet']})" if machine else ""
    earlier = "".join(f"; added to the rows of `{e['command']}` at commit `{e['commit'][:12]}`"
                      for e in record.get("updated_from", []))  # a record written with --update
    lines = [
        f"<!-- results:{name} -->",
        f"**{TITLES.get(name, name)}** (`{record['command']}`, {seeds}"
        f"commit `{record['commit'][:12]}{'-dirty' if record['commit'].endswith('-dirty') else ''}`{where}{earlier}):",
        "",
        record["markdown"],
        f"<!-- /results:{name} -->",
    ]
    return "\n".join(lines)


def _tables_with_runs(folder: str) -> str:
    """The Markdown tables of an aggregated sweep folder whose CSV twin (``tableN.csv``, written beside
    ``tableN.md`` by ``results.aggregate``) has a row with at least one seed."""
    kept = []
    names = r"table\d+\.md|table_\w+\.md|demo_count\.md|time_to_\d+\.md"
    for table in sorted(f for f in os.listdir(folder) if re.fullmatch(names, f)):
        with open(os.path.join(folder, table[:-3] + ".csv"), newline="") as f:
            if any(int(row.get("n_seeds", 1)) > 0 for row in csv.DictReader(f)):
                with open(os.path.join(folder, table)) as md:
                    kept.append(md.read().strip())
    return "\n\n".join(kept)


def load_record(name: str) -> dict | None:
    """``data/results/NAME.json``, or for a sweep folder ``data/results/NAME/`` its summary with only the tables
    that hold runs; None when neither exists."""
    path = os.path.join(ROOT, "data", "results", f"{name}.json")
    folder = os.path.join(ROOT, "data", "results", name)
    if os.path.isfile(path):
        with open(path) as f:
            return json.load(f)
    if os.path.isfile(os.path.join(folder, "summary.json")):
        with open(os.path.join(folder, "summary.json")) as f:
            return {**json.load(f), "markdown": _tables_with_runs(folder)}
    return None


def updated_readme(text: str) -> str:
    for name in re.findall(r"<!-- results:(\w+) -->", text):
        record = load_record(name)
        if record is None:
            continue
        block = render(name, record)
        pattern = re.compile(rf"<!-- results:{name} -->(.*?<!-- /results:{name} -->)?", re.S)
        text = pattern.sub(lambda _: block, text, count=1)
    return text


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--check", action="store_true")
    args = parser.parse_args()
    stale = []
    for path in FILES:
        with open(path) as f:
            text = f.read()
        new = updated_readme(text)
        if new != text:
            stale.append(path)
            if not args.check:
                with open(path, "w") as f:
                    f.write(new)
    return 1 if args.check and stale else 0


if __name__ == "__main__":
    sys.exit(main())
