"""The shipped Fast DDS profile: where the entry points find it and what it holds."""

import xml.etree.ElementTree as ET

from goal_ros.cli import main
from goal_ros.nodes.common import use_shipped_dds_profile

NS = {'p': 'http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles'}


def test_goal_dds_profile_prints_the_profile_the_nodes_use(capfd):
    assert main(['dds-profile']) == 0
    path = capfd.readouterr().out.strip()
    env = {}
    use_shipped_dds_profile(env)
    assert env['FASTRTPS_DEFAULT_PROFILES_FILE'] == path
    root = ET.parse(path).getroot()
    shm = [t for t in root.iterfind('.//p:transport_descriptor', NS)
           if t.findtext('p:type', namespaces=NS) == 'SHM']
    # a segment that holds many 640x480 frames (0.9 MB rgb8 + 1.2 MB 32FC1 depth each)
    assert int(shm[0].findtext('p:segment_size', namespaces=NS)) >= 16 * 2 ** 20


def test_a_profile_the_user_chose_is_left_alone():
    env = {'FASTRTPS_DEFAULT_PROFILES_FILE': '/etc/mine.xml'}
    use_shipped_dds_profile(env)
    assert env == {'FASTRTPS_DEFAULT_PROFILES_FILE': '/etc/mine.xml'}
    env = {'GOAL_ROS_NO_DDS_PROFILE': '1'}
    use_shipped_dds_profile(env)
    assert 'FASTRTPS_DEFAULT_PROFILES_FILE' not in env
