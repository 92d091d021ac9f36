#!/bin/bash
#
# Joins the part files written by the sweep.sbatch job array into one table.
# The result is identical, byte for byte, to a one-machine `hydro sweep`
# with the same settings.
#
# Submit it together with the array, from the same directory (see the
# comments in sweep.sbatch for the settings and for `mkdir -p logs`):
#
#     jid=$(sbatch --parsable examples/slurm/sweep.sbatch)
#     sbatch --dependency=afterok:$jid examples/slurm/merge.sbatch
#
# --parsable makes sbatch print only the job id, which the shell keeps in $jid.
# --dependency=afterok:$jid tells Slurm to start the merge only after EVERY
# task of that array ended successfully. If a task fails, the merge never
# starts (squeue shows it pending with reason DependencyNeverSatisfied, or
# Slurm removes it, depending on the cluster): cancel it with scancel, fix,
# resubmit the array (finished rows are kept), then submit the merge again.
#
# You can also run the merge by hand once all parts are there:
#     hydro merge parts/part-*.csv --out sweep.csv
#
# Environment (same meaning as in sweep.sbatch):
#   HYDRO  the hydro executable       (default: hydro)
#   PARTS  directory with the parts   (default: parts)
#   OUT    the merged table           (default: sweep.csv)
#
#SBATCH --job-name=hydro-merge
#SBATCH --cpus-per-task=1
#SBATCH --ntasks=1
#SBATCH --output=logs/merge-%j.out

set -euo pipefail

HYDRO=${HYDRO:-hydro}
PARTS=${PARTS:-parts}
OUT=${OUT:-sweep.csv}

shopt -s nullglob
parts=("$PARTS"/part-*.csv)
if ((${#parts[@]} == 0)); then
    echo "hydro-merge: no part files $PARTS/part-*.csv (run from the directory sweep.sbatch was submitted from)" >&2
    exit 1
fi
echo "hydro-merge: merging ${#parts[@]} parts from $PARTS/ into $OUT on $(hostname), $(date -Is)"

"$HYDRO" merge "${parts[@]}" --out "$OUT"

# (scripts/slurm-test.sh takes this last line as the sign that the merge succeeded)
echo "hydro-merge: wrote $OUT, $(date -Is)"
