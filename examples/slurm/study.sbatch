#!/usr/bin/env bash
# The spheropod study on a Slurm cluster: a job array of N shards, each into its own store,
# then one dependent job that merges them into results/spheropod.sqlite.
#
#   bash examples/slurm/study.sbatch     # from the repository root, on the login node:
#                                        # builds, submits the array, then the merge after it
#
# (Submitted directly with `sbatch examples/slurm/study.sbatch`, it runs only the array;
# merge afterwards with `target/release/spheropod merge OUT results/spheropod-shard-*-of-N.sqlite`.)
#
# Every shard runs a deterministic 1/N of the trials (trial i of the canonical order goes to
# shard i mod N + 1), so the merged store equals one unsharded run bit for bit. A shard that
# dies (time limit, preemption) is finished by resubmitting its array index
# (`sbatch --array=K examples/slurm/study.sbatch`): its finished trials are skipped.
# Extra study flags (e.g. "--optimizer sgd" or "--config study.toml") go in STUDY_FLAGS and
# must be the same for every shard; the merge refuses shards of different configurations.
#
# Cost (docs/PERFORMANCE.md): the default study (900 trials x 300 iterations at T = 2000) is about
# 7 core-minutes (~1.5 ms per iteration), so 16 shards x 4 cores need well under a minute each;
# the time limit below is generous. Memory is small (~15 MB per process).
#
#SBATCH --job-name=spheropod-study
#SBATCH --array=1-16
#SBATCH --cpus-per-task=4
#SBATCH --mem-per-cpu=500M
#SBATCH --time=00:30:00
#SBATCH --output=results/slurm-%A_%a.out

set -euo pipefail

N_SHARDS=${N_SHARDS:-16}          # the number of shards = the --array range 1-N
STUDY_FLAGS=${STUDY_FLAGS:-}      # e.g. "--optimizer sgd"
OUT=${OUT:-results/spheropod.sqlite}
BIN=${BIN:-target/release/spheropod}

if [[ -z "${SLURM_ARRAY_TASK_ID:-}" ]]; then
  # On the login node: build once, submit the array of N shards, then the merge after it.
  mkdir -p results
  cargo build --release
  array=$(sbatch --parsable --array="1-${N_SHARDS}" \
    --export=ALL,N_SHARDS="${N_SHARDS}",STUDY_FLAGS="${STUDY_FLAGS}",BIN="${BIN}" "$0")
  merge=$(sbatch --parsable --dependency=afterok:"${array}" --job-name=spheropod-merge \
    --cpus-per-task=1 --time=00:10:00 --output=results/slurm-merge-%j.out \
    --wrap="${BIN} merge ${OUT} results/spheropod-shard-*-of-${N_SHARDS}.sqlite")
  echo "submitted ${N_SHARDS} shards (job ${array}) and their merge into ${OUT} (job ${merge})"
  exit 0
fi

# One array task = one shard, into its own store, on the task's cores.
K=${SLURM_ARRAY_TASK_ID}
# shellcheck disable=SC2086
"${BIN}" study ${STUDY_FLAGS} --shard "${K}/${N_SHARDS}" --jobs "${SLURM_CPUS_PER_TASK:-1}" \
  --db "results/spheropod-shard-${K}-of-${N_SHARDS}.sqlite"
