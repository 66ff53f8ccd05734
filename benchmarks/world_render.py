"""Rendering and simulator throughput on generated test-seed houses.

    .venv/bin/python benchmarks/world_render.py [--houses 3] [--frames 20] [--threads 0]
        [--sheet frames.png]

Prints a markdown table: mesh build and ray-casting set-up time per house, rendered
frames/s (RGB + depth + labels + instances) at 640x480 and 160x120 with the process CPU
time per frame (less sensitive to a shared machine's load than wall time), and simulator
steps/s (collision checks only). Poses come from ``random_trajectory`` so frames look at
real rooms. ``rows(...)`` returns the numbers for ``benchmarks/world.py``.
"""

from __future__ import annotations

import argparse
import os
import platform
import time
from dataclasses import dataclass
from typing import List

import numpy as np

from goal_core.embodiment import CameraConfig
from goal_core.seeds import split_seeds

RESOLUTIONS = ((640, 480), (160, 120))


@dataclass
class BenchRow:
    name: str
    value: float
    unit: str


def _mean_time(fn, items, cpu_out: list = None) -> float:
    """Mean wall seconds per call; appends mean process CPU seconds to ``cpu_out``."""
    start, cpu = time.perf_counter(), time.process_time()
    for item in items:
        fn(item)
    n = max(len(items), 1)
    if cpu_out is not None:
        cpu_out.append((time.process_time() - cpu) / n)
    return (time.perf_counter() - start) / n


def rows(n_houses: int = 3, n_frames: int = 20, n_threads: int = 0) -> List[BenchRow]:
    """Measure on the first ``n_houses`` test-split seeds."""
    from goal_core.world.house import generate_house
    from goal_core.world.maps import full_semantic_map
    from goal_core.world.mesh import build_scene_mesh
    from goal_core.world.motion import WorldSim
    from goal_core.world.render import RenderConfig, Renderer
    from goal_core.world.trajectories import random_trajectory

    Renderer(generate_house(0), CameraConfig(width=8, height=6))  # import Open3D once
    mesh_s, setup_s, tris = [], [], []
    frame_s = {res: [] for res in RESOLUTIONS}
    frame_cpu = {res: [] for res in RESOLUTIONS}
    step_s, geo_s = [], []
    for seed in split_seeds('test', n_houses):
        scene = generate_house(seed)
        gt = full_semantic_map(scene)
        poses = random_trajectory(scene, n_frames * 5, np.random.default_rng(seed), gt=gt)
        poses = poses[::5][:n_frames]
        t0 = time.perf_counter()
        mesh = build_scene_mesh(scene)
        mesh_s.append(time.perf_counter() - t0)
        tris.append(mesh.n_triangles)
        for w, h in RESOLUTIONS:
            t0 = time.perf_counter()
            renderer = Renderer(scene, CameraConfig(width=w, height=h),
                                RenderConfig(n_threads=n_threads), mesh=mesh)
            if (w, h) == RESOLUTIONS[0]:
                setup_s.append(time.perf_counter() - t0)
            renderer.render_base(poses[0])  # warm-up
            frame_s[(w, h)].append(_mean_time(renderer.render_base, poses, frame_cpu[(w, h)]))
            if (w, h) == RESOLUTIONS[0]:
                geo_s.append(_mean_time(lambda p: renderer.render_base(p, False), poses))
        sim = WorldSim(scene)
        sim.reset(poses[0])
        actions = ['move_forward'] * 3 + ['turn_left']
        step_s.append(_mean_time(sim.step, actions * 50))
    out = [BenchRow('houses (test seeds)', n_houses, ''),
           BenchRow('triangles per house (mean)', float(np.mean(tris)), ''),
           BenchRow('mesh build', 1e3 * float(np.mean(mesh_s)), 'ms/house'),
           BenchRow('ray-casting scene set-up (640x480)', 1e3 * float(np.mean(setup_s)),
                    'ms/house')]
    for w, h in RESOLUTIONS:
        t = float(np.mean(frame_s[(w, h)]))
        out.append(BenchRow(f'render {w}x{h}', 1.0 / t, 'frames/s'))
        out.append(BenchRow(f'render {w}x{h} latency', 1e3 * t, 'ms/frame'))
        out.append(BenchRow(f'render {w}x{h} process CPU time (all threads)',
                            1e3 * float(np.mean(frame_cpu[(w, h)])), 'ms/frame'))
    out.append(BenchRow('render 640x480 depth + labels only (with_rgb=False)',
                        1.0 / float(np.mean(geo_s)), 'frames/s'))
    out.append(BenchRow('WorldSim.step (no rendering)', 1.0 / float(np.mean(step_s)),
                        'steps/s'))
    return out


def markdown(table: List[BenchRow], title: str = 'World rendering') -> str:
    load = os.getloadavg()[0] if hasattr(os, 'getloadavg') else float('nan')
    lines = [f'### {title} ({platform.processor() or platform.machine()}, CPU, '
             f'{os.cpu_count()} cores, 1-min load average {load:.1f} at the end)', '',
             '| measure | value | unit |', '|---|---:|---|']
    for r in table:
        value = f'{r.value:.0f}' if r.value >= 100 or float(r.value).is_integer() \
            else f'{r.value:.1f}'
        lines.append(f'| {r.name} | {value} | {r.unit} |')
    return '\n'.join(lines)


def contact_sheet(path, seed: int = None, n_frames: int = 4) -> None:
    """PNG of ``n_frames`` views of a test-seed house: RGB, depth and label rows."""
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt

    from goal_core.atomic import atomic_save_with
    from goal_core.world.house import generate_house
    from goal_core.world.maps import full_semantic_map
    from goal_core.world.render import Renderer
    from goal_core.world.trajectories import random_trajectory

    seed = split_seeds('test', 1)[0] if seed is None else seed
    scene = generate_house(seed)
    poses = random_trajectory(scene, 60 * n_frames, np.random.default_rng(seed),
                              gt=full_semantic_map(scene))[30::60][:n_frames]
    renderer = Renderer(scene, CameraConfig(width=320, height=240))
    frames = [renderer.render_base(p) for p in poses]
    fig, axes = plt.subplots(3, len(frames), figsize=(3.2 * len(frames), 7.4), squeeze=False)
    for k, f in enumerate(frames):
        axes[0, k].imshow(f.rgb)
        axes[1, k].imshow(f.depth_m, cmap='viridis', vmin=0.0, vmax=5.0)
        axes[2, k].imshow(np.where(f.labels < 0, np.nan, f.labels), cmap='tab20b',
                          vmin=0, vmax=23, interpolation='nearest')
        for a in axes[:, k]:
            a.set_xticks([])
            a.set_yticks([])
    for a, name in zip(axes[:, 0], ('rgb', 'depth 0-5 m', 'labels')):
        a.set_ylabel(name)
    fig.suptitle(f'house {seed}: rendered views along a random trajectory')
    fig.tight_layout()
    atomic_save_with(path, lambda t: fig.savefig(t, dpi=80), suffix='.png')
    plt.close(fig)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--houses', type=int, default=3)
    parser.add_argument('--frames', type=int, default=20)
    parser.add_argument('--threads', type=int, default=0,
                        help='Open3D ray-casting threads (0 = automatic)')
    parser.add_argument('--sheet', default=None,
                        help='also write a PNG contact sheet (RGB / depth / labels) here')
    args = parser.parse_args(argv)
    print(markdown(rows(args.houses, args.frames, args.threads)))
    if args.sheet:
        contact_sheet(args.sheet)
        print(f'\nwrote {args.sheet}')
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
