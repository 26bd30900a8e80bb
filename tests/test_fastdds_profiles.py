"""The tests' own Fast DDS profiles keep the timings of the nodes' profile.

A profile named by FASTRTPS_DEFAULT_PROFILES_FILE replaces the nodes' one
(fastslam_util/config/fastdds_profiles.xml) whole, so the tests' transport profiles repeat
its timings: without them a test's nodes would discover each other and stop as slowly as
Fast DDS's defaults make them.
"""
import xml.etree.ElementTree as ElementTree
from pathlib import Path

import pytest
from fastslam_util import dds

TIMINGS = ('leaseAnnouncement', 'heartbeatResponseDelay', 'heartbeatPeriod')
TEST_PROFILES = sorted(Path(__file__).parent.glob('fastdds_*.xml'))


def timings(path):
    """{element name: (sec, nanosec)} of the timings a profile file sets."""
    found = {}
    for element in ElementTree.parse(path).iter():
        name = element.tag.split('}')[-1]
        if name in TIMINGS:
            assert name not in found, f'{path}: {name} set twice'
            found[name] = tuple(int(element.find(f'{{*}}{part}').text)
                                for part in ('sec', 'nanosec'))
    return found


def test_the_nodes_profile_sets_every_timing():
    assert set(timings(dds.profiles_path())) == set(TIMINGS)


@pytest.mark.parametrize('profile', TEST_PROFILES, ids=lambda path: path.name)
def test_a_test_profile_has_the_nodes_timings(profile):
    assert timings(profile) == timings(dds.profiles_path())
