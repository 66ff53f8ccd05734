# Recipe v2 on version-3 houses, a second continuation (issue 15, session 24): the shipped
# file (104,000 samples; imagination_goal_v3long.yaml) trained 4,500 more steps (72,000 more
# samples, 176,000 in all) at half the previous peak lr, fresh masks over the same 2,400
# train houses. Every model / coupling / loss value is the v3 one; a checkpoint + VAL row
# every 250 steps (first 80 VAL maps, plain argmax, as the earlier curves).
#   goal train houses --out data/imagination/houses_v3_train2400 --houses 2400
#   goal dataset build --out data/imagination/val40_v3 --split val --houses 40 \
#       --samples-per-house 2 --mask-kinds square egocentric
#   goal train imagination --config config/models/imagination_goal_v3long2.yaml   # resumable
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
  out_dir: runs/imagination_goal_v3long2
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
