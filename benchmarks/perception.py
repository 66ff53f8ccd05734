"""Perception benchmark on held-out procedural houses; prints markdown tables.

For each house (``test`` seeds by default; never tuned on) a ``random_trajectory`` is
rendered at the robot's 640x480 and fed to

* a ``PointCloudMapper`` with the default config (pixel stride 2; clean labels -> per-voxel
  ground truth by majority vote), and one at stride 1 for timing,
* the sparse UNet (whole cloud segmented once at the end),
* the per-frame baseline (corrupted 2-D labels, ``perframe.CorruptionConfig`` defaults),
* an oracle (clean 2-D labels) as the upper bound of the map metrics.

* the same UNet run the way the learned-mode agent runs it: incremental passes
  (``SemanticMapperConfig.segmentation='incremental'``) on the LearnedMapper's cadence
  (frame 1, then every 5th frame), labels fused per voxel.

Reported: frames/s of ``integrate`` (640x480, stride 1 and 2), segmentation latency against
point count, per-class voxel IoU (UNet on the whole cloud, UNet incremental, per-frame),
per-channel IoU of the top-down map against ``goal_core.world.maps.full_semantic_map``
inside the explored cells, and the learned-mode segmentation cost per agent step
(incremental vs whole-cloud re-segmentation) along a longer trajectory, by quarter, so
that growth with the explored cloud shows.

Also: the map object IoU of the agents' maps (object cells confirmed by the detection rule,
learned mode against the per-frame and clean labels through the gt mode's rule), and with
``--map-confidences`` the UNet maps for a grid of ``ProjectionConfig`` confidence thresholds
(x ``--map-min-points``). ``--object-style parts`` renders the houses with six categories in
parts (``goal_core.world.shapes``).

Usage: ``.venv/bin/python benchmarks/perception.py --houses 2 --steps 60 [--json out.json]``
"""

from __future__ import annotations

import argparse
import json
import os
import shlex
import sys
import time

import numpy as np

from goal_core.world.shapes import OBJECT_STYLES


CARD_NOTE = (
    'Voxel IoU: every voxel of the accumulated 640x480 trajectory cloud, ground truth = majority '
    'of the clean renderer labels. Per-frame baseline = renderer labels corrupted like a 2-D '
    'detector (15% of object segments flipped, 15% dropped, 2 px boundary erosion), fused '
    'SemExp-style (a label seen once in a voxel stays; majority vote for the voxel IoU). Map IoU: '
    'channel > 0.5 vs `full_semantic_map`, inside the explored cells only; "oracle labels" '
    'projects the clean labels, i.e. the ceiling that the projection rules allow.')


def parse_args():
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument('--split', default='test', choices=('val', 'test'))
    p.add_argument('--houses', type=int, default=2)
    p.add_argument('--steps', type=int, default=60)
    p.add_argument('--checkpoint', default=None, help='segmentation weights (shipped default)')
    p.add_argument('--threads', type=int, default=2)
    p.add_argument('--cost-steps', type=int, default=200,
                   help='trajectory length of the per-step cost run (first house; 0 = skip)')
    p.add_argument('--segment-every', type=int, default=5, help="LearnedMapper's cadence")
    p.add_argument('--latency-points', default='25000,50000,100000,200000,400000',
                   help='cloud sizes of the whole-cloud latency table')
    p.add_argument('--json', default=None, help='also write the numbers here')
    p.add_argument('--figure', default=None, help='PNG: GT vs UNet vs per-frame map, house 1')
    p.add_argument('--incremental', action='append', default=[], metavar='KEY=VALUE',
                   help='override an IncrementalConfig field of the learned pipeline '
                        '(repeatable), e.g. fuse_context=true')
    p.add_argument('--map-confidences', default='',
                   help='also tabulate the map object IoU of the UNet maps for these '
                        'ProjectionConfig.confidence_threshold values (comma list, e.g. '
                        '0.5,0.7,0.9), each with every --map-min-points value')
    p.add_argument('--map-min-points', default='1',
                   help='ProjectionConfig.min_points_per_cell values of the --map-confidences '
                        'table (comma list)')
    p.add_argument('--object-style', default='box', choices=OBJECT_STYLES,
                   help="how the houses' objects are drawn (HouseConfig.object_style)")
    p.add_argument('--card', default=None,
                   help="replace the '## Benchmark' section of this model card with the tables")
    return p.parse_args()


