# Table I as a W&B sweep (for users with a W&B account; everything else runs offline):
#   wandb sweep sweeps/table1.yaml          # prints the sweep id
#   wandb agent <entity>/depth360/<id>      # on each machine; one run per (row, seed)
# Each run is `python train.py +experiment=<row> seed=<seed> logger.wandb.offline=false`; add
# overrides for every run to `command` (e.g. trainer=gpu, or the paper_ rows for the paper schedule).
# The collected table: sweeps/collect.py over the runs' output folders (outputs/<row>/...).
program: train.py
project: depth360
name: table1
method: grid
parameters:
  +experiment:
    values:
      - monodepth2_half_sphere
      - monodepth2_half_sphere_sgt
      - alhashim
      - full
      - ablation_wo_jdepth
      - ablation_wo_cam_model
      - ablation_wo_jlbl
      - ablation_wo_jfcl
      - ablation_wo_blending
      - ablation_wo_jpose
  seed:
    values: [0, 1]
command:
  - ${env}
  - ${interpreter}
  - ${program}
  - ${args_no_hyphens}
  - logger.wandb.offline=false
