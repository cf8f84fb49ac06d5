#!/bin/bash
# An experiment on a Slurm cluster: one array task per cell of `stealthcov run CONFIG --plan`,
# then one job that writes the report once every task has ended (finished or not: the report names
# the cells that did not finish, and resubmitting reruns only those).
#
#   scripts/slurm_experiment.sh CONFIG OUT_DIR [--set key.path=value ...]
#
# run on the login node, from the directory the paths are relative to. OUT_DIR must be on a file
# system every node sees. STEALTHCOV names the program (default: stealthcov on PATH).
# Edit the #SBATCH lines below for your cluster: the partition at least; a 2100 s paper_room cell
# takes about 10 CPU minutes with rgb_stereo and 2 GiB.
#SBATCH --job-name=stealthcov
#SBATCH --partition=CHANGE_ME
#SBATCH --cpus-per-task=2
#SBATCH --mem=4G
#SBATCH --time=02:00:00
#SBATCH --output=slurm-%x-%A_%a.out
set -euo pipefail

if [ $# -lt 2 ]; then
  echo "usage: $0 CONFIG OUT_DIR [--set key.path=value ...]" >&2
  exit 2
fi
config=$1
out=$2
shift 2
stealthcov=${STEALTHCOV:-stealthcov}

if [ "${STEALTHCOV_STAGE:-}" = report ]; then
  exec "$stealthcov" report "$out"
fi

if [ -n "${SLURM_ARRAY_TASK_ID:-}" ]; then
  # This task's line of the plan: the command that runs its cell alone (skipped if it finished).
  cell=$("$stealthcov" run "$config" --out "$out" "$@" --plan | sed -n "${SLURM_ARRAY_TASK_ID}p")
  if [ -z "$cell" ]; then
    echo "$0: the plan has no line ${SLURM_ARRAY_TASK_ID}" >&2
    exit 2
  fi
  echo "$cell"
  eval "$cell"
  exit
fi

# On the login node: submit the array and the report that waits for it.
cells=$("$stealthcov" run "$config" --out "$out" "$@" --plan | wc -l)
array=$(sbatch --parsable --array="1-$cells" "$0" "$config" "$out" "$@")
report=$(sbatch --parsable --dependency="afterany:${array%%;*}" --job-name=stealthcov-report \
  --export=ALL,STEALTHCOV_STAGE=report "$0" "$config" "$out")
echo "submitted $cells cells as job array $array; the report as job $report writes $out/report.html"
