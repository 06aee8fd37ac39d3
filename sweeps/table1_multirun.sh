#!/usr/bin/env bash
# Table I as one Hydra multirun (every row x every seed), then the collected table.
#
#   sweeps/table1_multirun.sh                                  # CPU-sized rows, seeds 0,1
#   SEEDS=0,1,2 sweeps/table1_multirun.sh trainer=gpu          # more seeds, on a GPU
#   PREFIX=paper_ sweeps/table1_multirun.sh trainer=gpu data=gs data.real_root=/data/gs \
#       data.sim_root=/data/simpairs                           # the paper's schedule
#   sweeps/table1_multirun.sh hydra/launcher=slurm trainer=gpu # one SLURM job per run
#
# Extra arguments are Hydra overrides for every run. Environment: ROWS (space-separated experiment
# names, default: all of Table I), SEEDS (Hydra sweep values, default 0,1), PREFIX (paper_ for the
# paper's schedule), SWEEP_DIR (default multirun/table1/<time>), PYTHON (default .venv/bin/python
# when present, else python).
set -euo pipefail
cd "$(dirname "$0")/.."

TABLE1_ROWS="monodepth2_half_sphere monodepth2_half_sphere_sgt alhashim full ablation_wo_jdepth ablation_wo_cam_model ablation_wo_jlbl ablation_wo_jfcl ablation_wo_blending ablation_wo_jpose"
read -r -a rows <<< "${ROWS:-$TABLE1_ROWS}"
prefix="${PREFIX:-}"
experiments=$(printf "${prefix}%s," "${rows[@]}")
experiments="${experiments%,}"
sweep_dir="${SWEEP_DIR:-multirun/table1${prefix:+_${prefix%_}}/$(date +%Y-%m-%d_%H-%M-%S)}"
if [[ -z "${PYTHON:-}" ]]; then
  if [[ -x .venv/bin/python ]]; then PYTHON=.venv/bin/python; else PYTHON=python; fi
fi

# Run folders <sweep_dir>/<job>_<experiment>_seed<seed>: short and readable (the default subdir
# holds every override and can pass the file-name length limit).
"$PYTHON" train.py -m "+experiment=${experiments}" "seed=${SEEDS:-0,1}" \
  "hydra.sweep.dir=${sweep_dir}" 'hydra.sweep.subdir=${hydra.job.num}_${task_name}_seed${seed}' "$@"
"$PYTHON" sweeps/collect.py "$sweep_dir" --out "$sweep_dir"
