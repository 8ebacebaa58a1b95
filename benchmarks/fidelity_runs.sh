#!/bin/bash
# The state-mode runs of the fidelity rerun (Tables 1 and 2, the ablations, the demo count), stage by stage, in the
# order the compute is spent, each stage one resumable sweep (repeat the same command after a crash or in the next
# session: finished runs are skipped, interrupted ones resume from their checkpoints), then one aggregation:
#
#   bash benchmarks/fidelity_runs.sh STAGE [STAGE ...]     stages: pick stack elongated irregular ablations demos candidates
#   bash benchmarks/fidelity_runs.sh archive               -> data/runs/fidelity/ (each finished run's small files)
#   bash benchmarks/fidelity_runs.sh aggregate             -> data/results/fidelity/ (tables, curves, ablations, ...)
#
# A run folder under OUT lives on this machine only (its checkpoint is 100 MB) and is lost with the checkout; archive
# copies every finished, final-tested run's config, provenance, metrics and final test into data/runs/fidelity/,
# which is committed, and aggregate reads that archive: a fresh clone regenerates every table from it. Since commit
# b24de96 the replay buffer keeps the whole run (capacity 0); the runs of the 5e4 buffer before it are aggregated in
# data/results/fidelity_5e4_buffer/ (their run folders were lost with their checkout).
#
# Run it from a checkout at a fixed commit, apart from the tree you edit (git worktree add ../run HEAD), so that an
# edit never changes a running process; the commit of each run is recorded in its provenance.json. Run it from
# inside that checkout (cd ../run): `python -m` puts the current directory ahead of PYTHONPATH, so a queue that
# stays in the edited tree imports the edited code whatever PYTHONPATH says. Environment:
# OUT (run folders, default runs/fidelity_v3), WORKERS (parallel runs, default 2, one torch thread each), SEEDS
# (override a stage's seeds, e.g. SEEDS=3).
set -euo pipefail
OUT=${OUT:-runs/fidelity_v3}
ARCHIVE=data/runs/fidelity
WORKERS=${WORKERS:-2}
PY=${PYTHON:-python}
export OMP_NUM_THREADS=1
COMMON=(--obs state --out "$OUT" --workers "$WORKERS" --set eval_every=10000 --set eval_episodes=20
        --set progress=false)

sweep() {  # $1 default seeds, then the sweep's own arguments
  local seeds=${SEEDS:-$1}
  shift
  $PY -m ddpgfd_core sweep --seeds "$seeds" "${COMMON[@]}" "$@" --results "$OUT/results_partial"
}

for stage in "$@"; do
  case $stage in
    pick)       # Table 1, pick-and-place: 3 seeds each (5 where the CI over seeds is wider than 15 points: SEEDS=3-4)
                sweep 0-2 --tasks pick_and_place --methods ours rainbow_ddpg --steps 200000 ;;
    stack)      # Table 1, stacking, at the pick-and-place budget
                sweep 0-2 --tasks stack --methods ours rainbow_ddpg --steps 200000 ;;
    elongated)  # Table 2, the controlled set: a fixed yaw measurably fails there (demonstrators_elongated.json)
                sweep 0-2 --tasks elongated --methods ours --action-dims 4 5 --steps 200000 ;;
    irregular)  # Table 2, pybullet's random_urdfs (the paper's object set)
                sweep 0-2 --tasks irregular --methods ours --action-dims 4 5 --steps 200000 ;;
    ablations)  # each of the paper's ingredients and each fidelity fix off in turn, 2 seeds (ours itself: pick);
                # ours+no_relabel is rainbow_ddpg's configuration: its row reads the pick stage's rainbow_ddpg runs
                # (ablations.SAME_CONFIG_AS), so it is not trained twice
                sweep 0-1 --tasks pick_and_place --steps 200000 --methods ours+no_bc \
                  ours+no_q_filter ours+no_per ours+no_nstep ours+no_demo_resets ours+no_pretrain \
                  ours+no_demo_share ours+beta_to_1 ours+old_resets ours+lost_truncated ours+small_buffer ;;
    demos)      # the demo-count sensitivity, 20 (the presets: the pick stage) against 50 and 100, 2 seeds
                sweep 0-1 --tasks pick_and_place --steps 200000 --methods ours+demos_50 ours+demos_100 \
                  rainbow_ddpg+demos_50 rainbow_ddpg+demos_100 ;;
    candidates) # against the policy's swing between evaluations: each added to ours in turn, 2 seeds
                sweep 0-1 --tasks pick_and_place --steps 200000 --methods ours+avg_policy ours+batch_256 \
                  ours+target_smoothing ours+her4 ours+demos_100+her4 ;;
    archive)    $PY -m ddpgfd_core archive --out "$OUT" --to "$ARCHIVE" ;;
    aggregate)  $PY -m ddpgfd_core sweep --aggregate-only --out "$ARCHIVE" --results data/results/fidelity ;;
    *)          echo "error: unknown stage '$stage'; use pick, stack, elongated, irregular, ablations, demos, candidates, archive or aggregate." >&2
                exit 2 ;;
  esac
done
