# SUPERSEDED: models/imagination_goal.pt is now trained with imagination_goal_v2.yaml (issue 15).
# This file is the session-2 recipe, kept so that run can be reproduced and compared.
# Shipped GOAL model: DiT-XS/8-64 (4.73M parameters), trained on a CPU.
# Differences from the paper recipe, all because of the CPU budget: a small DiT on 64x64
# crops, batch 8, lr 3e-4, a few thousand steps, EMA with warm-up. The crop is a square of
# side 3.0 x the observed bounding box (the official inference grows the box by 1.4 x its
# short side on every side, i.e. 3.8x; 1.4x left a third of the unseen targets outside
# the window on VAL seeds).
#   goal dataset build --out data/imagination/train800 --split train --houses 800 \
#       --samples-per-house 4 --mask-kinds square egocentric --houses-per-shard 16
#   goal train imagination --config config/models/imagination_goal.yaml --export models/imagination_goal.pt
model:
  name: DiT-XS/8-64
coupling:
  kind: dependent
  prior_lambda: 1500.0
  noise_std: 0.01
  crop_expand: 3.0
  prior_file: chatgpt
  time_sampling: uniform
train:
  data: data/imagination/train800
  out_dir: runs/imagination_goal
  steps: 2500
  batch_size: 8
  lr: 3.0e-4
  final_lr: 1.0e-5
  weight_decay: 0.01
  warmup_frac: 0.05
  plateau_frac: 0.05
  grad_clip: 1.0
  ema_decay: 0.999
  ema_warmup: true
  device: cpu
  num_threads: 1
  log_every: 10
  ckpt_every: 25
