#!/usr/bin/env bash
# Table I as one Hydra multirun (every row x every seed), then the collected table.
#
#   sweeps/table1_multirun.sh                                  # CPU-sized rows, seeds 0,1
#   SEEDS=0,1,2 sweeps/table1_multirun.sh trainer=gpu          # more seeds, on a GPU
#   SCHEDULE=paper sweeps/table1_multirun.sh trainer=gpu data=gs data.real_root=/data/gs \
#       data.sim_root=/data/simpairs                           # the paper's schedule
#   sweeps/table1_multirun.sh hydra/launcher=slurm trainer=gpu # one SLURM job per run
#
# Extra arguments are Hydra overrides for every run. Environment: ROWS (space-separated experiment
# names, default: every experiment whose report block puts it in Table I, in table order -
# `python -m depth360.experiments rows I`), SEEDS (Hydra sweep values, default 0,1), SCHEDULE (cpu,
# the default, or paper), SWEEP_DIR (default multirun/table1[_<schedule>]/<time>), PYTHON (default
# .venv/bin/python when present, else python), DRY_RUN=1 (print the multirun command, run nothing).
set -euo pipefail
cd "$(dirname "$0")/.."

if [[ -z "${PYTHON:-}" ]]; then
  if [[ -x .venv/bin/python ]]; then PYTHON=.venv/bin/python; else PYTHON=python; fi
fi
read -r -a rows <<< "${ROWS:-$("$PYTHON" -m depth360.experiments rows I)}"
schedule="${SCHEDULE:-cpu}"
experiments=$(printf "%s," "${rows[@]}")
experiments="${experiments%,}"
suffix=""
[[ "$schedule" != cpu ]] && suffix="_${schedule}"
sweep_dir="${SWEEP_DIR:-multirun/table1${suffix}/$(date +%Y-%m-%d_%H-%M-%S)}"

# Run folders <sweep_dir>/<job>_<experiment>_seed<seed>: short and readable (the default subdir
# holds every override and can pass the file-name length limit).
cmd=("$PYTHON" train.py -m "+experiment=${experiments}" "schedule=${schedule}" "seed=${SEEDS:-0,1}"
  "hydra.sweep.dir=${sweep_dir}" 'hydra.sweep.subdir=${hydra.job.num}_${task_name}_seed${seed}' "$@")
if [[ -n "${DRY_RUN:-}" ]]; then
  printf '%q ' "${cmd[@]}"; echo
  exit 0
fi
"${cmd[@]}"
"$PYTHON" sweeps/collect.py "$sweep_dir" --out "$sweep_dir"