def run_house(seed, args, seg):
    from goal_core.perception import (CorruptionConfig, MappingConfig, PerFrameLabeler,
                                      PointCloudMapper, SemanticMapper)
    from goal_core.perception.semantic_mapper import SemanticMapperConfig
    from goal_core.perception.labels import NUM_CLASSES
    from goal_core.world.house import generate_house
    from goal_core.world.maps import full_semantic_map
    from goal_core.world.render import Renderer
    from goal_core.world.config import HouseConfig
    from goal_core.world.trajectories import random_trajectory
    scene = generate_house(seed, HouseConfig(object_style=args.object_style))
    gt = full_semantic_map(scene)
    renderer = Renderer(scene)
    poses = random_trajectory(scene, args.steps, np.random.default_rng([seed, 99]), gt=gt)
    truth = PointCloudMapper(MappingConfig(n_label_classes=NUM_CLASSES))   # default stride 2
    full = PointCloudMapper(MappingConfig(pixel_stride=1))                  # timing only
    baseline = PerFrameLabeler(CorruptionConfig(seed=seed))
    oracle = SemanticMapper(None)
    from goal_core.perception.incremental import IncrementalConfig
    incremental = SemanticMapper(seg, SemanticMapperConfig(
        segment_every=10 ** 9, incremental=IncrementalConfig.from_strings(args.incremental)))
    t_inc = 0.0
    t_full = t_fast = 0.0
    for pose in poses:
        f = renderer.render_base(pose)
        t0 = time.perf_counter()
        full.integrate(f.rgb, f.depth_m, f.intrinsics, f.T_map_optical)
        t1 = time.perf_counter()
        truth.integrate(f.rgb, f.depth_m, f.intrinsics, f.T_map_optical, labels=f.labels)
        t_full, t_fast = t_full + t1 - t0, t_fast + time.perf_counter() - t1
        baseline.integrate(f.rgb, f.depth_m, f.intrinsics, f.T_map_optical, f.labels, f.instances)
        oracle.integrate(f.rgb, f.depth_m, f.intrinsics, f.T_map_optical, labels=f.labels)
        incremental.integrate(f.rgb, f.depth_m, f.intrinsics, f.T_map_optical)
        k = incremental.mapper.frame_index
        if k == 1 or k % args.segment_every == 0:
            c0 = time.process_time()
            incremental.segment()
            t_inc += time.process_time() - c0
    while incremental.segment(flush=True).n_passes:   # label the last frames' voxels too
        pass
    assert np.array_equal(incremental.mapper.voxel_keys(), truth.voxel_keys())
    inc_lab = incremental.voxel_labels()
    pts, cols = truth.cloud()
    gt_lab = truth.voxels.majority_labels()
    pred = seg.segment(pts, cols)
    assert np.array_equal(baseline.mapper.mapper.voxel_keys(), truth.voxel_keys())
    return dict(scene=scene, gt=gt, pts=pts, cols=cols, gt_lab=gt_lab, pred=pred,
                base_lab=baseline.voxel_labels(), baseline=baseline, oracle=oracle,
                inc_lab=inc_lab, inc_ms_per_step=1e3 * t_inc / len(poses),
                fps_full=len(poses) / t_full, fps_fast=len(poses) / t_fast)


def cost_run(seed, n_steps, seg, segment_every, incremental=()):
    """Segmentation time per agent step, incremental vs whole cloud, by trajectory quarter."""
    from goal_core.perception import SemanticMapper
    from goal_core.perception.semantic_mapper import SemanticMapperConfig
    from goal_core.world.house import generate_house
    from goal_core.world.maps import full_semantic_map
    from goal_core.world.render import Renderer
    from goal_core.world.trajectories import random_trajectory
    scene = generate_house(seed)
    renderer = Renderer(scene)
    poses = random_trajectory(scene, n_steps, np.random.default_rng([seed, 98]),
                              gt=full_semantic_map(scene))
    from goal_core.perception.incremental import IncrementalConfig
    inc = IncrementalConfig.from_strings(incremental)
    mappers = {m: SemanticMapper(seg, SemanticMapperConfig(segment_every=10 ** 9, segmentation=m,
                                                           incremental=inc))
               for m in ('incremental', 'full')}
    per_step = {m: np.zeros(len(poses)) for m in mappers}
    cpu = {m: np.zeros(len(poses)) for m in mappers}
    voxels = np.zeros(len(poses), np.int64)
    for i, pose in enumerate(poses):
        f = renderer.render_base(pose)
        for name, m in mappers.items():
            m.integrate(f.rgb, f.depth_m, f.intrinsics, f.T_map_optical)
            k = m.mapper.frame_index
            if k == 1 or k % segment_every == 0:
                c0 = time.process_time()
                per_step[name][i] = m.segment().elapsed_s
                cpu[name][i] = time.process_time() - c0
        voxels[i] = len(mappers['full'].mapper)
    return per_step, cpu, voxels


