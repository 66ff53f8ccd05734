"""Tune the learned detection rule on VAL houses: false targets against targets found.

For each val house a ``random_trajectory`` is rendered and fed to the learned pipeline as
the agent and segmentation_node run it (sparse UNet, incremental passes every 5 frames,
``SemanticMapper.voxel_labels``) and to a ground-truth-label mapper on the same voxels.
Every rule setting (``--confidences`` x ``--sightings`` x ``--min-voxels``, 0.85 m band) is
then applied to the final labelled cloud, per (house, category):

* false target: the rule detects the category somewhere at least ``--false-m`` (2 m, the
  issue's false-stop distance) from every cell of that category in the house's true map
  (``full_semantic_map``): heading there and stopping would be a false stop;
* found: the category was detectable in the observed cloud (its true voxels pass the
  ground-truth rule) and the rule detects it within ``--found-m`` of such a cell.

Prints one table row per setting: false-target rate over the (house, category) pairs with
any detection, found rate over the detectable pairs; with ``--per-category`` also both per
target category, and what the UNet labels the true voxels of each category (in the band) as.
Never run on test seeds.

Usage: ``.venv/bin/python benchmarks/detection_rule.py --houses 4 --steps 100``
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np

from goal_core.world.shapes import OBJECT_STYLES


def parse_args():
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument('--houses', type=int, default=4)
    p.add_argument('--offset', type=int, default=0, help='first val seed offset')
    p.add_argument('--steps', type=int, default=100)
    p.add_argument('--confidences', default='0.0,0.2,0.3,0.4,0.5,0.6,0.7')
    p.add_argument('--sightings', default='1,3,5')
    p.add_argument('--min-voxels', default='5', help='min_points_per_cell values')
    p.add_argument('--checkpoint', default=None,
                   help='segmentation weights (default: the shipped file)')
    p.add_argument('--cache', default=None,
                   help='folder: keep each house\'s labelled clouds there (npz) and reuse them')
    p.add_argument('--false-m', type=float, default=2.0)
    p.add_argument('--found-m', type=float, default=1.0)
    p.add_argument('--json', default=None, help='also write the per-house numbers here')
    p.add_argument('--per-category', action='store_true',
                   help='also print the tables per target category')
    p.add_argument('--segmentation', default='incremental', choices=('incremental', 'full'),
                   help="SemanticMapperConfig.segmentation of the learned pipeline")
    p.add_argument('--incremental', action='append', default=[], metavar='KEY=VALUE',
                   help='override an IncrementalConfig field (repeatable), e.g. context_m=1.0')
    p.add_argument('--object-style', default='box', choices=OBJECT_STYLES,
                   help="how the houses' objects are drawn (HouseConfig.object_style)")
    return p.parse_args()


def mapper_config(args):
    """The learned pipeline's SemanticMapperConfig with ``--segmentation``/``--incremental``."""
    from goal_core.perception.incremental import IncrementalConfig
    from goal_core.perception.semantic_mapper import SemanticMapperConfig
    try:
        inc = IncrementalConfig.from_strings(args.incremental)
    except ValueError as e:
        raise SystemExit(f'--incremental: {e}')
    return SemanticMapperConfig(segment_every=10 ** 9, segmentation=args.segmentation,
                                incremental=inc)


def cache_tag(args) -> str:
    """Cache-file suffix naming the learned pipeline's settings where they differ from the
    first incremental passes (``IncrementalConfig.changed_settings``); '' for those."""
    cfg = mapper_config(args)
    parts = ([] if cfg.segmentation == 'incremental' else [cfg.segmentation])
    parts += [f'{k}{v}' for k, v in cfg.incremental.changed_settings().items()]
    if args.object_style != 'box':
        parts.append(f'objects{args.object_style}')
    return ''.join('-' + p for p in parts)


def observe_house(seed: int, n_steps: int, seg, config=None, object_style: str = 'box'):
    """(learned VoxelLabels, truth VoxelLabels, true SemanticMap) of one trajectory;
    ``config``: the learned pipeline's SemanticMapperConfig (default: incremental passes);
    ``object_style``: ``HouseConfig.object_style`` of the house."""
    from goal_core.perception.semantic_mapper import SemanticMapper, SemanticMapperConfig
    from goal_core.world.house import generate_house
    from goal_core.world.maps import full_semantic_map
    from goal_core.world.render import Renderer
    from goal_core.world.config import HouseConfig
    from goal_core.world.trajectories import random_trajectory
    scene = generate_house(seed, HouseConfig(object_style=object_style))
    gt = full_semantic_map(scene)
    renderer = Renderer(scene)
    poses = random_trajectory(scene, n_steps, np.random.default_rng([seed, 97]), gt=gt)
    learned = SemanticMapper(seg, config or SemanticMapperConfig(segment_every=10 ** 9))
    truth = SemanticMapper(None, SemanticMapperConfig())
    for pose in poses:
        f = renderer.render_base(pose)
        learned.integrate(f.rgb, f.depth_m, f.intrinsics, f.T_map_optical)
        truth.integrate(f.rgb, f.depth_m, f.intrinsics, f.T_map_optical, labels=f.labels)
        k = learned.mapper.frame_index
        if k == 1 or k % 5 == 0:                    # the LearnedMapper's cadence
            learned.segment()
    return learned.voxel_labels(), truth.voxel_labels(), gt.semantic


