#!/bin/bash
# One share of a large `bench regress` sweep as a Slurm array task: task i runs part i+1 of
# PARTS (`--partition K/PARTS`) and writes parts/regress.part-K-of-PARTS.json. Submit it and
# the merge with deploy/slurm/submit.sh (it sets --array to 0-(PARTS-1); by hand: sbatch, then
# the merge with --dependency=afterok:JOBID). Keep PARTS equal to the size of the --array range,
# and SCENARIOS and SEEDS equal to the merge's (it refuses parts of another run).
# Needs `bench` on the PATH (cargo install --path . in the repository) and runs from the
# repository's root (scenarios/ and reports/ there).
# tests/deploy.rs checks this file: its #SBATCH lines and its bench command line;
# deploy/slurm/local-cluster.sh runs it on a single-node Slurm (tests/slurm.rs).
#SBATCH --job-name=qcbench-regress
#SBATCH --array=0-7
#SBATCH --cpus-per-task=2
#SBATCH --time=01:00:00
#SBATCH --output=parts/slurm-%A_%a.out
set -euo pipefail
PARTS="${PARTS:-8}"
SEEDS="${SEEDS:-100}"
SCENARIOS="${SCENARIOS:-scenarios/}"
K=$((SLURM_ARRAY_TASK_ID + 1))
mkdir -p parts
bench regress "$SCENARIOS" --seeds "$SEEDS" --partition "$K/$PARTS" --reports parts