def map_ious(built, gt, explored):
    """Per-channel IoU of ``built`` vs ``gt`` (same geometry) inside ``explored`` cells."""
    from goal_core.perception.metrics import mask_iou
    out = {}
    for c, name in enumerate(gt.channel_names):
        g = (gt.data[c] > 0.5) & explored
        if c >= 2 and not g.any():
            continue
        out[name] = mask_iou((built.data[c] > 0.5) & explored, g)
    return out


def object_mean(per_house) -> float:
    """Mean over object channels of each channel's mean IoU over the houses holding it
    (the 'mean over object channels' row)."""
    names = sorted({k for d in per_house for k in d} - {'free', 'obstacle'})
    return float(np.nanmean([np.nanmean([d[n] for d in per_house if n in d])
                             for n in names])) if names else float('nan')


def rule_confirmed_map(vox, geom, gt_rule: bool = False):
    """The map an agent holds: ``project_to_map`` of the voxel labels ``vox``
    (``VoxelLabels``) with every object cell the detection rule does not confirm cleared
    (``LearnedMapper.update``): the learned rule (``LEARNED_DETECTION``), or with ``gt_rule``
    the rule without confidence or sightings (``DetectionConfig()``, labels taken as
    certain), a voxel-cloud stand-in for the gt mode's per-frame detector."""
    from goal_core.agent.detection import (LEARNED_DETECTION, DetectionConfig, confirm_objects,
                                           detect_voxel_cells)
    from goal_core.perception.projection import category_index, project_to_map
    conf = np.ones(len(vox.labels), np.float32) if gt_rule else vox.confidence
    sem = project_to_map(vox.points, vox.labels, conf, geom).semantic
    det = detect_voxel_cells(vox.points, category_index(vox.labels, sem.categories),
                             conf, vox.frames_seen, geom, len(sem.categories),
                             DetectionConfig() if gt_rule else LEARNED_DETECTION)
    return confirm_objects(sem, det)


def sweep_maps(r, geom, explored, args) -> dict:
    """{(confidence, min points, source): map IoUs} of the UNet maps of one house for
    every ``--map-confidences`` x ``--map-min-points`` projection setting."""
    from dataclasses import replace
    from goal_core.perception.config import ProjectionConfig
    from goal_core.perception.projection import project_to_map
    confs = [float(v) for v in args.map_confidences.split(',') if v]
    points = [int(v) for v in args.map_min_points.split(',') if v]
    sources = {'unet': (r['pts'], r['pred'].labels, r['pred'].confidence),
               'unet incremental': (r['inc_lab'].points, r['inc_lab'].labels,
                                    r['inc_lab'].confidence)}
    out = {}
    for c in confs:
        for k in points:
            cfg = replace(ProjectionConfig(), confidence_threshold=c, min_points_per_cell=k)
            for name, (pts, lab, conf) in sources.items():
                m = project_to_map(pts, lab, conf, geom, cfg).semantic
                out[(c, k, name)] = map_ious(m, r['gt'].semantic, explored)
    return out


def print_sweep(sweep: dict, per_frame: float) -> None:
    """The --map-confidences table: map object IoU by projection setting."""
    default = projection_default()
    print('\n| projection confidence >= | points per cell >= | UNet | UNet incremental | '
          'per-frame (for reference) |\n|---|---|---|---|---|')
    for c, k in sorted({(c, k) for c, k, _ in sweep}):
        mark = ' (default)' if (c, k) == default else ''
        print(f'| {c:g}{mark} | {k} | {object_mean(sweep[(c, k, "unet")]):.3f} | '
              f'{object_mean(sweep[(c, k, "unet incremental")]):.3f} | {per_frame:.3f} |')


def projection_default():
    from goal_core.perception.config import ProjectionConfig
    d = ProjectionConfig()
    return (d.confidence_threshold, d.min_points_per_cell)


