# @package _global_
# The CPU-sized schedule every experiment starts from: the groups' own defaults (trainer/default.yaml:
# 500 steps, validation every 250; data/builtin.yaml: 64x64 per lens, batches of 4 real + 4 simulator
# images; Adam 1e-4). `schedule=paper` swaps in the paper's.
report:
  schedule: cpu
