# GOAL flow imagination, the CPU recipe of issue 15 (docs/imagination.md, "Recipe v2").
# Same formulation as the paper (DiT velocity field from the partial map to the full map,
# dependent coupling, LLM prior field added to X1, Euler where only unknown pixels move);
# what changed, each a config option that can be switched back:
#   * a fixed metric crop: 16 m x 16 m about the observed bounding box -> 64 x 64 pixels
#     (0.25 m), the same at training and inference; fully observed pixels are frozen,
#     partly observed (boundary) and unknown ones move;
#   * category channels of X1 = distance potentials exp(-d^2 / 2 sigma^2) of the true
#     objects (sigma = 1 m), free / obstacle binary;
#   * t = 0 for half of the samples (the regime one- or few-step Euler inference uses),
#     U[0, 1] for the rest; t x 1000 into the time embedding;
#   * loss on the moving pixels only, category channels x2, free / obstacle x0.1;
#   * online data: a fresh random path and mask for every sample over 2,400 cached train
#     houses; the official prior candidate cap (>= 8 or 0 candidates -> the 5 nearest).
#   goal train houses --out data/imagination/houses_train2400 --houses 2400 \
#       --config config/datasets/houses_v2.yaml     # version-2 houses (the default is v3 now)
#   goal dataset build --out data/imagination/val40 --split val --houses 40 \
#       --samples-per-house 2 --mask-kinds square egocentric
#   goal train imagination --config config/models/imagination_goal_v2.yaml
model:
  name: DiT-XS/8-64
  t_scale: 1000.0
coupling:
  kind: dependent
  prior_lambda: 1500.0
  noise_std: 0.01
  dilate_cells: 1
  prior_file: chatgpt
  time_sampling: zero_mass
  t0_mass: 0.5
  crop_mode: metric
  crop_m: 16.0
  target: potential
  potential_sigma_m: 1.0
train:
  data: houses:data/imagination/houses_train2400
  out_dir: runs/imagination_goal_v2
  steps: 2000
  batch_size: 16
  lr: 3.0e-4
  final_lr: 1.0e-5
  weight_decay: 0.01
  warmup_frac: 0.03
  plateau_frac: 0.05
  grad_clip: 1.0
  ema_decay: 0.999
  ema_warmup: true
  device: cpu
  num_threads: 1
  log_every: 10
  ckpt_every: 100
  loss_region: moving
  loss_category_weight: 2.0
  loss_free_obstacle_weight: 0.1
  val_data: data/imagination/val40
  val_max_samples: 80
  val_n_steps: 1
