#!/usr/bin/env bash
# Reproduce every experiment of the README from its config. Outputs go to runs/ (git-ignored;
# each run replaces the results of an earlier one there: --overwrite).
#   experiments/reproduce.sh            # all (the Panda run takes long on a CPU)
#   experiments/reproduce.sh seed sweep # a subset: seed planar panda sweep ratio
set -euo pipefail
cd "$(dirname "$0")/.."
want="${*:-seed planar panda sweep ratio}"
has() { [[ " $want " == *" $1 "* ]]; }

# The lesson's 2-D example, CHOMP and STOMP; trajectories.png is the figure.
has seed && chomp-jax run configs/seed_point2d.yaml --out runs/seed_point2d --overwrite
# CHOMP vs STOMP on the planar arm (success, time, smoothness in summary.md; arm.png).
has planar && chomp-jax run configs/planar_arm.yaml --out runs/planar_arm --overwrite
# CHOMP vs STOMP on MotionBenchMaker Panda problems (10 per scene here; raise the limit
# with --set problems.limit=100, or run every scene with --set
# problems.path=data:motionbenchmaker/panda).
has panda && chomp-jax run configs/mbm_panda.yaml --out runs/mbm_panda --overwrite
# Sweeps with heatmaps: CHOMP step size x obstacle weight (8 x 8), STOMP temperature x noise.
has sweep && chomp-jax sweep configs/sweep_point2d.yaml --out runs/sweep_point2d --overwrite
has sweep && chomp-jax sweep configs/sweep_stomp_point2d.yaml --out runs/sweep_stomp_point2d --overwrite
# One 64-combination sweep vs 64 single runs.
has ratio && python experiments/sweep_vs_single.py --chunks 64,8,1 --fresh 8
exit 0
