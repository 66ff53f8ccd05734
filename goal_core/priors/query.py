"""Build distance/confidence matrices by asking an LLM (paper appendix D).

One chat request per *central object* with the paper's hierarchical prompt (role,
placement, room proximity, functional relations, distance inference, then distance /
confidence / reasoning per object), asking for a JSON answer. Any OpenAI-compatible
``/chat/completions`` endpoint works (plain ``urllib``). Answers are parsed strictly:
bad JSON, unknown or missing objects, non-numeric or out-of-range values are re-asked
(only the missing pairs) up to ``retries`` times, and still-missing pairs raise
``PriorQueryError`` listing them -- nothing is silently set to zero. The two directions
of each pair are averaged into symmetric matrices (paper, appendix D).
"""

from __future__ import annotations

import json
import logging
import re
import time
import urllib.error
import urllib.request
from dataclasses import dataclass
from typing import Callable, Dict, List, Optional, Sequence, Tuple

import numpy as np

from goal_core.priors.matrices import PriorMatrices

logger = logging.getLogger(__name__)

MAX_DISTANCE_M = 100.0

SYSTEM_PROMPT = (
    'You are an expert in indoor scene layouts, with strong reasoning skills regarding object '
    'co-occurrence. Your task is to infer the typical distances between different object types '
    'in indoor environments, considering both object placement patterns and functional '
    'relationships. Output your answers in a clear, structured format with a confidence level '
    'that reflects the uncertainty of each estimate.')

USER_TEMPLATE = """In indoor scenes, object layouts typically follow certain patterns; for example, chairs are usually placed around a table but are unlikely to be near a toilet. Suppose you are analyzing a large-scale indoor scene (e.g., a house with multiple rooms such as living rooms, bedrooms, bathrooms, etc.). Given the following list of objects: [{objects}] and a specific central object in it, your tasks are as follows, step-by-step:
1. Inferring Object Placement: Determine where each object is typically placed in the scene based on common indoor layouts. For example: Toilet -> bathroom.
2. Room Proximity: Identify the typical rooms surrounding the room where the central object is placed. For instance: Chairs (living room) -> nearby: kitchen, hallway; Bed (bedroom) -> nearby: bathroom, closet.
3. Functional Relationships: Consider the functional relationships between the central object and other objects: Chair & table: strong (dining/study areas); Chair & toilet: weak (different functional zones).
4. Distance Inference: Based on the inferred scene layout and functional relationships, estimate the typical distance between the central object and other objects. For example, if the central object is 'chair', then: table to chair: close (functional pair); chair to closet: relatively farther away (possibly the same room but with weak functional relationship); chair to toilet: large distance (different functional zones).
5. Provide Distance and Confidence: Given central object = {central}, for each object provide:
- Distance: continuous float value in meters
- Confidence: score between 0 (uncertain) and 1 (certain)
- Reasoning: A brief explanation of how the distance and confidence were determined, considering the room layout and common object placements.
{ask}
Reply with one JSON object only, of the form {{"central_object": "{central}", "objects": [{{"name": "<object>", "distance": <meters>, "confidence": <0..1>, "reasoning": "<text>"}}, ...]}}."""


class PriorQueryError(RuntimeError):
    """The endpoint failed, or some pairs never got a valid answer (they are listed)."""


@dataclass
class Endpoint:
    url: str                 # base URL, e.g. https://api.openai.com/v1 (or the full .../chat/completions)
    model: str
    api_key: str = ''
    timeout_s: float = 120.0
    temperature: float = 0.2
    http_retries: int = 3
    backoff_s: float = 2.0

    def completions_url(self) -> str:
        u = self.url.rstrip('/')
        return u if u.endswith('/chat/completions') else u + '/chat/completions'


def chat(ep: Endpoint, messages: List[dict]) -> str:
    """POST one chat request; returns the assistant text. Retries on 429/5xx/network errors."""
    body = json.dumps({'model': ep.model, 'messages': messages,
                       'temperature': ep.temperature}).encode()
    headers = {'Content-Type': 'application/json'}
    if ep.api_key:
        headers['Authorization'] = f'Bearer {ep.api_key}'
    last = None
    for attempt in range(ep.http_retries + 1):
        req = urllib.request.Request(ep.completions_url(), data=body, headers=headers)
        try:
            with urllib.request.urlopen(req, timeout=ep.timeout_s) as resp:
                data = json.loads(resp.read().decode('utf-8'))
            return data['choices'][0]['message']['content']
        except urllib.error.HTTPError as exc:
            last = f'HTTP {exc.code}: {exc.read()[:200]!r}'
            if exc.code not in (408, 429) and exc.code < 500:
                raise PriorQueryError(f'{ep.completions_url()}: {last}') from exc
        except (urllib.error.URLError, TimeoutError, ConnectionError) as exc:
            last = str(exc)
        except (KeyError, IndexError, TypeError, json.JSONDecodeError) as exc:
            last = f'unexpected response layout ({exc})'
        logger.warning('chat request failed (%s); attempt %d/%d', last, attempt + 1,
                       ep.http_retries + 1)
        time.sleep(ep.backoff_s * (2 ** attempt))
    raise PriorQueryError(f'{ep.completions_url()}: giving up after {ep.http_retries + 1} '
                          f'attempts: {last}')


