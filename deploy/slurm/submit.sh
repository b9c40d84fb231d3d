#!/bin/bash
# Submits the sweep's array job and its merge, which starts when every array task succeeded.
# Usage (from the repository's root): SEEDS=1000 deploy/slurm/submit.sh
set -euo pipefail
mkdir -p parts
jid=$(sbatch --parsable --export=ALL deploy/slurm/regress-part.sbatch)
sbatch --dependency=afterok:"$jid" --export=ALL deploy/slurm/regress-merge.sbatch
