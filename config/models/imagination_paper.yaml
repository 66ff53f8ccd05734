# The paper's GOAL model (DiT-B/16, 23x256x256, 138.76M parameters) and recipe
# (AdamW 1.5e-4, wd 0.01, warm-up + cosine, EMA 0.999, lambda 1500, ChatGPT prior).
# A GPU job: 64 per GPU x 4 GPUs and ~39k steps in the paper (torchrun --nproc_per_node 4 ...).
model:
  name: DiT-B/16
coupling:
  kind: dependent
  prior_lambda: 1500.0
  noise_std: 0.01
  crop_expand: 1.4
  prior_file: chatgpt
  time_sampling: uniform
train:
  data: data/imagination/train
  out_dir: runs/imagination_paper
  steps: 39000
  batch_size: 64
  lr: 1.5e-4
  final_lr: 1.0e-5
  weight_decay: 0.01
  warmup_frac: 0.075
  plateau_frac: 0.075
  ema_decay: 0.999
  bf16: true
  device: auto
  ckpt_every: 1000
  log_every: 50
