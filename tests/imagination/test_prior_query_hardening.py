"""`goal prior query` against hostile or broken endpoints (local servers on 127.0.0.1 only):
every bad answer is a clean PriorQueryError in bounded time, no key goes to a redirect
target, the body is size-limited, and answers saved as they arrive let a re-run resume."""

import json
import re
import subprocess
import sys
import threading
import time
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer

import pytest

from goal_core.priors.query import Endpoint, PriorQueryError, chat, parse_answer, query_prior

CATS = ['chair', 'table', 'toilet']


def _answer(central):
    objs = [{'name': o, 'distance': 1.0 + i, 'confidence': 0.5, 'reasoning': 'r'}
            for i, o in enumerate(c for c in CATS if c != central)]
    return json.dumps({'central_object': central, 'objects': objs})


class Handler(BaseHTTPRequestHandler):
    mode = 'good'          # set per test
    seen = []              # (path, Authorization header, central)
    target = ''            # redirect target
    fail_on = ()           # centrals answered with HTTP 400

    def log_message(self, *a):
        pass

    def _reply(self, payload: bytes, code=200, headers=()):
        self.send_response(code)
        for k, v in headers:
            self.send_header(k, v)
        self.send_header('Content-Length', str(len(payload)))
        self.end_headers()
        self.wfile.write(payload)

    def do_POST(self):
        n = int(self.headers.get('Content-Length') or 0)
        body = json.loads(self.rfile.read(n)) if n else {}
        user = body.get('messages', [{}])[-1].get('content', '') if body else ''
        m = re.search(r'Given central object = (\w+)', user)
        central = m.group(1) if m else ''
        Handler.seen.append((self.path, self.headers.get('Authorization'), central))
        mode = Handler.mode
        if mode == 'redirect':
            return self._reply(b'', 307, [('Location', Handler.target)])
        if mode == 'garbage':          # not HTTP at all
            self.wfile.write(b'SSH-2.0-OpenSSH_9.6\r\n\r\n')
            return
        if mode == 'null':
            return self._reply(json.dumps(
                {'choices': [{'message': {'role': 'assistant', 'content': None}}]}).encode())
        if mode == 'huge':
            text = _answer(central)[:-1] + ', "pad": "' + 'x' * (6 << 20) + '"}'
            return self._reply(json.dumps({'choices': [{'message': {'content': text}}]}).encode())
        if mode == 'drip':      # claims a large body, then sends a byte every 0.1 s (bounded)
            self.send_response(200)
            self.send_header('Content-Length', '100000')
            self.end_headers()
            for _ in range(150):
                try:
                    self.wfile.write(b' ')
                    self.wfile.flush()
                except OSError:
                    return
                time.sleep(0.1)
            return
        if central in Handler.fail_on:
            return self._reply(b'{"error": "quota"}', 400)
        self._reply(json.dumps({'choices': [{'message': {'content': _answer(central)}}]}).encode())

    do_GET = do_POST


class _QuietServer(ThreadingHTTPServer):
    """The client hanging up on a misbehaving handler is what these tests provoke: not
    an error worth a traceback in the log; anything else still is."""

    def handle_error(self, request, client_address):
        if not isinstance(sys.exc_info()[1], ConnectionError):
            super().handle_error(request, client_address)


def _serve():
    srv = _QuietServer(('127.0.0.1', 0), Handler)
    srv.daemon_threads = True
    th = threading.Thread(target=srv.serve_forever, daemon=True)
    th.start()
    return srv, f'http://127.0.0.1:{srv.server_address[1]}/v1'


@pytest.fixture
def servers():
    Handler.mode, Handler.seen, Handler.target, Handler.fail_on = 'good', [], '', ()
    made = []

    def make():
        srv, url = _serve()
        made.append(srv)
        return url
    yield make
    for srv in made:
        srv.shutdown()
        srv.server_close()


def _ep(url, **kw):
    kw.setdefault('backoff_s', 0.0)
    kw.setdefault('http_retries', 1)
    kw.setdefault('timeout_s', 5.0)
    return Endpoint(url, 'm', 'sk-secret', **kw)


def test_null_content_is_a_clean_error(servers):
    Handler.mode = 'null'
    with pytest.raises(PriorQueryError, match='content'):
        query_prior(_ep(servers()), CATS, retries=1)


def test_a_server_that_does_not_speak_http_is_a_clean_error(servers):
    Handler.mode = 'garbage'
    with pytest.raises(PriorQueryError, match='giving up after 2 attempts'):
        chat(_ep(servers()), [{'role': 'user', 'content': 'hi'}])


