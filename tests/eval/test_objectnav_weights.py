"""benchmarks/objectnav.py pins the weights each learned policy is scored with."""

import importlib.util
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]


@pytest.fixture(scope='module')
def objectnav():
    spec = importlib.util.spec_from_file_location('objectnav_bench',
                                                  ROOT / 'benchmarks' / 'objectnav.py')
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_shipped_weights_are_pinned_once(objectnav, tmp_path):
    pinned = objectnav.pin_weights(tmp_path, ['frontier', 'goal'])
    assert list(pinned) == ['goal']                     # frontier has no weights
    copy = Path(pinned['goal'])
    assert copy.parent == tmp_path / 'weights'
    assert copy.read_bytes() == (ROOT / 'models' / 'imagination_goal.pt').read_bytes()
    before = copy.stat().st_mtime_ns
    assert objectnav.pin_weights(tmp_path, ['goal']) == pinned     # resumed: the same copy
    assert copy.stat().st_mtime_ns == before
    assert (tmp_path / 'weights' / 'pins.json').read_text().strip().startswith('{')


def test_override_is_pinned_under_the_policy_name(objectnav, tmp_path):
    screen = tmp_path / 'screen.pt'
    screen.write_bytes(b'weights of a screen')
    pinned = objectnav.pin_weights(tmp_path / 'run', ['goal_frontier'], {'goal_frontier': screen})
    copy = Path(pinned['goal_frontier'])
    assert copy.name == 'goal_frontier_screen.pt'
    assert copy.read_bytes() == b'weights of a screen'
    # the same file again: the pinned copy is reused
    assert objectnav.pin_weights(tmp_path / 'run', ['goal_frontier'],
                                 {'goal_frontier': screen}) == pinned


def test_a_run_pinned_to_other_weights_is_refused(objectnav, tmp_path):
    screen = tmp_path / 'screen.pt'
    screen.write_bytes(b'first')
    objectnav.pin_weights(tmp_path / 'run', ['goal'], {'goal': screen})
    screen.write_bytes(b'second')
    with pytest.raises(SystemExit, match='goal was run with other weights '
                                         r'\(goal_screen.pt, other content\)'):
        objectnav.pin_weights(tmp_path / 'run', ['goal'], {'goal': screen})


def test_bad_weights_argument_is_refused(objectnav, tmp_path, capsys):
    with pytest.raises(SystemExit):
        objectnav.main(['--weights', 'frontier=x.pt', '--out', str(tmp_path)])
    assert 'expected POLICY=PT' in capsys.readouterr().err


def test_switching_between_shipped_and_override_is_refused(objectnav, tmp_path):
    screen = tmp_path / 'screen.pt'
    screen.write_bytes(b'a screen')
    run = tmp_path / 'run'
    objectnav.pin_weights(run, ['goal'], {'goal': screen})
    with pytest.raises(SystemExit, match='goal was run with other weights'):
        objectnav.pin_weights(run, ['goal'])            # back to the shipped file
    shipped_run = tmp_path / 'shipped'
    objectnav.pin_weights(shipped_run, ['goal'])
    objectnav.pin_weights(shipped_run, ['goal'])        # resumed: fine
    with pytest.raises(SystemExit, match='goal was run with other weights'):
        objectnav.pin_weights(shipped_run, ['goal'], {'goal': screen})


def test_records_from_before_the_manifest_count_as_shipped(objectnav, tmp_path):
    screen = tmp_path / 'screen.pt'
    screen.write_bytes(b'a screen')
    run = tmp_path / 'run'
    (run / 'goal' / 'episodes').mkdir(parents=True)
    (run / 'goal' / 'episodes' / '1000000-0.json').write_text('{}')
    objectnav.pin_weights(run, ['goal_frontier'], {'goal_frontier': screen})   # no records
    with pytest.raises(SystemExit, match='goal was run with other weights'):
        objectnav.pin_weights(run, ['goal'], {'goal': screen})
    objectnav.pin_weights(run, ['goal'])                # the shipped file: resumed
