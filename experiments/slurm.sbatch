#!/bin/bash
# A Slurm job array over the lines of a `sandpile plan` file: array element I runs the plan's
# I-th command line (0-based, comment lines skipped), i.e. shard I. Usage (see README.md, Shards):
#
#   sandpile plan fig10 --profile paper > fig10.plan       # prints the estimated cost too
#   n=$(grep -cv '^#' fig10.plan)
#   jid=$(sbatch --parsable --array=0-$((n - 1)) experiments/slurm.sbatch fig10.plan)
#   sbatch --dependency=afterok:$jid --wrap "$(grep -m1 '^# when every shard' fig10.plan | cut -d: -f2-)"
#
# The plan's lines hold absolute paths: plan on a node that sees the same file system as the
# compute nodes. Set the time limit from the plan's per-shard estimates (each line's comment),
# with a margin: `sbatch --time=HH:MM:SS ...` overrides the default below. Export
# SANDPILE_STATE_DIR to a shared directory so that every shard reuses the prepared initial piles.
#
# At the time limit Slurm sends SIGTERM, then SIGKILL after its grace time (KillWait, often 30 s).
# On SIGTERM (or SIGINT) `sandpile run` checkpoints every running task at its next unit of
# simulated time, starts no other, and exits 143 (130 for SIGINT) within seconds; resubmitting the
# same array element resumes it with the bits of an uninterrupted run. `--signal=B:TERM@120` below
# sends the SIGTERM two minutes early, so even a slow file system has time to take the checkpoint
# (`exec` makes sandpile the batch step's process, so it receives the signal itself). A second
# signal exits at once.
#SBATCH --signal=B:TERM@120
#SBATCH --job-name=sandpile-shard
#SBATCH --cpus-per-task=1
#SBATCH --time=24:00:00
#SBATCH --output=sandpile-shard-%A_%a.out
set -euo pipefail
plan=${1:?usage: sbatch --array=0-N experiments/slurm.sbatch PLAN_FILE}
index=${SLURM_ARRAY_TASK_ID:?not in a job array: submit with sbatch --array=0-N}
line=$(grep -v '^#' "$plan" | sed -n "$((index + 1))p")
if [ -z "$line" ]; then
    echo "slurm.sbatch: $plan has no command line $index (0-based); its lines: $(grep -cv '^#' "$plan")" >&2
    exit 2
fi
echo "shard line $index: $line"
exec bash -c "$line"