def _norm(name: str) -> str:
    return re.sub(r'[\s_\-]+', '_', str(name).strip().lower())


def parse_answer(text: str, central: str, wanted: Sequence[str]) -> Tuple[Dict[str, Tuple[float, float]], List[str]]:
    """Valid (distance_m, confidence) per wanted object name, plus a list of problems."""
    problems = []
    m = re.search(r'\{.*\}', text, re.S)
    if not m:
        return {}, ['no JSON object in the answer']
    try:
        data = json.loads(m.group(0))
    except json.JSONDecodeError as exc:
        return {}, [f'bad JSON: {exc}']
    items = data.get('objects') if isinstance(data, dict) else None
    if not isinstance(items, list):
        return {}, ['JSON has no "objects" list']
    lookup = {_norm(w): w for w in wanted}
    out = {}
    for it in items:
        if not isinstance(it, dict):
            continue
        name = lookup.get(_norm(it.get('name', '')))
        if name is None:
            continue
        try:
            d, c = float(it.get('distance')), float(it.get('confidence'))
        except (TypeError, ValueError):
            problems.append(f'{central}-{name}: non-numeric distance/confidence')
            continue
        if not (np.isfinite(d) and 0.0 <= d <= MAX_DISTANCE_M):
            problems.append(f'{central}-{name}: distance {d} out of [0, {MAX_DISTANCE_M}]')
        elif not (np.isfinite(c) and 0.0 <= c <= 1.0):
            problems.append(f'{central}-{name}: confidence {c} out of [0, 1]')
        else:
            out[name] = (d, c)
    return out, problems


def query_central(ep: Endpoint, categories: Sequence[str], central: str, retries: int = 3,
                  chat_fn: Callable = chat) -> Dict[str, Tuple[float, float]]:
    """All (distance, confidence) from ``central`` to every other category."""
    others = [c for c in categories if c != central]
    got: Dict[str, Tuple[float, float]] = {}
    problems: List[str] = []
    for attempt in range(retries + 1):
        missing = [c for c in others if c not in got]
        if not missing:
            break
        ask = '' if attempt == 0 else (
            f'Answer for these objects only: [{", ".join(missing)}].')
        user = USER_TEMPLATE.format(objects=', '.join(categories), central=central, ask=ask)
        text = chat_fn(ep, [{'role': 'system', 'content': SYSTEM_PROMPT},
                            {'role': 'user', 'content': user}])
        ans, problems = parse_answer(text, central, missing)
        got.update(ans)
        if problems:
            logger.warning('central %s, attempt %d: %s', central, attempt + 1, '; '.join(problems))
    missing = [c for c in others if c not in got]
    if missing:
        raise PriorQueryError(f'central object {central!r}: no valid answer after {retries + 1} '
                              f'attempts for {", ".join(missing)} (last problems: '
                              f'{"; ".join(problems) or "objects missing from the answer"})')
    return got


def query_prior(ep: Endpoint, categories: Sequence[str], retries: int = 3,
                chat_fn: Callable = chat, progress: Optional[Callable] = None) -> PriorMatrices:
    """Symmetric matrices for ``categories`` (one request per central object, plus retries)."""
    cats = list(categories)
    if len(set(cats)) != len(cats) or len(cats) < 2:
        raise ValueError(f'need at least two distinct categories, got {cats}')
    k = len(cats)
    dist, conf = np.zeros((k, k)), np.ones((k, k))
    it = progress(cats, desc='prior query') if progress else cats
    for i, central in enumerate(it):
        ans = query_central(ep, cats, central, retries, chat_fn)
        for j, other in enumerate(cats):
            if j != i:
                dist[i, j], conf[i, j] = ans[other]
    dist, conf = (dist + dist.T) / 2.0, (conf + conf.T) / 2.0
    np.fill_diagonal(dist, 0.0)
    np.fill_diagonal(conf, 1.0)
    return PriorMatrices(tuple(cats), dist, conf, ep.model,
                         f'queried from {ep.model} at {ep.url} with the GOAL hierarchical prompt '
                         f'(appendix D); symmetrised by averaging both directions')