def map_picture(sem, explored):
    """(H,W,3) float image: unknown white, free light grey, obstacle dark grey, objects coloured."""
    import matplotlib
    img = np.ones(sem.data.shape[1:] + (3,))
    img[sem.data[0] > 0.5] = 0.9
    img[sem.data[1] > 0.5] = 0.3
    objs = sem.data[2:]
    has = objs.max(axis=0) > 0.5
    cmap = matplotlib.colormaps['tab20'].resampled(objs.shape[0])
    img[has] = cmap(objs.argmax(axis=0)[has])[:, :3]
    img[~explored] = 1.0
    return np.flipud(img)   # row 0 = lowest y: flip only for the picture


def save_figure(path, r, unet_map):
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    from goal_core.atomic import atomic_path
    from matplotlib.patches import Patch
    geom = r['gt'].semantic.geometry
    explored = unet_map.explored
    panels = [('ground truth (explored cells)', r['gt'].semantic),
              ('sparse UNet', unet_map.semantic),
              ('per-frame baseline', r['baseline'].semantic_map(geom).semantic)]
    rows = np.flatnonzero(np.flipud(explored).any(axis=1))   # the explored box, + 10 cells
    cols = np.flatnonzero(explored.any(axis=0))
    if rows.size:
        r0, r1 = max(rows[0] - 10, 0), rows[-1] + 11
        c0, c1 = max(cols[0] - 10, 0), cols[-1] + 11
    else:
        r0, r1, c0, c1 = 0, explored.shape[0], 0, explored.shape[1]
    aspect = (c1 - c0) / max(r1 - r0, 1)
    fig, axes = plt.subplots(1, 3, figsize=(15, 15 / 3 / aspect + 1.6))
    for ax, (title, sem) in zip(axes, panels):
        ax.imshow(map_picture(sem, explored)[r0:r1, c0:c1], interpolation='nearest')
        ax.set_title(title)
        ax.axis('off')
    gt = r['gt'].semantic
    cmap = matplotlib.colormaps['tab20'].resampled(gt.data.shape[0] - 2)
    shown = [c for c in range(2, gt.data.shape[0])
             if any(((sem.data[c] > 0.5) & explored).any() for _, sem in panels)]
    handles = [Patch(color=(0.9,) * 3, label='free'), Patch(color=(0.3,) * 3, label='obstacle')]
    handles += [Patch(color=cmap(c - 2)[:3], label=gt.channel_names[c]) for c in shown]
    fig.legend(handles=handles, loc='lower center', ncol=min(len(handles), 8), frameon=False)
    fig.tight_layout(rect=(0, 0.12, 1, 1))
    with atomic_path(path, suffix='.png') as tmp:
        fig.savefig(tmp, dpi=90)
    plt.close(fig)


def update_card(card_path: str, text: str) -> None:
    """Replace (or append) the ``## Benchmark`` section of a markdown model card."""
    from pathlib import Path
    from goal_core.atomic import atomic_write_text
    card = Path(card_path).read_text()
    head, sep, rest = card.partition('\n## Benchmark')
    tail = rest[rest.find('\n## ', 1):] if sep and '\n## ' in rest[1:] else ''
    atomic_write_text(card_path, head.rstrip() + '\n\n## Benchmark\n\n' + text.strip() + '\n' + tail)


def main() -> int:
    import contextlib
    import io
    args = parse_args()
    buf = io.StringIO()
    with contextlib.redirect_stdout(buf):
        rc = run(args)
    text = buf.getvalue()
    print(text)
    if args.card:
        command = ' '.join(shlex.quote(a) for a in sys.argv[1:])   # exactly what ran
        update_card(args.card, f'Command: `.venv/bin/python benchmarks/perception.py {command}`\n\n'
                    + CARD_NOTE + '\n\n'
                    + text.replace('## Perception benchmark', 'Held-out houses:'))
    return rc


