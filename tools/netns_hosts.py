"""Network namespaces standing in for hosts on one machine (root and iproute2's ``ip``):
each host a namespace joined by a veth to a bridge, as docs/multi_host.md sets up by hand.
tests/test_multi_host.py and tools/bench_fleet.py --hosts use it.
"""
import json
import os
import shutil
import subprocess
import uuid
from pathlib import Path

SUBNET = '10.87.0'  # used only inside the namespaces made here


def ip(*arguments):
    result = subprocess.run(['ip', *arguments], capture_output=True, text=True, timeout=30)
    if result.returncode != 0:
        raise RuntimeError(f'ip {" ".join(arguments)}: {result.stderr.strip()}')
    return result.stdout


class Network:
    """Hosts on one Ethernet segment, each a network namespace ``<tag>-<host>`` with ``eth0``
    at ``<subnet>.<n>``, its veth's other end on a bridge in one more namespace (the switch)."""

    def __init__(self, tag, hosts, subnet=SUBNET):
        self.hosts = tuple(hosts)
        self.switch = f'{tag}-switch'
        self.namespaces = {host: f'{tag}-{host}' for host in self.hosts}
        self.addresses = {host: f'{subnet}.{n}' for n, host in enumerate(self.hosts, 1)}

    def create(self):
        ip('netns', 'add', self.switch)
        ip('-n', self.switch, 'link', 'add', 'br0', 'type', 'bridge', 'mcast_snooping', '0')
        ip('-n', self.switch, 'link', 'set', 'br0', 'up')
        for n, host in enumerate(self.hosts, 1):
            namespace, port = self.namespaces[host], f'port{n}'
            ip('netns', 'add', namespace)
            ip('-n', namespace, 'link', 'set', 'lo', 'up')
            ip('-n', self.switch, 'link', 'add', port, 'type', 'veth',
               'peer', 'name', 'eth0', 'netns', namespace)
            ip('-n', self.switch, 'link', 'set', port, 'master', 'br0', 'up')
            ip('-n', namespace, 'addr', 'add', f'{self.addresses[host]}/24', 'dev', 'eth0')
            ip('-n', namespace, 'link', 'set', 'eth0', 'up')

    def block_multicast(self):
        """The switch forwards no multicast (ARP broadcasts still pass): only unicast
        discovery, such as a discovery server's, can work."""
        for n in range(1, len(self.hosts) + 1):
            ip('-n', self.switch, 'link', 'set', f'port{n}', 'type', 'bridge_slave',
               'mcast_flood', 'off')

    def prefix(self, host):
        return ['ip', 'netns', 'exec', self.namespaces[host]]

    def byte_counts(self, host):
        """(sent, received) bytes of a host's eth0 so far."""
        stats = json.loads(ip('-j', '-s', '-n', self.namespaces[host], 'link', 'show',
                              'dev', 'eth0'))[0]['stats64']
        return stats['tx']['bytes'], stats['rx']['bytes']

    def udp_receive_buffer_errors(self, host):
        """UDP datagrams a host dropped so far because a socket's receive buffer was full
        (its /proc/net/snmp ``Udp: RcvbufErrors``)."""
        lines = [line.split() for line in subprocess.run(
            ['ip', 'netns', 'exec', self.namespaces[host], 'cat', '/proc/net/snmp'],
            capture_output=True, text=True, check=True, timeout=30).stdout.splitlines()
            if line.startswith('Udp:')]
        return int(lines[1][lines[0].index('RcvbufErrors')])

    def pids(self, host):
        return [int(pid) for pid in ip('netns', 'pids', self.namespaces[host]).split()]

    def destroy(self):
        """Ends what still runs in the namespaces (only this test's processes), deletes them."""
        for namespace in [*self.namespaces.values(), self.switch]:
            if not Path('/run/netns', namespace).exists():
                continue
            for pid in ip('netns', 'pids', namespace).split():
                try:
                    os.kill(int(pid), 9)
                except ProcessLookupError:
                    pass
            ip('netns', 'del', namespace)  # takes the veths and the bridge with it


def netns_unavailable():
    """Why namespaces cannot be made here, or None."""
    if os.geteuid() != 0:
        return 'needs root to create network namespaces (ip netns add)'
    if shutil.which('ip') is None:
        return "needs iproute2's ip (apt-get install iproute2)"
    probe = f'fsmh-probe-{uuid.uuid4().hex[:8]}'
    try:
        ip('netns', 'add', probe)
        ip('-n', probe, 'link', 'add', 'v0', 'type', 'veth', 'peer', 'name', 'v1')
        ip('-n', probe, 'link', 'add', 'b0', 'type', 'bridge')
    except RuntimeError as error:
        return f'cannot create network namespaces, veths or bridges here: {error}'
    finally:
        subprocess.run(['ip', 'netns', 'del', probe], capture_output=True)
    return None
