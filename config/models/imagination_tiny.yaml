# Tiny smoke-test config (seconds on a CPU): goal train imagination --config config/models/imagination_tiny.yaml
model:
  name: DiT-tiny/8-32
coupling:
  kind: dependent
  prior_lambda: 1500.0
train:
  data: synthetic:64
  out_dir: runs/imagination_tiny
  steps: 20
  batch_size: 4
  lr: 0.001
  ema_warmup: true
  num_threads: 1
  log_every: 5
  ckpt_every: 10
