# Issue 15 screen: the v3long recipe (16 m window) plus the within-house ranking loss
# (train.loss_rank_weight, docs/imagination.md): KL between the true potential and
# softmax(x1_hat / 0.1) over the house's moving pixels, per (sample, category). Weight 0.01
# puts its gradient at ~2x the MSE's on the shipped weights (norms 4.5 and 0.02).
# Fine-tuned from the shipped file (104k samples); 1,500 steps = 24,000 samples.
#   git show HEAD:models/imagination_goal.pt > data/imagination/imagination_goal_v3long.pt
#   goal train imagination --config config/models/imagination_goal_rank.yaml   # resumable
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
  data: houses:data/imagination/houses_v3_train2400
  out_dir: runs/imagination_goal_rank
  init_from: data/imagination/imagination_goal_v3long.pt
  steps: 1500
  batch_size: 16
  lr: 2.0e-4
  final_lr: 1.0e-5
  weight_decay: 0.01
  warmup_frac: 0.02
  plateau_frac: 0.05
  grad_clip: 1.0
  ema_decay: 0.999
  ema_warmup: true
  device: cpu
  num_threads: 1
  log_every: 10
  ckpt_every: 250
  loss_region: moving
  loss_category_weight: 2.0
  loss_free_obstacle_weight: 0.1
  loss_rank_weight: 0.01
  loss_rank_tau: 0.1
  val_data: data/imagination/val40_v3
  val_max_samples: 80
  val_n_steps: 1
