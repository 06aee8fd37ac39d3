# Multi-GPU / multi-node through Lightning's DDP: `trainer=ddp trainer.devices=4 trainer.num_nodes=2`.
defaults:
  - default
  - _self_
strategy: ddp
accelerator: auto
devices: 2
num_nodes: 1
# SyncBatchNorm needs GPUs (torch rejects it on CPU / gloo); monodepth2 and the paper use plain
# per-process BatchNorm. trainer.sync_batchnorm=true for small per-GPU batches on GPUs.
sync_batchnorm: false
use_distributed_sampler: true