def cached_house(seed: int, args, seg):
    """``observe_house``, kept in ``args.cache/<seed>-<steps>.npz`` when given (arrays only)."""
    from pathlib import Path
    from goal_core.atomic import atomic_write_bytes
    from goal_core.categories import get_category_set
    from goal_core.maps import MapGeometry, SemanticMap
    from goal_core.perception.semantic_mapper import VoxelLabels
    path = (Path(args.cache) / f'{seed}-{args.steps}{cache_tag(args)}.npz'
            if args.cache else None)
    if path is not None and path.exists():
        z = np.load(path, allow_pickle=False)
        vox = {}
        for who in ('learned', 'truth'):
            n = len(z[f'{who}_labels'])
            vox[who] = VoxelLabels(z[f'{who}_points'], z[f'{who}_labels'], z[f'{who}_conf'],
                                   np.zeros(n, np.uint16), z[f'{who}_frames'],
                                   np.zeros(n, np.int64), np.zeros(n, np.int64))
        g = z['geometry']
        geo = MapGeometry(int(g[0]), int(g[1]), (float(g[2]), float(g[3])), float(g[4]))
        return vox['learned'], vox['truth'], SemanticMap(z['true_map'], geo, get_category_set())
    learned, truth, true_map = observe_house(seed, args.steps, seg, mapper_config(args),
                                             args.object_style)
    if path is not None:
        import io
        path.parent.mkdir(parents=True, exist_ok=True)
        g = true_map.geometry
        buf = io.BytesIO()
        np.savez_compressed(buf, true_map=true_map.data, geometry=np.array(
            [g.height, g.width, g.origin_xy_m[0], g.origin_xy_m[1], g.resolution_m]),
            **{f'{w}_{k}': getattr(v, a) for w, v in (('learned', learned), ('truth', truth))
               for k, a in (('points', 'points'), ('labels', 'labels'),
                            ('conf', 'confidence'), ('frames', 'frames_seen'))})
        atomic_write_bytes(path, buf.getvalue())
    return learned, truth, true_map


def _cells_xy(mask, geometry):
    rr, cc = np.nonzero(mask)
    x, y = geometry.cell_to_world(rr, cc)
    return np.stack([np.asarray(x), np.asarray(y)], 1)


def _min_dist(a, b):
    if len(a) == 0 or len(b) == 0:
        return np.full(len(a), np.inf)
    from scipy.spatial import cKDTree
    return cKDTree(b).query(a)[0]


def score_house(learned, truth, true_map, settings, false_m, found_m, per_category=None):
    """{setting: (n_false, n_detected_pairs, n_found, n_detectable)} for one house; the same
    four counts per (setting, category name) are added into ``per_category`` when given."""
    from goal_core.agent.detection import DetectionConfig, detect_voxel_cells
    from goal_core.categories import get_category_set
    from goal_core.perception.projection import category_index, map_geometry_for
    cats = get_category_set()
    geo = map_geometry_for(np.concatenate([learned.points, truth.points]), None, 1.0)
    # the truth voxels' labels are render ids: 0..K-1 are the categories of the set
    t_cat = np.where((truth.labels >= 0) & (truth.labels < len(cats)), truth.labels, -1)
    detectable = detect_voxel_cells(truth.points, t_cat, np.ones(len(t_cat)),
                                    np.full(len(t_cat), 99), geo, len(cats),
                                    DetectionConfig()).mask()
    l_cat = category_index(learned.labels, cats)
    out = {}
    for conf, k, m in settings:
        cfg = DetectionConfig(min_confidence=conf, min_sightings=k, window_frames=k,
                              min_points_per_cell=m)
        det = detect_voxel_cells(learned.points, l_cat, learned.confidence, learned.frames_seen,
                                 geo, len(cats), cfg).mask()
        total = np.zeros(4, np.int64)
        for c, name in enumerate(cats.names):
            mine = _cells_xy(det[c], geo)
            real = _cells_xy(true_map.category(name) > 0.5, true_map.geometry)
            seen = _cells_xy(detectable[c], geo)
            one = np.zeros(4, np.int64)
            if len(mine):
                one[1] = 1
                one[0] = bool((_min_dist(mine, real) >= false_m).any())
            if len(seen):
                one[3] = 1
                one[2] = bool(len(mine) and (_min_dist(seen, mine) <= found_m).any())
            total += one
            if per_category is not None:
                per_category.setdefault(((conf, k, m), name), np.zeros(4, np.int64))[:] += one
        out[(conf, k, m)] = tuple(int(v) for v in total)
    return out


