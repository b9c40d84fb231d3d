#!/bin/bash
# Submits the sweep's array job (PARTS tasks) and its merge, which starts when every array task
# succeeded. Prints the two job ids (array, merge), one a line.
# Usage (from the repository's root): SEEDS=1000 deploy/slurm/submit.sh
# Optional: PARTS (default 8), SCENARIOS (a folder or file, default scenarios/).
set -euo pipefail
export PARTS="${PARTS:-8}"
mkdir -p parts
jid=$(sbatch --parsable --array=0-$((PARTS - 1)) --export=ALL deploy/slurm/regress-part.sbatch)
echo "$jid"
sbatch --parsable --dependency=afterok:"$jid" --export=ALL deploy/slurm/regress-merge.sbatch
