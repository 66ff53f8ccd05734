"""Parameters mirror the config dataclasses: YAML keys, descriptors, ranges, runtime changes."""

import dataclasses

import pytest
import yaml

from goal_core.assets import find_asset
from goal_ros.config import NODE_CONFIGS, ImaginationNodeConfig, SegmentationNodeConfig
from goal_ros.params import field_descriptions, flatten, yaml_parameters
from goal_ros.params_yaml import main as params_yaml_main, render

ROS_KEYS = {'use_sim_time'}


def _leaves(d, prefix=''):
    out = set()
    for k, v in d.items():
        if isinstance(v, dict):
            out |= _leaves(v, f'{prefix}{k}.')
        else:
            out.add(prefix + k)
    return out


def test_yaml_keys_match_dataclasses_both_ways():
    doc = yaml.safe_load(find_asset('config/goal_ros.yaml').read_text())
    assert set(doc) == {'/**'} | set(NODE_CONFIGS)
    assert set(doc['/**']['ros__parameters']) <= ROS_KEYS
    for node, cls in NODE_CONFIGS.items():
        keys = _leaves(doc[node]['ros__parameters'])
        fields = {k for k, v in flatten(cls()).items() if v is not None}
        assert keys - fields == set(), f'{node}: YAML keys not in {cls.__name__}'
        assert fields - keys == set(), f'{node}: {cls.__name__} fields missing from the YAML'


def test_shipped_yaml_is_up_to_date():
    assert yaml.safe_load(find_asset('config/goal_ros.yaml').read_text()) == \
        yaml.safe_load(render())


def test_generator_writes_the_target_and_takes_help_as_an_option(tmp_path, monkeypatch, capsys):
    """`--help` prints usage and writes nothing (it once wrote the YAML to a file named
    '--help'); a path argument gets the rendered YAML."""
    monkeypatch.chdir(tmp_path)
    with pytest.raises(SystemExit) as exc:
        params_yaml_main(['--help'])
    assert exc.value.code == 0 and 'usage' in capsys.readouterr().out
    assert list(tmp_path.iterdir()) == []
    assert params_yaml_main([str(tmp_path / 'p.yaml')]) == 0
    assert (tmp_path / 'p.yaml').read_text() == render()


def test_every_parameter_has_a_description():
    for cls in NODE_CONFIGS.values():
        desc = field_descriptions(cls)
        assert all(desc.get(k) for k in flatten(cls()) if k.count('.') == 0), cls.__name__


def test_yaml_parameters_nest_core_configs():
    p = yaml_parameters(SegmentationNodeConfig())
    assert p['projection']['confidence_threshold'] == 0.3


@pytest.mark.ros
def test_declare_read_validate_and_apply(ros):
    from rclpy.node import Node
    from rclpy.parameter import Parameter
    from goal_ros.params import ConfigParameters
    seen = []
    node = Node('params_test', context=ros.context,
                parameter_overrides=[Parameter('n_steps', value=12)])
    try:
        params = ConfigParameters(node, ImaginationNodeConfig(), {'n_steps': (0, 100)},
                                  runtime=('n_steps', 'goal_category'), on_change=seen.append)
        assert params.config.n_steps == 12  # overrides are read back into the dataclass
        d = node.describe_parameter('n_steps')
        assert d.integer_range[0].to_value == 100 and 'Euler' in d.description
        assert not node.set_parameters([Parameter('n_steps', value=500)])[0].successful
        assert node.set_parameters([Parameter('n_steps', value=7)])[0].successful
        assert params.config.n_steps == 7 and seen[-1].n_steps == 7
        r = node.set_parameters([Parameter('model_path', value='x.pt')])[0]
        assert not r.successful and 'read-only' in r.reason
        assert dataclasses.asdict(params.read())['goal_category'] == ''
    finally:
        node.destroy_node()
