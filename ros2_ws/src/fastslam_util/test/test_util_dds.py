"""The nodes' Fast DDS profile: where it is set, and that Fast DDS takes it."""
import subprocess
import sys

from fastslam_util import dds

# A node that sends itself one reliable sample and waits for it to be acknowledged;
# Fast DDS reports a profile it cannot read in its log ("XMLPARSER Error", on stdout).
ROUND_TRIP = '''
import rclpy
from rclpy.duration import Duration
from std_msgs.msg import String
from fastslam_util.qos import LATEST_QOS
rclpy.init()
node = rclpy.create_node('profile_probe')
got = []
node.create_subscription(String, 'probe', got.append, LATEST_QOS)
publisher = node.create_publisher(String, 'probe', LATEST_QOS)
while publisher.get_subscription_count() < 1:
    rclpy.spin_once(node, timeout_sec=0.05)
publisher.publish(String(data='x'))
while not got:
    rclpy.spin_once(node, timeout_sec=0.05)
assert publisher.wait_for_all_acked(Duration(seconds=5.0))
print('acknowledged')
'''


def run_probe(env):
    return subprocess.run([sys.executable, '-c', ROUND_TRIP], env=env, capture_output=True,
                          text=True, timeout=60)


def test_the_environment_gets_the_installed_profile_unless_it_names_its_own():
    path = str(dds.profiles_path())
    assert dds.profiles_path().is_file()
    assert dds.dds_environment({'A': '1'}) == {'A': '1', dds.PROFILES_VARIABLE: path}
    assert dds.dds_environment({'RMW_IMPLEMENTATION': 'rmw_fastrtps_cpp'})[
        dds.PROFILES_VARIABLE] == path
    for own in ({dds.PROFILES_VARIABLE: '/mine.xml'},
                {'FASTDDS_DEFAULT_PROFILES_FILE': '/mine.xml'},
                {'RMW_IMPLEMENTATION': 'rmw_cyclonedds_cpp'}):
        assert dds.dds_environment(own) == own
        assert dds.profile_setting(own) == {}


def test_a_process_takes_the_profile_itself_unless_it_names_its_own(monkeypatch):
    monkeypatch.delenv(dds.PROFILES_VARIABLE, raising=False)
    monkeypatch.delenv('FASTDDS_DEFAULT_PROFILES_FILE', raising=False)
    monkeypatch.delenv('RMW_IMPLEMENTATION', raising=False)
    dds.use_profile()
    assert dds.os.environ[dds.PROFILES_VARIABLE] == str(dds.profiles_path())
    monkeypatch.setenv(dds.PROFILES_VARIABLE, '/mine.xml')
    dds.use_profile()
    assert dds.os.environ[dds.PROFILES_VARIABLE] == '/mine.xml'


def test_fast_dds_reads_the_profile_and_a_node_talks_with_it(ros_env, tmp_path):
    ros_env.pop(dds.PROFILES_VARIABLE, None)
    good = run_probe(dds.dds_environment(ros_env))
    assert good.returncode == 0 and 'acknowledged' in good.stdout, good.stderr
    assert 'XMLPARSER' not in good.stdout + good.stderr, good.stdout
    # The check can fail: a profile Fast DDS cannot read is reported.
    broken = tmp_path / 'broken.xml'
    broken.write_text(dds.profiles_path().read_text().replace('<sec>', '<seconds>'))
    bad = run_probe(dict(ros_env, **{dds.PROFILES_VARIABLE: str(broken)}))
    assert 'XMLPARSER' in bad.stdout + bad.stderr, bad.stdout
