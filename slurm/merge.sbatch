#!/bin/bash
# The merge step of a campaign, run by Slurm once every task of the shard
# array has succeeded (slurm/submit makes it depend on the array with
# afterok): RESULTS/shard-*/ into RESULTS/merged/ (suite.json with the risk
# ratios and the weighted estimates, index.html, runs.jsonl, junit.xml).
# `saa-sim merge` refuses shards of different suites and reports missing
# shards (`complete: false`).
#SBATCH --job-name=saa-campaign-merge
#SBATCH --cpus-per-task=1
#SBATCH --mem=2G
#SBATCH --time=01:00:00
set -u
: "${RESULTS:?RESULTS must name the campaign folder}"
saa_sim="${SAA_SIM:-saa-sim}"
"$saa_sim" merge "$RESULTS"/shard-* --out "$RESULTS/merged" --junit "$RESULTS/merged/junit.xml"
rc=$?
if [ "$rc" -eq 3 ]; then exit 0; fi
exit "$rc"
