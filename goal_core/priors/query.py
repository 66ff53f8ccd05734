"""Build distance/confidence matrices by asking an LLM (paper appendix D).

One chat request per *central object* with the paper's hierarchical prompt (role,
placement, room proximity, functional relations, distance inference, then distance /
confidence / reasoning per object), asking for a JSON answer. Any OpenAI-compatible
``/chat/completions`` endpoint works (plain ``urllib``). Answers are parsed strictly:
bad JSON, unknown or missing objects, non-numeric or out-of-range values are re-asked
(only the missing pairs) up to ``retries`` times, and still-missing pairs raise
``PriorQueryError`` listing them -- nothing is silently set to zero. The two directions
of each pair are averaged into symmetric matrices (paper, appendix D).

The endpoint is not trusted: a request ends within ``timeout_s`` (a server that drips bytes
is cut off), the body is capped at ``MAX_BODY_BYTES``, a redirect is refused (so the key is
never sent to a host the user did not name), and every malformed answer (``null`` content,
booleans for numbers, deep nesting, megabytes of braces) is a re-ask or a
``PriorQueryError``, in time linear in the answer. With ``partial_path``, each central
object's answer is saved (atomically) as it arrives and a re-run asks only the rest.
"""

from __future__ import annotations

import http.client
import json
import logging
import math
import re
import time
import urllib.error
import urllib.request
from dataclasses import dataclass
from pathlib import Path
from typing import Callable, Dict, List, Optional, Sequence, Tuple

import numpy as np

from goal_core.atomic import atomic_write_json
from goal_core.priors.matrices import PriorMatrices

logger = logging.getLogger(__name__)

MAX_DISTANCE_M = 100.0
MAX_BODY_BYTES = 4 << 20          # a chat response larger than this is refused
MAX_ANSWER_CHARS = 1_000_000      # assistant text longer than this is not parsed
MAX_JSON_CANDIDATES = 32          # '{"' positions tried as the start of the answer object
PARTIAL_FORMAT = 'goal-prior-partial-v1'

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


class PartialAnswersError(PriorQueryError):
    """A saved-answers file that is unreadable or belongs to another query."""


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


class _RefuseRedirect(urllib.request.HTTPRedirectHandler):
    """Redirects are refused: urllib would forward ``Authorization`` to any host named."""

    def redirect_request(self, req, fp, code, msg, headers, newurl):
        raise PriorQueryError(f'{req.full_url}: HTTP {code} redirect to {newurl} refused (the '
                              'API key is never sent to another URL); give that URL directly '
                              'if you trust it')


_OPENER = urllib.request.build_opener(_RefuseRedirect)


def _read_body(resp, deadline: float, url: str) -> bytes:
    """The response body, at most ``MAX_BODY_BYTES``, read before ``deadline`` (monotonic)."""
    declared = resp.headers.get('Content-Length', '')
    if declared.isdigit() and int(declared) > MAX_BODY_BYTES:
        raise PriorQueryError(f'{url}: response larger than {MAX_BODY_BYTES} bytes '
                              f'(Content-Length {declared}); refused')
    chunks, size = [], 0
    while True:
        if time.monotonic() > deadline:
            raise TimeoutError(f'response not complete within the timeout ({size} bytes read)')
        chunk = resp.read1(65536)
        if not chunk:
            return b''.join(chunks)
        size += len(chunk)
        if size > MAX_BODY_BYTES:
            raise PriorQueryError(f'{url}: response larger than {MAX_BODY_BYTES} bytes; refused')
        chunks.append(chunk)


def _content(data) -> str:
    try:
        content = data['choices'][0]['message']['content']
    except (KeyError, IndexError, TypeError) as exc:
        raise ValueError(f'unexpected response layout (no choices[0].message.content: {exc!r})')
    if not isinstance(content, str):
        raise ValueError(f'message content is {type(content).__name__}, not text')
    return content


