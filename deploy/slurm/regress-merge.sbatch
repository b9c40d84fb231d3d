#!/bin/bash
# The merge of a partitioned `bench regress` sweep (after every task of regress-part.sbatch):
# writes reports/regress.md, reports/regress.json and the JUnit results reports/regress.junit.xml
# exactly as the unpartitioned run does, and fails (exit 1) if any check fails, or (exit 2) if a
# part is missing, duplicated or of another run.
# tests/deploy.rs checks this file: its #SBATCH lines and its bench command line.
#SBATCH --job-name=qcbench-regress-merge
#SBATCH --cpus-per-task=1
#SBATCH --time=00:10:00
#SBATCH --output=parts/slurm-merge-%j.out
set -euo pipefail
SEEDS="${SEEDS:-100}"
SCENARIOS="${SCENARIOS:-scenarios/}"
bench regress "$SCENARIOS" --seeds "$SEEDS" --merge parts/regress.part-*.json --junit reports/regress.junit.xml
