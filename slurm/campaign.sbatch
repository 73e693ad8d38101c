#!/bin/bash
# One shard of a Monte Carlo campaign as a task of a Slurm job array: task k
# runs shard k+1 of SHARDS of the suite (`saa-sim suite --shard`) into
# RESULTS/shard-<k>/. Shards are deterministic slices: the array and then
# merge.sbatch give exactly the numbers of one unsharded run.
# Submit both with slurm/submit (it sets the array size and the dependency).
#
# Environment (sbatch --export): SUITE (suite file), RESULTS (campaign
# folder, on storage every node sees), SHARDS (= the array size), SAA_SIM
# (the saa-sim binary; default: on PATH), JOBS (runs at once per task;
# default: the CPUs Slurm gave the task).
#SBATCH --job-name=saa-campaign
#SBATCH --cpus-per-task=2
#SBATCH --mem=6G
#SBATCH --time=12:00:00
set -u
: "${SUITE:?SUITE must name the suite file}" "${RESULTS:?RESULTS must name the campaign folder}" "${SHARDS:?SHARDS must equal the array size}"
saa_sim="${SAA_SIM:-saa-sim}"
k="${SLURM_ARRAY_TASK_ID:?run as a task of a job array (sbatch --array=0-N)}"
jobs="${JOBS:-${SLURM_CPUS_PER_TASK:-1}}"
"$saa_sim" suite "$SUITE" --shard "$((k + 1))/$SHARDS" --jobs "$jobs" --out "$RESULTS/shard-$k"
rc=$?
# Exit 3 means runs failed their pass criteria: in a campaign that is data
# (unequipped encounters are meant to collide), not a failed shard; 1 (bad
# input) and 130 (stopped) still fail the task, and then the merge.
if [ "$rc" -eq 3 ]; then exit 0; fi
exit "$rc"
