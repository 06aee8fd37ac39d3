#!/usr/bin/env bash
# The lens-recovery study (docs/lens.md): rung d of the ladder (+experiment=selfsup_learned_camera:
# depth, pose and lens from unlabeled video) with each learned camera on each simulator lens, over
# seeds, then one collected table (rows `selfsup_learned_camera[<camera>@<lens>]`).
#
#   sweeps/lens_recovery.sh                                         # everything: 6 cameras x 3 lenses x 3 seeds
#   CAMERAS="learned_global paper_head" LENSES=ladder SEEDS=0 sweeps/lens_recovery.sh
#   sweeps/lens_recovery.sh hydra/launcher=slurm trainer=gpu        # one SLURM job per run
#
# Extra arguments are Hydra overrides for every run. Environment: CAMERAS (options of the `camera`
# group, default: learned_global paper_head head_mirror_o learned_ucm learned_eucm learned_ds), LENSES
# (simulator presets, one true lens each, default: ladder ladder_equisolid ladder_stereographic), SEEDS
# (Hydra sweep values, default 0,1,2), SWEEP_DIR (default multirun/lens_recovery/<time>), PYTHON
# (default .venv/bin/python when present), DRY_RUN=1 (print the commands, run nothing).
set -euo pipefail
cd "$(dirname "$0")/.."

if [[ -z "${PYTHON:-}" ]]; then
  if [[ -x .venv/bin/python ]]; then PYTHON=.venv/bin/python; else PYTHON=python; fi
fi
read -r -a cameras <<< "${CAMERAS:-learned_global paper_head head_mirror_o learned_ucm learned_eucm learned_ds}"
read -r -a lenses <<< "${LENSES:-ladder ladder_equisolid ladder_stereographic}"
sweep_dir="${SWEEP_DIR:-multirun/lens_recovery/$(date +%Y-%m-%d_%H-%M-%S)}"
camera_list=$(printf "%s," "${cameras[@]}")

for lens in "${lenses[@]}"; do
  # One multirun per true lens (each preset is its own generated dataset); the variant label names the
  # camera option and the lens, so the collector keeps every cell apart.
  cmd=("$PYTHON" train.py -m +experiment=selfsup_learned_camera "camera=${camera_list%,}"
    "data.builtin.preset=${lens}" "seed=${SEEDS:-0,1,2}"
    "report.variant=\${hydra:runtime.choices.camera}@${lens}"
    "hydra.sweep.dir=${sweep_dir}/${lens}" 'hydra.sweep.subdir=${hydra.job.num}_${hydra:runtime.choices.camera}_seed${seed}'
    "$@")
  if [[ -n "${DRY_RUN:-}" ]]; then
    printf '%q ' "${cmd[@]}"; echo
    continue
  fi
  "${cmd[@]}"
done
[[ -n "${DRY_RUN:-}" ]] && exit 0
"$PYTHON" sweeps/collect.py "$sweep_dir" --out "$sweep_dir" --name lens_recovery
