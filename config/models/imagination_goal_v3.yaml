# Recipe v2 (config/models/imagination_goal_v2.yaml, docs/imagination.md) continued on the
# version-3 (MP3D-scale) houses of the benchmark, issue 15. Every model / coupling / loss /
# optimiser value is the v2 one; what differs: the data (2,400 v3 train houses, a v3 VAL
# set), the run directory, the length of the schedule (what fits the session) and the start:
# the shipped v2 EMA weights (step 1,100), model and EMA alike, with a fresh AdamW and a
# fresh warm-up + cosine schedule.
#   git show e782e5a:models/imagination_goal.pt > data/imagination/imagination_goal_v2.pt
#   goal train houses --out data/imagination/houses_v3_train2400 --houses 2400
#   goal dataset build --out data/imagination/val40_v3 --split val --houses 40 \
#       --samples-per-house 2 --mask-kinds square egocentric
#   goal train imagination --config config/models/imagination_goal_v3.yaml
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
  out_dir: runs/imagination_goal_v3
  init_from: data/imagination/imagination_goal_v2.pt
  steps: 1500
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
  val_data: data/imagination/val40_v3
  val_max_samples: 80
  val_n_steps: 1
