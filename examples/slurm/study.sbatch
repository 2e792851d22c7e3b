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
# Extra study flags (e.g. "--optimizer sgd", "--envs moon,mars" or "--config study.toml") go in
# STUDY_FLAGS and must be the same for every shard; the merge refuses shards of different
# configurations. CPUS_PER_TASK (default 4, capped to the largest node) sets each shard's cores;
# submitted directly, `sbatch --cpus-per-task=C examples/slurm/study.sbatch` does.
# tests/slurm.rs runs this script end to end on a single-node cluster (.ci/slurm-up).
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
STUDY_FLAGS=${STUDY_FLAGS:-}      # e.g. "--optimizer sgd" or "--envs moon,mars --caps 30,120"
OUT=${OUT:-results/spheropod.sqlite}
BIN=${BIN:-target/release/spheropod}
CPUS_PER_TASK=${CPUS_PER_TASK:-4} # cores per shard; capped to the largest node's
SKIP_BUILD=${SKIP_BUILD:-0}       # 1: use BIN as it is (no cargo build)

if [[ -z "${SLURM_ARRAY_TASK_ID:-}" ]]; then
  # On the login node: build once, submit the array of N shards, then the merge after it.
  mkdir -p results "$(dirname "${OUT}")"
  if [[ "${SKIP_BUILD}" != 1 ]]; then
    cargo build --release
  fi
  # A node smaller than CPUS_PER_TASK could never run a shard: ask for what the largest has.
  largest=$(sinfo -h -o %c 2>/dev/null | tr -d '+' | sort -n | tail -n 1 || true)
  if [[ "${largest}" =~ ^[0-9]+$ ]] && (( largest > 0 && largest < CPUS_PER_TASK )); then
    echo "nodes have at most ${largest} CPUs: asking for ${largest} per shard, not ${CPUS_PER_TASK}" >&2
    CPUS_PER_TASK=${largest}
  fi
  # The settings travel in the environment (sbatch's default --export=ALL), not in
  # --export=NAME=VALUE, which splits at every comma ("--envs moon,mars" would be cut).
  export N_SHARDS STUDY_FLAGS BIN
  array=$(sbatch --parsable --array="1-${N_SHARDS}" --cpus-per-task="${CPUS_PER_TASK}" "$0")
  shards=()
  for k in $(seq 1 "${N_SHARDS}"); do
    shards+=("results/spheropod-shard-${k}-of-${N_SHARDS}.sqlite")
  done
  merge=$(sbatch --parsable --dependency=afterok:"${array}" --job-name=spheropod-merge \
    --cpus-per-task=1 --time=00:10:00 --output=results/slurm-merge-%j.out \
    --wrap="$(printf '%q ' "${BIN}" merge "${OUT}" "${shards[@]}")")
  echo "submitted ${N_SHARDS} shards (job ${array}, ${CPUS_PER_TASK} CPUs each) and their merge into ${OUT} (job ${merge})"
  exit 0
fi

# One array task = one shard, into its own store, on the task's cores. STUDY_FLAGS is split at
# whitespace only (no glob expansion), so a value may hold commas but not spaces.
K=${SLURM_ARRAY_TASK_ID}
read -r -a flags <<< "${STUDY_FLAGS}"
"${BIN}" study "${flags[@]}" --shard "${K}/${N_SHARDS}" --jobs "${SLURM_CPUS_PER_TASK:-1}" \
  --db "results/spheropod-shard-${K}-of-${N_SHARDS}.sqlite"