def chat(ep: Endpoint, messages: List[dict]) -> str:
    """POST one chat request; returns the assistant text. Retries on 429/5xx/network errors
    and malformed responses; each attempt ends within ``ep.timeout_s`` (plus one socket
    timeout at most)."""
    body = json.dumps({'model': ep.model, 'messages': messages,
                       'temperature': ep.temperature}).encode()
    headers = {'Content-Type': 'application/json'}
    if ep.api_key:
        headers['Authorization'] = f'Bearer {ep.api_key}'
    url = ep.completions_url()
    last = None
    for attempt in range(ep.http_retries + 1):
        req = urllib.request.Request(url, data=body, headers=headers)
        deadline = time.monotonic() + ep.timeout_s
        try:
            with _OPENER.open(req, timeout=ep.timeout_s) as resp:
                raw = _read_body(resp, deadline, url)
            return _content(json.loads(raw.decode('utf-8')))
        except urllib.error.HTTPError as exc:
            try:
                detail = exc.read(200)
            except Exception:  # noqa: BLE001 -- the error body is best effort
                detail = b''
            last = f'HTTP {exc.code}: {detail!r}'
            if exc.code not in (408, 429) and exc.code < 500:
                raise PriorQueryError(f'{url}: {last}') from None
        except (urllib.error.URLError, http.client.HTTPException, OSError) as exc:
            last = str(exc) or type(exc).__name__
        except (ValueError, RecursionError) as exc:   # bad JSON/UTF-8, missing or null content
            last = f'bad response: {exc}'
        logger.warning('chat request failed (%s); attempt %d/%d', last, attempt + 1,
                       ep.http_retries + 1)
        if attempt < ep.http_retries:
            time.sleep(ep.backoff_s * (2 ** attempt))
    raise PriorQueryError(f'{url}: giving up after {ep.http_retries + 1} attempts: {last}')


def _norm(name: str) -> str:
    return re.sub(r'[\s_\-]+', '_', str(name).strip().lower())


def parse_answer(text: str, central: str, wanted: Sequence[str]) -> Tuple[Dict[str, Tuple[float, float]], List[str]]:
    """Valid (distance_m, confidence) per wanted object name, plus a list of problems."""
    problems = []
    if not isinstance(text, str):
        return {}, [f'the answer is {type(text).__name__}, not text']
    if len(text) > MAX_ANSWER_CHARS:
        return {}, [f'answer of {len(text)} characters (more than {MAX_ANSWER_CHARS})']
    data, problem = _extract_object(text)
    if data is None:
        return {}, [problem]
    items = data.get('objects')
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
        d, c = _as_float(it.get('distance')), _as_float(it.get('confidence'))
        if d is None or c is None:
            problems.append(f'{central}-{name}: non-numeric distance/confidence')
            continue
        if not (np.isfinite(d) and 0.0 <= d <= MAX_DISTANCE_M):
            problems.append(f'{central}-{name}: distance {d} out of [0, {MAX_DISTANCE_M}]')
        elif not (np.isfinite(c) and 0.0 <= c <= 1.0):
            problems.append(f'{central}-{name}: confidence {c} out of [0, 1]')
        else:
            out[name] = (d, c)
    return out, problems


def _as_float(v) -> Optional[float]:
    """A JSON number (or numeric string) as float; ``None`` for booleans, null and text."""
    if isinstance(v, bool) or v is None:
        return None
    if isinstance(v, str):
        v = v.strip()
        if len(v) > 32:
            return None
    try:
        return float(v)
    except (TypeError, ValueError, OverflowError):
        return None


