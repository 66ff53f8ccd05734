"""`goal prior query` against a local OpenAI-compatible server that the test starts."""

import json
import re
import threading
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer

import numpy as np
import pytest

from goal_core.priors.matrices import load_prior_file
from goal_core.priors.query import (Endpoint, PriorQueryError, USER_TEMPLATE, parse_answer,
                                    query_prior)

CATS = ['chair', 'table', 'toilet']
# what the fake LLM answers for (central, other); deliberately asymmetric
TRUTH = {('chair', 'table'): (0.5, 0.9), ('table', 'chair'): (0.7, 0.8),
         ('chair', 'toilet'): (6.0, 0.3), ('toilet', 'chair'): (5.0, 0.4),
         ('table', 'toilet'): (5.5, 0.2), ('toilet', 'table'): (4.5, 0.3)}


class FakeLLM(BaseHTTPRequestHandler):
    script = {}      # central -> list of answer styles, consumed per request
    requests = []

    def log_message(self, *a):
        pass

    def do_POST(self):
        body = json.loads(self.rfile.read(int(self.headers['Content-Length'])))
        FakeLLM.requests.append((self.headers.get('Authorization'), body))
        user = body['messages'][-1]['content']
        central = re.search(r'Given central object = (\w+)', user).group(1)
        styles = FakeLLM.script.get(central, [])
        style = styles.pop(0) if styles else 'good'
        objs = [{'name': o, 'distance': TRUTH[(central, o)][0],
                 'confidence': TRUTH[(central, o)][1], 'reasoning': 'because'}
                for o in CATS if o != central]
        if style == 'bad_json':
            text = 'Sure! {"objects": [ {"name": "chair", '
        elif style == 'missing':
            text = json.dumps({'central_object': central, 'objects': objs[:1]})
        elif style == 'out_of_range':
            objs[0]['confidence'] = 1.7
            text = json.dumps({'central_object': central, 'objects': objs})
        else:
            text = 'Here you are:\n```json\n' + json.dumps({'central_object': central,
                                                          'objects': objs}) + '\n```'
        out = json.dumps({'choices': [{'message': {'role': 'assistant', 'content': text}}]})
        self.send_response(200)
        self.send_header('Content-Type', 'application/json')
        self.end_headers()
        self.wfile.write(out.encode())


@pytest.fixture
def server():
    FakeLLM.script, FakeLLM.requests = {}, []
    srv = ThreadingHTTPServer(('127.0.0.1', 0), FakeLLM)
    th = threading.Thread(target=srv.serve_forever, daemon=True)
    th.start()
    yield f'http://127.0.0.1:{srv.server_address[1]}/v1'
    srv.shutdown()
    srv.server_close()


def test_symmetric_average_with_retries(server):
    FakeLLM.script = {'chair': ['bad_json'], 'table': ['missing'], 'toilet': ['out_of_range']}
    prior = query_prior(Endpoint(server, 'fake-model', 'sk-test', backoff_s=0.0), CATS)
    assert np.allclose(prior.distance_m, prior.distance_m.T)
    assert prior.distance_m[0, 1] == pytest.approx(0.6) and prior.confidence[0, 1] == pytest.approx(0.85)
    assert prior.distance_m[0, 2] == pytest.approx(5.5) and prior.confidence[1, 2] == pytest.approx(0.25)
    assert np.all(np.diag(prior.distance_m) == 0) and np.all(np.diag(prior.confidence) == 1)
    assert len(FakeLLM.requests) == 6                     # one retry per central object
    auth, body = FakeLLM.requests[0]
    assert auth == 'Bearer sk-test' and body['model'] == 'fake-model'
    assert body['messages'][0]['role'] == 'system' and 'expert in indoor scene' in \
        body['messages'][0]['content']
    first, retry = (FakeLLM.requests[i][1]['messages'][1]['content'] for i in (2, 3))
    assert 'Answer for these objects only' not in first      # table, first try
    assert 'Answer for these objects only: [toilet]' in retry  # re-asks the missing pair only


def test_missing_pairs_are_reported_not_zeroed(server):
    FakeLLM.script = {'table': ['missing'] * 5}
    with pytest.raises(PriorQueryError, match="central object 'table'.*toilet"):
        query_prior(Endpoint(server, 'm', backoff_s=0.0), CATS, retries=2)


def test_cli_writes_the_prior_file(server, tmp_path, monkeypatch):
    from goal_core.cli.prior import run_query
    import argparse
    monkeypatch.setenv('GOAL_LLM_URL', server)
    monkeypatch.setenv('GOAL_LLM_MODEL', 'env-model')
    out = tmp_path / 'p.json'
    args = argparse.Namespace(categories='chair,table,toilet', category_set='mp3d21', out=str(out),
                              url=None, model=None, api_key=None, retries=1, timeout=10.0)
    assert run_query(args) == 0
    prior = load_prior_file(out)
    assert prior.categories == tuple(CATS) and prior.llm == 'env-model'


def test_parse_answer_and_prompt():
    ans, problems = parse_answer('{"objects": [{"name": "Tv Monitor", "distance": "2.5", '
                                 '"confidence": 0.5}, {"name": "bed", "distance": -1, '
                                 '"confidence": 0.5}]}', 'sofa', ['tv_monitor', 'bed'])
    assert ans == {'tv_monitor': (2.5, 0.5)} and 'distance -1.0' in problems[0]
    text = USER_TEMPLATE.format(objects='a, b', central='a', ask='')
    assert 'Room Proximity' in text and 'Functional Relationships' in text and 'central object = a' in text
