"""Imagination speed: ms per network evaluation and per full imagination.

For the paper config (DiT-B/16, 23x256x256) and the shipped config, batch 1 and 4,
fp32 and bf16 autocast, on the machine it runs on. A full imagination = crop + n Euler
evaluations + paste; for configs where that takes minutes (the paper model on a CPU) it
is reported as n x the per-evaluation time and marked "(n x eval)" unless --full.
Quality versus n: ``benchmarks/imagination_quality.py --steps-sweep 1,2,4,8,16,32,96``.

    .venv/bin/python benchmarks/imagination_speed.py --threads 2
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))


def time_eval(model, batch: int, bf16: bool, reps: int, device, warmup: bool = True) -> float:
    import torch
    cfg = model.cfg
    x = torch.randn(batch, cfg.in_channels, cfg.input_size, cfg.input_size, device=device)
    t = torch.rand(batch, device=device)
    cond = x if cfg.conditioning != 'none' else None
    times = []
    with torch.no_grad(), torch.autocast(device.type, dtype=torch.bfloat16, enabled=bf16):
        if warmup:
            model(x, t, cond)
        for _ in range(reps):
            t0 = time.perf_counter()
            model(x, t, cond)
            if device.type == 'cuda':
                torch.cuda.synchronize()
            times.append(time.perf_counter() - t0)
    return 1000.0 * statistics.median(times)


def time_imagination(imaginer, batch: int, n_steps: int) -> float:
    import numpy as np
    from goal_core.maps import MapGeometry, SemanticMap
    data = np.zeros((23, 300, 300), np.float32)
    data[0, 100:200, 80:220] = 1
    data[1, 100, 80:220] = 1
    data[2, 150:155, 150:155] = 1
    m = SemanticMap(data, MapGeometry(300, 300))
    imaginer.imagine(m, 'table', n_steps=1, n_samples=batch)
    t0 = time.perf_counter()
    imaginer.imagine(m, 'table', n_steps=n_steps, n_samples=batch)
    return 1000.0 * (time.perf_counter() - t0)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    ap.add_argument('--threads', type=int, default=2)
    ap.add_argument('--device', default='cpu')
    ap.add_argument('--reps', type=int, default=3)
    ap.add_argument('--n-steps', type=int, default=96)
    ap.add_argument('--shipped', default='models/imagination_goal.pt')
    ap.add_argument('--full', action='store_true', help='also time the paper model end to end')
    ap.add_argument('--models', default='paper,shipped')
    ap.add_argument('--paper-reps', type=int, default=1,
                    help='repetitions for the paper model (seconds per eval on a CPU)')
    args = ap.parse_args(argv)
    import torch
    from goal_core.imagination.config import ImaginationConfig
    from goal_core.imagination.dit import MODEL_CONFIGS, DiT, count_parameters
    from goal_core.imagination.imagine import Imaginer
    from goal_core.threads import limit_threads
    limit_threads(args.threads)
    dev = torch.device(args.device)
    configs = []
    if 'paper' in args.models:
        configs.append(('paper DiT-B/16', DiT(MODEL_CONFIGS['DiT-B/16']), False))
    if 'shipped' in args.models and Path(args.shipped).exists():
        shipped_im = Imaginer.from_checkpoint(args.shipped)   # its own crop and source noise
        configs.append((f'shipped {Path(args.shipped).name}', shipped_im.model, True))
    elif 'shipped' in args.models:
        configs.append(('DiT-XS/8-64 (untrained)', DiT(MODEL_CONFIGS['DiT-XS/8-64']), True))
    print(f'Imagination speed on {args.device} ({args.threads} threads; CPU, 2 cores, shared), '
          f'n = {args.n_steps} Euler steps\n')
    print('| model | params | batch | dtype | ms / eval | ms / imagination |')
    print('|---|---|---|---|---|---|')
    for name, model, full_ok in configs:
        model = model.to(dev).eval()
        for batch in (1, 4):
            for bf16 in (False, True):
                paper = not full_ok
                ms = time_eval(model, batch, bf16, args.paper_reps if paper else args.reps, dev,
                               warmup=not paper)
                if full_ok or args.full:
                    if name.startswith('shipped'):
                        from dataclasses import replace
                        im = shipped_im
                        im.cfg = replace(im.cfg, device=args.device, bf16=bf16)
                    else:
                        im = Imaginer(model, ImaginationConfig(device=args.device, bf16=bf16))
                    full = f'{time_imagination(im, batch, args.n_steps):.0f}'
                else:
                    full = f'{args.n_steps * ms:.0f} (n x eval)'
                print(f'| {name} | {count_parameters(model) / 1e6:.2f}M | {batch} | '
                      f'{"bf16" if bf16 else "fp32"} | {ms:.1f} | {full} |')
                sys.stdout.flush()
    return 0


if __name__ == '__main__':
    sys.exit(main())