def test_redirect_target_never_gets_the_key(servers):
    other = servers()
    Handler.target = other + '/chat/completions'
    Handler.mode = 'redirect'
    first = servers()
    with pytest.raises(PriorQueryError, match='redirect'):
        chat(_ep(first), [{'role': 'user', 'content': 'hi'}])
    # only the first server was asked, and only it saw the key
    assert Handler.seen and all(auth == 'Bearer sk-secret' for _, auth, _ in Handler.seen)
    assert all(path == '/v1/chat/completions' for path, _, _ in Handler.seen)
    assert len(Handler.seen) == 1          # a refused redirect is not retried


def test_body_size_is_limited(servers):
    Handler.mode = 'huge'
    with pytest.raises(PriorQueryError, match='larger than'):
        chat(_ep(servers()), [{'role': 'user', 'content': 'Given central object = chair'}])


def test_a_dripping_server_ends_within_the_timeout(servers):
    Handler.mode = 'drip'
    url = servers()
    box = {}

    def go():
        try:
            chat(_ep(url, timeout_s=1.0, http_retries=1), [{'role': 'user', 'content': 'x'}])
        except PriorQueryError as exc:
            box['err'] = exc
    th = threading.Thread(target=go, daemon=True)
    t0 = time.monotonic()
    th.start()
    th.join(8.0)          # 2 attempts x 1 s, plus slack
    assert not th.is_alive(), 'chat() kept reading a server that never finishes'
    assert 'err' in box and time.monotonic() - t0 < 8.0


def test_booleans_and_null_are_not_numbers():
    ans, problems = parse_answer(json.dumps({'objects': [
        {'name': 'table', 'distance': 2.0, 'confidence': True},
        {'name': 'toilet', 'distance': None, 'confidence': 0.5},
        {'name': 'bed', 'distance': 1.0, 'confidence': 0.25}]}), 'chair',
        ['table', 'toilet', 'bed'])
    assert ans == {'bed': (1.0, 0.25)}
    assert len(problems) == 2 and all('non-numeric' in p for p in problems)


def test_deep_nesting_is_a_problem_not_a_crash():
    ans, problems = parse_answer('{"objects": ' + '[' * 200_000 + '}', 'chair', ['table'])
    assert ans == {} and problems


def test_brace_extraction_is_linear():
    """Half a million '{' took minutes with the old regex; run in a child so a regression
    fails this test instead of hanging the suite."""
    code = ('from goal_core.priors.query import parse_answer\n'
            'for text in ("{" * 500_000, "{" * 500_000 + "}", "x" + "{" * 250_000 + "}" * 2):\n'
            '    ans, problems = parse_answer(text, "a", ["b"])\n'
            '    assert ans == {} and problems, problems\n'
            'good = "{" * 1000 + \' ok {"objects": [{"name": "b", "distance": 1, '
            '"confidence": 0.5}]} trailing }\'\n'
            'print(parse_answer(good, "a", ["b"])[0])\n')
    r = subprocess.run([sys.executable, '-c', code], capture_output=True, text=True, timeout=60)
    assert r.returncode == 0, r.stderr
    assert "{'b': (1.0, 0.5)}" in r.stdout


def test_answers_are_saved_as_they_arrive_and_a_rerun_resumes(servers, tmp_path):
    url = servers()
    partial = tmp_path / 'p.json.partial.json'
    Handler.fail_on = ('toilet',)            # the third central object fails for good
    with pytest.raises(PriorQueryError, match='HTTP 400'):
        query_prior(_ep(url), CATS, retries=0, partial_path=partial)
    saved = json.loads(partial.read_text())
    assert sorted(saved['answers']) == ['chair', 'table']
    asked_first = [c for _, _, c in Handler.seen]
    assert asked_first == ['chair', 'table', 'toilet']
    Handler.fail_on, Handler.seen = (), []
    prior = query_prior(_ep(url), CATS, retries=0, partial_path=partial)
    assert [c for _, _, c in Handler.seen] == ['toilet']    # only the missing one is asked
    assert prior.distance_m[0, 1] == pytest.approx(1.0) and prior.confidence[0, 2] == 0.5
    # answers saved for another query are not mixed in
    with pytest.raises(PriorQueryError, match='another query'):
        query_prior(_ep(url), ['chair', 'bed'], retries=0, partial_path=partial)


def test_cli_resumes_and_removes_the_partial_file(servers, tmp_path, monkeypatch):
    import argparse
    from goal_core.cli.prior import run_query
    url = servers()
    out = tmp_path / 'p.json'
    args = argparse.Namespace(categories='chair,table,toilet', category_set='mp3d21',
                              out=str(out), url=url, model='m', api_key='k', retries=0,
                              timeout=5.0)
    Handler.fail_on = ('table',)
    with pytest.raises(SystemExit, match='HTTP 400'):
        run_query(args)
    partial = tmp_path / 'p.json.partial.json'
    assert partial.exists() and not out.exists()
    Handler.fail_on, Handler.seen = (), []
    assert run_query(args) == 0
    assert [c for _, _, c in Handler.seen] == ['table', 'toilet']
    assert out.exists() and not partial.exists()
