"""`goal prior show|query`: look at an LLM prior, or build one from any chat endpoint.

``goal prior show chatgpt`` (or a JSON path) prints the matrices (``--png`` draws them).
``goal prior query --categories chair,table,bed --out my_prior.json`` asks an
OpenAI-compatible endpoint (``--url``/``--model``/``--api-key`` or the environment
variables ``GOAL_LLM_URL``, ``GOAL_LLM_MODEL``, ``GOAL_LLM_API_KEY``; ``OPENAI_BASE_URL``,
``OPENAI_MODEL``, ``OPENAI_API_KEY`` are read as fall-backs). Answers are saved to
``OUT.partial.json`` as they arrive; after a failure, the same command resumes from them.
"""

from __future__ import annotations

import os
from pathlib import Path


def register(subparsers) -> None:
    p = subparsers.add_parser('prior', help='show or query LLM spatial priors')
    sub = p.add_subparsers(dest='prior_command', metavar='ACTION')
    p.set_defaults(func=lambda args: (p.print_help(), 2)[1])

    s = sub.add_parser('show', help='print (and plot) a distance/confidence prior')
    s.add_argument('prior', nargs='?', default='chatgpt', help='chatgpt|deepseek|chatglm or a JSON')
    s.add_argument('--category-set', default='mp3d21')
    s.add_argument('--png', help='write a picture (distance upper triangle, confidence lower)')
    s.set_defaults(func=run_show)

    q = sub.add_parser('query', help='build a prior by prompting an LLM (paper appendix D)')
    q.add_argument('--categories', help='comma-separated names (default: --category-set)')
    q.add_argument('--category-set', default='mp3d21')
    q.add_argument('--out', required=True, help='prior JSON to write (atomically)')
    q.add_argument('--url', default=None, help='OpenAI-compatible base URL ($GOAL_LLM_URL)')
    q.add_argument('--model', default=None, help='model name ($GOAL_LLM_MODEL)')
    q.add_argument('--api-key', default=None, help='API key ($GOAL_LLM_API_KEY)')
    q.add_argument('--retries', type=int, default=3, help='re-asks per central object')
    q.add_argument('--timeout', type=float, default=120.0, help='seconds per request')
    q.set_defaults(func=run_query)


def _env(*names):
    for n in names:
        if os.environ.get(n):
            return os.environ[n]
    return None


def run_show(args) -> int:
    from goal_core.priors.matrices import PriorFormatError, load_prior
    try:
        prior = load_prior(args.prior, args.category_set)
    except PriorFormatError as exc:
        raise SystemExit(f'goal prior show: {exc}')
    names = [n[:8] for n in prior.categories]
    print(f'{prior.llm}: {len(names)} categories; {prior.source}')
    for title, m, fmt in (('distance (m)', prior.distance_m, '{:5.2f}'),
                          ('confidence', prior.confidence, '{:5.2f}')):
        print(f'\n{title}\n{"":9}' + ' '.join(f'{n[:5]:>5}' for n in names))
        for n, row in zip(names, m):
            print(f'{n:9}' + ' '.join(fmt.format(v) for v in row))
    if args.png:
        _plot(prior, args.png)
        print(f'\nwrote {args.png}')
    return 0


def _plot(prior, path) -> None:
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    import numpy as np
    from goal_core.atomic import atomic_path
    k = len(prior.categories)
    upper = np.triu(np.ones((k, k), bool), 1)
    fig, ax = plt.subplots(figsize=(9, 8))
    d = np.ma.masked_where(~upper, prior.distance_m)
    c = np.ma.masked_where(upper | np.eye(k, dtype=bool), prior.confidence)
    im1 = ax.imshow(d, cmap='viridis_r')
    im2 = ax.imshow(c, cmap='magma')
    ax.set_xticks(range(k), prior.categories, rotation=90, fontsize=7)
    ax.set_yticks(range(k), prior.categories, fontsize=7)
    fig.colorbar(im1, ax=ax, fraction=0.04, label='distance m (upper)')
    fig.colorbar(im2, ax=ax, fraction=0.04, label='confidence (lower)')
    ax.set_title(f'LLM prior: {prior.llm}')
    fig.tight_layout()
    with atomic_path(path, suffix='.png') as tmp:
        fig.savefig(tmp, dpi=120)
    plt.close(fig)


def run_query(args) -> int:
    from goal_core.categories import get_category_set
    from goal_core.cli.common import progress
    from goal_core.priors.matrices import save_prior
    from goal_core.priors.query import (Endpoint, PartialAnswersError, PriorQueryError,
                                        query_prior)
    url = args.url or _env('GOAL_LLM_URL', 'OPENAI_BASE_URL')
    model = args.model or _env('GOAL_LLM_MODEL', 'OPENAI_MODEL')
    key = args.api_key or _env('GOAL_LLM_API_KEY', 'OPENAI_API_KEY') or ''
    if not url or not model:
        raise SystemExit('goal prior query: give --url and --model (or set GOAL_LLM_URL and '
                         'GOAL_LLM_MODEL)')
    cats = ([c.strip() for c in args.categories.split(',') if c.strip()] if args.categories
            else list(get_category_set(args.category_set).names))
    ep = Endpoint(url, model, key, timeout_s=args.timeout)
    partial = Path(f'{args.out}.partial.json')     # answers so far: a re-run resumes from it
    if partial.exists():
        print(f'resuming from the answers saved in {partial}')
    try:
        prior = query_prior(ep, cats, args.retries, progress=progress, partial_path=partial)
    except (PriorQueryError, ValueError) as exc:
        kept = (f' (answers so far kept in {partial}; rerun to resume)'
                if partial.exists() and not isinstance(exc, PartialAnswersError) else '')
        raise SystemExit(f'goal prior query: {exc}{kept}')
    save_prior(prior, args.out)
    partial.unlink(missing_ok=True)
    print(f'wrote {args.out} ({len(cats)} categories, {model})')
    return 0