def run(args) -> int:
    from goal_core.threads import limit_threads
    limit_threads(args.threads)
    from goal_core.perception.labels import LABEL_NAMES, NUM_CATEGORIES, NUM_CLASSES
    from goal_core.perception.metrics import confusion_matrix, iou_from_confusion
    from goal_core.perception.projection import project_to_map
    from goal_core.perception.segmenter import Segmenter
    from goal_core.seeds import split_seeds
    seg = Segmenter.from_checkpoint(args.checkpoint)
    cm_unet = np.zeros((NUM_CLASSES, NUM_CLASSES), np.int64)
    cm_base = cm_unet.copy()
    cm_inc = cm_unet.copy()
    fps, latency, inc_ms = [], [], []
    maps = {'unet': [], 'unet incremental': [], 'per-frame': [], 'oracle': []}
    sweep = {}          # (confidence, min points, 'unet' / 'unet incremental') -> per house
    learned_rule = []   # the learned-mode map: incremental labels through LEARNED_DETECTION
    gt_rule = []        # the same with clean labels through the gt mode's rule
    perframe_rule = []  # and with the per-frame baseline's labels through that rule
    for seed in split_seeds(args.split, args.houses):
        r = run_house(seed, args, seg)
        fps.append((r['fps_full'], r['fps_fast']))
        cm_unet += confusion_matrix(r['pred'].labels, r['gt_lab'], NUM_CLASSES)
        cm_base += confusion_matrix(r['base_lab'], r['gt_lab'], NUM_CLASSES)
        cm_inc += confusion_matrix(r['inc_lab'].labels, r['gt_lab'], NUM_CLASSES)
        inc_ms.append(r['inc_ms_per_step'])
        geom = r['gt'].semantic.geometry
        unet_map = project_to_map(r['pts'], r['pred'].labels, r['pred'].confidence, geom)
        explored = unet_map.explored
        maps['unet'].append(map_ious(unet_map.semantic, r['gt'].semantic, explored))
        inc = r['inc_lab']
        inc_map = project_to_map(inc.points, inc.labels, inc.confidence, geom)
        maps['unet incremental'].append(map_ious(inc_map.semantic, r['gt'].semantic, explored))
        maps['per-frame'].append(map_ious(r['baseline'].semantic_map(geom).semantic,
                                          r['gt'].semantic, explored))
        maps['oracle'].append(map_ious(r['oracle'].semantic_map(geom).semantic,
                                       r['gt'].semantic, explored))
        learned_rule.append(map_ious(rule_confirmed_map(inc, geom), r['gt'].semantic, explored))
        gt_rule.append(map_ious(rule_confirmed_map(r['oracle'].voxel_labels(), geom, True),
                                r['gt'].semantic, explored))
        perframe_rule.append(map_ious(rule_confirmed_map(r['baseline'].mapper.voxel_labels(),
                                                         geom, True), r['gt'].semantic, explored))
        for key, ious in sweep_maps(r, geom, explored, args).items():
            sweep.setdefault(key, []).append(ious)
        latency.append((r['pts'], r['cols']))
        if args.figure and len(latency) == 1:
            save_figure(args.figure, r, unet_map)
    load = os.getloadavg()
    print(f'## Perception benchmark ({args.houses} {args.split} houses x {args.steps} frames, '
          f'CPU, {args.threads} thread(s), shared 2-core machine; load average at the end '
          f'{load[0]:.1f} / {load[1]:.1f} / {load[2]:.1f})\n')
    f = np.array(fps)
    print('| integrate 640x480 | frames/s |\n|---|---|')
    print(f'| stride 1 (307k px) | {f[:, 0].mean():.1f} |\n| stride 2 (77k px; default, + label histogram) | {f[:, 1].mean():.1f} |\n')
    print('| points | segmentation latency (s) |\n|---|---|')
    pts = np.concatenate([p + [40.0 * i, 0, 0] for i, (p, _) in enumerate(latency)])
    cols = np.concatenate([c for _, c in latency])
    lat = {}
    for n in (int(v) for v in args.latency_points.split(',')):
        reps = int(np.ceil(n / len(pts)))
        P = np.concatenate([pts + [0, 60.0 * k, 0] for k in range(reps)])[:n]
        C = np.concatenate([cols] * reps)[:n]
        seg.segment(P[:1000], C[:1000])
        lat[n] = seg.segment(P, C).elapsed_s
        print(f'| {n} | {lat[n]:.2f} |')
    iu, ib = iou_from_confusion(cm_unet), iou_from_confusion(cm_base)
    ii = iou_from_confusion(cm_inc)
    cats = np.arange(NUM_CATEGORIES)
    present = cats[cm_unet.sum(1)[cats] > 0]
    print('\n| class | voxels | UNet IoU (whole cloud) | UNet IoU (incremental) | per-frame IoU |'
          '\n|---|---|---|---|---|')
    for c in list(present) + [NUM_CATEGORIES, NUM_CATEGORIES + 1, NUM_CATEGORIES + 2]:
        b = '-' if c >= NUM_CATEGORIES else f'{ib.iou[c]:.3f}'
        print(f'| {LABEL_NAMES[c]} | {cm_unet.sum(1)[c]} | {iu.iou[c]:.3f} | {ii.iou[c]:.3f} '
              f'| {b} |')
    m_u, m_b = np.nanmean(iu.iou[present]), np.nanmean(ib.iou[present])
    m_i = np.nanmean(ii.iou[present])
    print(f'| **mIoU (objects present)** | | **{m_u:.3f}** | **{m_i:.3f}** | **{m_b:.3f}** |\n')
    names = sorted({k for d in maps['oracle'] for k in d}, key=lambda n: (n not in ('free', 'obstacle'), n))
    print('| map channel | UNet | UNet incremental | per-frame | oracle labels |'
          '\n|---|---|---|---|---|')
    summary = {}
    for n in names:
        vals = [np.nanmean([d[n] for d in maps[k] if n in d] or [np.nan]) for k in maps]
        summary[n] = vals
        print(f'| {n} | ' + ' | '.join(f'{v:.3f}' for v in vals) + ' |')
    mo = [object_mean(per_house) for per_house in maps.values()]
    print('| **mean over object channels** | ' + ' | '.join(f'**{v:.3f}**' for v in mo) + ' |')
    print(f'\nThe agent\'s map, object cells kept only where the detection rule confirms them '
          f'(5 voxels of the category in the 0-0.85 m band of a cell\'s column): learned mode '
          f'(incremental labels, `LEARNED_DETECTION`) mean over object channels '
          f'**{object_mean(learned_rule):.3f}**; per-frame baseline labels, the gt mode\'s rule '
          f'(no confidence or sightings) **{object_mean(perframe_rule):.3f}**; gt mode (clean '
          f'labels, its rule) **{object_mean(gt_rule):.3f}**.')
    if sweep:
        print_sweep(sweep, mo[list(maps).index('per-frame')])
    print(f'\nIncremental segmentation along these {args.steps}-frame trajectories: '
          f'{np.mean(inc_ms):.1f} ms of CPU per agent step (segment every {args.segment_every} '
          'frames, 1 thread).')
    cost = None
    if args.cost_steps > 0:
        seed = split_seeds(args.split, 1)[0]
        per_step, cpu, voxels = cost_run(seed, args.cost_steps, seg, args.segment_every,
                                         args.incremental)
        q = np.array_split(np.arange(len(voxels)), 4)
        print(f'\n| learned-mode segmentation, house {seed}, {len(voxels)} agent steps | '
              'voxels at end | incremental CPU (ms/step) | whole cloud, GOAL-style CPU '
              '(ms/step) | incremental wall | whole-cloud wall |\n|---|---|---|---|---|---|')
        cost = []
        for j, idx in enumerate(q):
            row = (int(voxels[idx[-1]]), 1e3 * cpu['incremental'][idx].mean(),
                   1e3 * cpu['full'][idx].mean(), 1e3 * per_step['incremental'][idx].mean(),
                   1e3 * per_step['full'][idx].mean())
            cost.append(row)
            print(f'| steps {idx[0] + 1}-{idx[-1] + 1} | {row[0]} | ' +
                  ' | '.join(f'{v:.1f}' for v in row[1:]) + ' |')
        tot = [1e3 * d[m].mean() for d in (cpu, per_step) for m in ('incremental', 'full')]
        print('| **all steps** | | ' + ' | '.join(f'**{v:.1f}**' for v in tot) + ' |')
        load = os.getloadavg()
        print(f'\n(load average after the cost run {load[0]:.1f} / {load[1]:.1f} / {load[2]:.1f} '
              'on 2 cores: other jobs shared the machine, so times are upper bounds)')
    if args.json:
        from goal_core.atomic import atomic_write_json
        atomic_write_json(args.json, {
            'fps': f.mean(0).tolist(), 'latency_s': lat, 'voxel_miou': [m_u, m_b],
            'voxel_iou_unet': iu.as_dict(LABEL_NAMES), 'voxel_iou_perframe': ib.as_dict(LABEL_NAMES),
            'voxel_iou_incremental': ii.as_dict(LABEL_NAMES), 'voxel_miou_incremental': m_i,
            'incremental_ms_per_step': float(np.mean(inc_ms)), 'cost_by_quarter': cost,
            'map_iou': {n: v for n, v in summary.items()}, 'map_object_mean': mo,
            'rule_confirmed_map_object_mean': {
                'learned': object_mean(learned_rule), 'per-frame': object_mean(perframe_rule),
                'clean labels': object_mean(gt_rule)},
            'map_object_mean_by_projection': [
                {'confidence': c, 'min_points': k, 'source': name, 'object_mean': object_mean(v)}
                for (c, k, name), v in sorted(sweep.items())]})
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