def band_label_counts(learned, truth, counts: dict) -> None:
    """Add, per category of the set, what the learned pipeline labels its true voxels in the
    detection band as: ``counts[name]`` = Counter of label names (plus the keys ' voxels'
    and ' rule': voxels of the category, and those labelled right that pass the shipped
    rule's confidence and sightings, ``LEARNED_DETECTION``)."""
    from collections import Counter
    from goal_core.agent.detection import LEARNED_DETECTION, DetectionConfig, in_height_band
    from goal_core.categories import get_category_set
    from goal_core.perception.labels import LABEL_NAMES
    from goal_core.perception.projection import category_index
    cats = get_category_set()
    band = in_height_band(learned.points[:, 2], DetectionConfig())
    l_cat = category_index(learned.labels, cats)
    for c, name in enumerate(cats.names):
        mask = (truth.labels == c) & band
        if not mask.any():
            continue
        tally = counts.setdefault(name, Counter())
        tally[' voxels'] += int(mask.sum())
        tally[' rule'] += int(np.count_nonzero((l_cat[mask] == c)
                                               & (learned.confidence[mask]
                                                  >= LEARNED_DETECTION.min_confidence)
                                               & (learned.frames_seen[mask]
                                                  >= LEARNED_DETECTION.min_sightings)))
        lab = learned.labels[mask]
        for v, n in zip(*np.unique(lab, return_counts=True)):
            tally[LABEL_NAMES[v] if v >= 0 else 'unlabelled'] += int(n)


def print_per_category(settings, per_category: dict, labels: dict) -> None:
    """The ``--per-category`` tables (markdown)."""
    print('\nPer target category: false-target pairs / pairs with a detection, found / '
          'detectable, for each setting (min voxels / confidence / sightings):\n')
    print('| category | ' + ' | '.join(f'{m} / {c:g} / {k}' for c, k, m in settings) + ' |')
    print('|---|' + '---|' * len(settings))
    for name in sorted({n for _, n in per_category}):
        cells = [per_category[(s, name)] for s in settings]
        print(f'| {name} | ' + ' | '.join(f'{a}/{b}, {c}/{d}' for a, b, c, d in cells) + ' |')
    print('\nWhat the learned pipeline labels the true voxels of each category (0-0.85 m band) '
          'as; "rule": labelled right with the shipped rule\'s confidence and sightings:\n')
    print('| category | voxels | labelled right | rule | most frequent labels |')
    print('|---|---:|---:|---:|---|')
    for name, tally in sorted(labels.items(), key=lambda x: x[1][' rule'] / x[1][' voxels']):
        n = tally[' voxels']
        top = [(k, v) for k, v in tally.most_common() if not k.startswith(' ')][:3]
        print(f'| {name} | {n} | {tally[name] / n:.0%} | {tally[" rule"] / n:.0%} | '
              + ', '.join(f'{k} {v / n:.0%}' for k, v in top) + ' |')


def main() -> int:
    args = parse_args()
    from goal_core.threads import limit_threads
    limit_threads(1)
    from goal_core.perception.segmenter import Segmenter
    from goal_core.seeds import split_seeds
    seg = Segmenter.from_checkpoint(args.checkpoint)
    settings = [(float(c), int(k), int(m)) for m in args.min_voxels.split(',')
                for c in args.confidences.split(',') for k in args.sightings.split(',')]
    totals = {s: np.zeros(4, np.int64) for s in settings}
    per_house, per_category, labels = {}, {}, {}
    t0 = time.time()
    for seed in split_seeds('val', args.houses, args.offset):
        learned, truth, true_map = cached_house(seed, args, seg)
        res = score_house(learned, truth, true_map, settings, args.false_m, args.found_m,
                          per_category)
        band_label_counts(learned, truth, labels)
        per_house[seed] = {f'{c}/{k}/{m}': v for (c, k, m), v in res.items()}
        for s, v in res.items():
            totals[s] += v
        print(f'val house {seed}: {len(learned)} voxels ({time.time() - t0:.0f} s)', flush=True)
    print(f'\n{args.houses} val houses, {args.steps}-step random trajectories; '
          f'0.85 m band; false = detected >= {args.false_m} m from every true cell of the '
          f'category; found = within {args.found_m} m of a detectable true cell\n')
    print('| min_points_per_cell | min_confidence | min_sightings | false-target pairs | '
          'found / detectable |')
    print('|---:|---:|---:|---:|---:|')
    for (c, k, m), (nf, npair, nfound, ndet) in totals.items():
        print(f'| {m} | {c:g} | {k} | {nf}/{npair} ({100 * nf / max(npair, 1):.0f} %) | '
              f'{nfound}/{ndet} ({100 * nfound / max(ndet, 1):.0f} %) |')
    if args.per_category:
        print_per_category(settings, per_category, labels)
    if args.json:
        with open(args.json, 'w') as fh:
            json.dump(per_house, fh, indent=1)
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