def _extract_object(text: str):
    """The first JSON object in ``text`` that has an ``objects`` list, else the first object
    at all; ``(dict or None, problem)``. Linear in ``len(text)``: only positions of ``{"`` are
    tried (at most ``MAX_JSON_CANDIDATES``), each by one ``raw_decode``."""
    decoder = json.JSONDecoder()
    first, problem = None, 'no JSON object in the answer'
    for k, m in enumerate(re.finditer(r'\{\s*"', text)):
        if k >= MAX_JSON_CANDIDATES:
            break
        try:
            obj, _ = decoder.raw_decode(text, m.start())
        except json.JSONDecodeError as exc:
            problem = f'bad JSON: {exc}'
            continue
        except RecursionError:
            problem = 'bad JSON: nested too deeply'
            continue
        if isinstance(obj, dict):
            if isinstance(obj.get('objects'), list):
                return obj, ''
            first = first if first is not None else obj
    return (first, '') if first is not None else (None, problem)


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
                chat_fn: Callable = chat, progress: Optional[Callable] = None,
                partial_path=None) -> PriorMatrices:
    """Symmetric matrices for ``categories`` (one request per central object, plus retries).

    ``partial_path``: a JSON file where each central object's answers are saved as they
    arrive; answers already there (from an earlier, failed run of the same query) are not
    asked again. The caller removes it once the prior is saved.
    """
    cats = list(categories)
    if len(set(cats)) != len(cats) or len(cats) < 2:
        raise ValueError(f'need at least two distinct categories, got {cats}')
    k = len(cats)
    saved = load_partial(partial_path, cats, ep) if partial_path else {}
    if saved:
        logger.info('resuming: %d of %d central objects already answered (%s)', len(saved), k,
                    partial_path)
    dist, conf = np.zeros((k, k)), np.ones((k, k))
    it = progress(cats, desc='prior query') if progress else cats
    for i, central in enumerate(it):
        ans = saved.get(central)
        if ans is None:
            ans = query_central(ep, cats, central, retries, chat_fn)
            saved[central] = ans
            if partial_path:
                _save_partial(partial_path, cats, ep, saved)
        for j, other in enumerate(cats):
            if j != i:
                dist[i, j], conf[i, j] = ans[other]
    dist, conf = (dist + dist.T) / 2.0, (conf + conf.T) / 2.0
    np.fill_diagonal(dist, 0.0)
    np.fill_diagonal(conf, 1.0)
    return PriorMatrices(tuple(cats), dist, conf, ep.model,
                         f'queried from {ep.model} at {ep.url} with the GOAL hierarchical prompt '
                         f'(appendix D); symmetrised by averaging both directions')


def _save_partial(path, cats: List[str], ep: Endpoint, answers: Dict) -> None:
    atomic_write_json(path, {'format': PARTIAL_FORMAT, 'categories': cats, 'model': ep.model,
                             'url': ep.url,
                             'answers': {c: {o: list(v) for o, v in a.items()}
                                         for c, a in answers.items()}})


def load_partial(path, cats: Sequence[str], ep: Endpoint) -> Dict[str, Dict[str, Tuple]]:
    """Answers saved by an earlier run of the same query (``{}`` if ``path`` is absent).

    Raises ``PartialAnswersError`` for a file that is not ours or belongs to another query."""
    path = Path(path)
    if not path.exists():
        return {}
    try:
        doc = json.loads(path.read_text())
    except (OSError, ValueError, RecursionError) as exc:
        raise PartialAnswersError(f'{path}: unreadable saved answers ({exc}); delete it to '
                              'start over') from None
    if not isinstance(doc, dict) or doc.get('format') != PARTIAL_FORMAT:
        raise PartialAnswersError(f'{path}: not a {PARTIAL_FORMAT} file; delete it to start over')
    if doc.get('categories') != list(cats) or doc.get('model') != ep.model:
        raise PartialAnswersError(f'{path} holds answers for another query (model '
                              f'{doc.get("model")!r}, categories {doc.get("categories")}); '
                              'delete it or choose another --out')
    out = {}
    answers = doc.get('answers')
    for central, ans in (answers.items() if isinstance(answers, dict) else ()):
        others = [c for c in cats if c != central]
        ok = central in cats and isinstance(ans, dict) and sorted(ans) == sorted(others)
        vals = {}
        for o in others if ok else ():
            v = ans[o]
            d, c = ((_as_float(v[0]), _as_float(v[1])) if isinstance(v, list) and len(v) == 2
                    else (None, None))
            if d is None or c is None or not (math.isfinite(d) and 0 <= d <= MAX_DISTANCE_M
                                              and math.isfinite(c) and 0 <= c <= 1):
                ok = False
                break
            vals[o] = (d, c)
        if not ok:
            raise PartialAnswersError(f'{path}: saved answers for {central!r} are malformed; '
                                  'delete the file to start over')
        out[central] = vals
    return out
