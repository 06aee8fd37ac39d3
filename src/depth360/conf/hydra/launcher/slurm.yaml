# One SLURM job per run of a multirun, through hydra-submitit-launcher (`pip install -e '.[slurm]'`):
#   python train.py -m hydra/launcher=slurm +experiment=full,ablation_wo_jlbl seed=0,1 trainer=gpu
#   sweeps/table1_multirun.sh hydra/launcher=slurm trainer=gpu hydra.launcher.partition=<name>
# Multi-GPU / multi-node DDP inside each job: srun starts one task per GPU and Lightning's
# SLURMEnvironment reads the ranks from it (no process spawning), so tasks_per_node and nodes
# follow the trainer:
#   python train.py -m hydra/launcher=slurm trainer=ddp trainer.accelerator=gpu trainer.devices=4 \
#     trainer.num_nodes=2 +experiment=full schedule=paper
# Site settings (partition, account, qos, constraint, setup lines such as `module load ...`) go on
# the command line or in a copy of this file. CPU-only jobs: hydra.launcher.gpus_per_node=0.
defaults:
  - submitit_slurm
  - _self_
submitit_folder: ${hydra.sweep.dir}/.submitit/%j
name: ${task_name}
timeout_min: 1440
nodes: ${trainer.num_nodes}
tasks_per_node: ${trainer.devices}
gpus_per_node: ${trainer.devices}
cpus_per_task: 8
mem_gb: 64
partition: null
account: null
qos: null
constraint: null
array_parallelism: 16
setup: []
