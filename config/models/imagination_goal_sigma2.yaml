# Screen (issue 15, session 30): the category channels of X1 as distance potentials of
# sigma 2 m instead of 1 m, so that the conditional mean the MSE learns peaks where a target
# is likely within ~2 m (the hit@2m metric) rather than within ~1 m. Everything else is the
# second continuation's (imagination_goal_v3long2.yaml: the shipped file, peak lr 1e-4, cosine
# over 4,500 steps), which is therefore the control; scored on VAL only.
#   goal train houses --out data/imagination/houses_v3_train2400 --houses 2400
#   goal dataset build --out data/imagination/val40_v3 --split val --houses 40 \
#       --samples-per-house 2 --mask-kinds square egocentric
#   goal train imagination --config config/models/imagination_goal_sigma2.yaml   # resumable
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
  potential_sigma_m: 2.0
train:
  data: houses:data/imagination/houses_v3_train2400
  out_dir: runs/imagination_goal_sigma2
  init_from: models/imagination_goal.pt
  steps: 4500
  batch_size: 16
  lr: 1.0e-4
  final_lr: 1.0e-6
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
  val_data: data/imagination/val40_v3
  val_max_samples: 80
  val_n_steps: 1
