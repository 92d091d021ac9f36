#!/bin/bash
#
# Monte Carlo sweep of the paper's lifting system (model Fig16), split over a
# Slurm job array: every array task simulates one share ("shard") of the
# samples and writes it to its own part file; merge.sbatch then joins the
# parts into one table, identical byte for byte to what a one-machine
# `hydro sweep` (the same command without --shard) would write.
#
# ---- Slurm in five lines -------------------------------------------------
# * `sbatch FILE` queues FILE as a batch job and prints its job id; the
#   job later runs on some compute node, in the directory you submitted from.
# * The `#SBATCH ...` lines below are sbatch options written into the file;
#   an option given on the sbatch command line overrides the one here.
# * `--array=0-3` makes 4 copies ("array tasks") of this job, numbered 0..3;
#   each sees its number in $SLURM_ARRAY_TASK_ID and the array size in
#   $SLURM_ARRAY_TASK_COUNT. `hydro sweep --shard auto` reads those itself.
# * `squeue -u $USER` lists your waiting/running jobs; `scancel JOBID` stops one.
# * Output of task N of job J goes to logs/sweep-J_N.out (see --output below).
#
# ---- How to submit ---------------------------------------------------------
# From the repository root (or any directory holding models/ and logs/):
#
#     mkdir -p logs          # Slurm does NOT create the log directory: without
#                            # it every task fails at once (squeue/scontrol say
#                            # JobLaunchFailure) and leaves no output at all
#     jid=$(sbatch --parsable examples/slurm/sweep.sbatch)
#     sbatch --dependency=afterok:$jid examples/slurm/merge.sbatch
#
# The second line queues the merge now; Slurm starts it only after all array
# tasks finished successfully (see merge.sbatch). Result: sweep.csv.
#
# Settings come from your environment (sbatch passes it on to the job), e.g.
#
#     SAMPLES=5000 SEED=11 HYDRO=$PWD/target/release/hydro sbatch --parsable examples/slurm/sweep.sbatch
#
#   HYDRO             the hydro executable                 (default: hydro, from PATH)
#   HYDRO_MODEL_FILE  model file, relative to the submit dir (default: models/lifting_system.hyd)
#   T_END             simulated time per sample, seconds   (default: 5)
#   SAMPLES           number of Monte Carlo samples        (default: 1000)
#   SEED              random seed; same seed => same table (default: 7)
#   PARTS             directory for the part files         (default: parts)
# Give merge.sbatch the same PARTS (and OUT for the result file name).
#
# ---- Changing the number of tasks --------------------------------------------
# Edit the --array line below, or override it when submitting:
#
#     sbatch --parsable --array=0-15 examples/slurm/sweep.sbatch     # 16 shards
#     sbatch --parsable --array=0-15%4 examples/slurm/sweep.sbatch   # 16 shards, at most 4 at once
#
# The merged table does not depend on the number of shards. But the part
# files do: when you change the array size (or SAMPLES, SEED, T_END, the
# model, the --sample or --metric lines) start with an empty PARTS directory
# (rm -r parts, or PARTS=parts-16): a task refuses to touch a part of
# another sweep or of another split, and says so in its log.
#
# ---- When a task was killed (time limit, node failure, scancel) --------------
# Just submit again exactly as before (same array, same settings, same PARTS).
# A part file keeps the rows that were already finished: a rerun task skips
# them and only simulates what is missing, and tasks whose part is complete
# finish at once. Then submit merge.sbatch again (the first merge was never
# started, because of its afterok dependency).
# While Slurm still remembers the job (by default 5 minutes after it ended;
# `scontrol show job JOBID` tells), you can also requeue just the one task:
# `scontrol requeue JOBID_N` (Slurm holds it back for about two minutes
# before it starts again), then submit merge.sbatch again.
# Do NOT submit a single task as `sbatch --array=2 ...`: the shard count is
# taken from the array size ($SLURM_ARRAY_TASK_COUNT would be 1), so that task
# would believe it is the only shard.
#
# ---- Resources ---------------------------------------------------------------
# Each task runs its samples in parallel on the cores it is given:
# --cpus-per-task=1 below means one core per task (several tasks then share a
# node); with --cpus-per-task=8 each task runs 8 samples at a time. hydro
# would otherwise use every core it can see, which on a cluster that does not
# confine jobs to their cores would overload the node, so the script sets
# RAYON_NUM_THREADS (hydro's thread count) to the number of cores Slurm gave
# (SLURM_CPUS_PER_TASK).
# Most real clusters also want a time limit (and maybe a partition or
# account): remove one '#' to enable these lines.
##SBATCH --time=02:00:00
##SBATCH --partition=batch
#
#SBATCH --job-name=hydro-sweep
#SBATCH --array=0-3
#SBATCH --cpus-per-task=1
#SBATCH --ntasks=1
#SBATCH --output=logs/sweep-%A_%a.out
#   (%A = job id of the whole array, %a = task number; relative to the submit dir)

set -euo pipefail

HYDRO=${HYDRO:-hydro}
HYDRO_MODEL_FILE=${HYDRO_MODEL_FILE:-models/lifting_system.hyd}
T_END=${T_END:-5}
SAMPLES=${SAMPLES:-1000}
SEED=${SEED:-7}
PARTS=${PARTS:-parts}
# as many threads as cores given by --cpus-per-task (see "Resources" above)
export RAYON_NUM_THREADS=${SLURM_CPUS_PER_TASK:-${RAYON_NUM_THREADS:-1}}

: "${SLURM_ARRAY_TASK_ID:?run this with sbatch (it is a job array script), see the comments at the top}"

echo "hydro-sweep: task $SLURM_ARRAY_TASK_ID of ${SLURM_ARRAY_TASK_COUNT:-?} (job ${SLURM_ARRAY_JOB_ID:-?}) on $(hostname), started $(date -Is)"
echo "hydro-sweep: model $HYDRO_MODEL_FILE, t_end=$T_END, samples=$SAMPLES, seed=$SEED, parts in $PARTS/, $RAYON_NUM_THREADS thread(s)"

mkdir -p "$PARTS"

# The two uncertain loads F_A and F_B (N) are drawn uniformly; for every
# sample hydro records the metrics: the largest position difference between
# the cylinders (the synchronisation error) and the final position of A.
# --shard auto: simulate only this task's share of the samples.
"$HYDRO" sweep "$HYDRO_MODEL_FILE" --model Fig16 --t-end "$T_END" \
    --sample 'F_A=uniform(40e3,80e3)' \
    --sample 'F_B=uniform(40e3,80e3)' \
    --samples "$SAMPLES" --seed "$SEED" \
    --metric 'max(abs(cylA.x - cylB.x))' \
    --metric 'final(cylA.x)' \
    --shard auto --out "$PARTS/part-$SLURM_ARRAY_TASK_ID.csv"

# (scripts/slurm-test.sh takes this last line as the sign that the task succeeded)
echo "hydro-sweep: task $SLURM_ARRAY_TASK_ID wrote $PARTS/part-$SLURM_ARRAY_TASK_ID.csv, finished $(date -Is)"
