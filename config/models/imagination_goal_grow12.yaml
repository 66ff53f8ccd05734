# Capacity screen (issue 15): the shipped file (DiT-XS/8-64, 6 blocks, 104,000 samples) grown
# to 12 blocks (`train.init_grow`: the 6 trained blocks first, 6 new ones with adaLN-Zero's
# zero gates, so step 0 computes exactly the shipped function) and trained on with the
# settings of the second continuation (imagination_goal_v3long2.yaml: fresh masks over the
# same 2,400 v3 train houses, peak lr 1e-4, cosine to 1e-6 over 4,500 steps, batch 16). That
# run is the control: the same schedule without the new blocks. The new blocks learn at 5 x
# the lr (train.grow_lr_mult): at 1 their gates had barely opened after 750 steps (the loss
# equal to the control's to 3 digits). ~1.3 s per step on one core.
#   goal train imagination --config config/models/imagination_goal_grow12.yaml   # resumable
model:
  name: DiT-XS/8-64
  depth: 12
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
  out_dir: runs/imagination_goal_grow12
  init_from: models/imagination_goal.pt
  init_grow: true
  grow_lr_mult: 5.0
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
