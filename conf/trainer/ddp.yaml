# Multi-GPU / multi-node through Lightning's DDP: `trainer=ddp trainer.devices=4 trainer.num_nodes=2`.
defaults:
  - default
  - _self_
strategy: ddp
accelerator: auto
devices: 2
num_nodes: 1
sync_batchnorm: true
use_distributed_sampler: true
