"""The ROS environment a run needs, checked before anything starts, and the run's ROS domain.

:func:`environment_problems` names what in the environment would make the nodes fail after
they started (a domain id Fast DDS cannot map to ports, a discovery range or middleware that
does not exist, a profile file that is missing, a malformed discovery server list), one line
each. Whether a discovery server answers needs DDS: fastslam_bringup.run_graph.
:func:`localhost_discovery_problem`: a run of more processes than LOCALHOST discovery finds.

A run's domain (:func:`claim_run_domain`): ``--domain N`` names it; without it an exported
``ROS_DOMAIN_ID`` names it; otherwise (or with ``--domain auto``) the runner takes the lowest
domain of :data:`RUN_DOMAINS_VARIABLE` (default :data:`DEFAULT_RUN_DOMAINS`) that no live
run holds. A run holds its domain by an exclusive ``flock`` on ``<CLAIMS_DIR>/<id>.lock``
for as long as its runner lives: the kernel drops it when the runner exits, however it
exits, so no claim outlives its run; a named domain that another run holds is refused. The
folder is the machine's (not TMPDIR's), shared by its users (mode 1777, as /tmp).
"""
import fcntl
import os
from pathlib import Path

from fastslam_util.dds import FAST_DDS_RMWS

from .run_plan import RunError

MAX_DOMAIN_ID = 232  # Fast DDS's default port mapping has no ports above domain 232
CLAIMS_DIR = Path('/tmp/fastslam_domains')
RUN_DOMAINS_VARIABLE = 'FASTSLAM_RUN_DOMAINS'
DEFAULT_RUN_DOMAINS = '201-232'  # apart from 0 (ROS's default) and the tests' 20-200
DISCOVERY_RANGES = ('SUBNET', 'LOCALHOST', 'OFF', 'SYSTEM_DEFAULT')
PROFILE_VARIABLES = ('FASTRTPS_DEFAULT_PROFILES_FILE', 'FASTDDS_DEFAULT_PROFILES_FILE')
# rmw_fastrtps's LOCALHOST discovery announces a participant to the ports of participants
# 0-31 on 127.0.0.1 only (its UDP transport's maxInitialPeersRange): two processes beyond the
# 32nd on a domain never find each other.
LOCALHOST_PARTICIPANTS = 32


class EnvironmentRefused(RunError):
    """An environment a run cannot work in; ``problems`` has one line each."""

    def __init__(self, problems):
        super().__init__('\n'.join(problems))
        self.problems = list(problems)


def domain_id(text, where):
    """The domain id ``text`` names, 0..MAX_DOMAIN_ID.

    Raises
    ------
    ValueError
        Not an integer in range; the message starts with ``where``.
    """
    text = text.strip()
    if not text.isdigit() or int(text) > MAX_DOMAIN_ID:
        raise ValueError(f'{where} {text!r}: not a ROS domain id: Fast DDS takes 0 to '
                         f'{MAX_DOMAIN_ID} (no ports exist for a higher one)')
    return int(text)


def domain_list(text, where=RUN_DOMAINS_VARIABLE):
    """The ids of ``"LO-HI"`` ranges and single ids, comma-separated (``"201-232"``,
    ``"61,75-80"``), in the order given.

    Raises
    ------
    ValueError
        A malformed entry, an id out of range, or an empty list.
    """
    domains = []
    for entry in text.split(','):
        low, dash, high = entry.strip().partition('-')
        first = domain_id(low, where)
        last = domain_id(high, where) if dash else first
        if last < first:
            raise ValueError(f'{where}={text!r}: {entry.strip()} is an empty range')
        domains += [domain for domain in range(first, last + 1) if domain not in domains]
    return domains


def _discovery_server_problems(text):
    """What is wrong with a ROS_DISCOVERY_SERVER list: ``ADDRESS[:PORT]`` entries separated
    by ``;``, empty entries keeping the server ids of those after them."""
    problems = []
    for entry in text.split(';'):
        entry = entry.strip()
        if not entry:
            continue
        host, colon, port = entry.rpartition(':') if ':' in entry else (entry, '', '')
        if not host or (colon and not (port.isdigit() and 0 < int(port) < 65536)):
            problems.append(f'ROS_DISCOVERY_SERVER={text!r}: {entry!r} is not ADDRESS[:PORT] '
                            '(e.g. 192.168.1.10:11811)')
    if not problems and not text.replace(';', '').strip():
        problems.append(f'ROS_DISCOVERY_SERVER={text!r} names no server: give ADDRESS:PORT, '
                        'or unset it')
    return problems


def environment_problems(env, installed_package=None):
    """What in ``env`` would break a run, one line each (empty: nothing).

    Parameters
    ----------
    env : mapping
        The environment the nodes would get.
    installed_package : callable, optional
        ``installed_package(name) -> bool``: whether a ROS package (the middleware named by
        RMW_IMPLEMENTATION) is installed; default: the ament index says so.
    """
    problems = []
    if env.get('ROS_DOMAIN_ID', '').strip():
        try:
            domain_id(env['ROS_DOMAIN_ID'], 'ROS_DOMAIN_ID')
        except ValueError as error:
            problems.append(f'{error}: unset it (the runner then takes a free domain) or '
                            'export one in range')
    discovery = env.get('ROS_AUTOMATIC_DISCOVERY_RANGE', '').strip()
    if discovery and discovery not in DISCOVERY_RANGES:
        problems.append(f'ROS_AUTOMATIC_DISCOVERY_RANGE={discovery!r}: not one of '
                        f'{", ".join(DISCOVERY_RANGES)}')
    elif discovery == 'OFF' and not env.get('ROS_STATIC_PEERS', '').strip():
        problems.append('ROS_AUTOMATIC_DISCOVERY_RANGE=OFF without ROS_STATIC_PEERS: the '
                        'nodes of a run could not find each other (LOCALHOST keeps a run on '
                        'this machine)')
    middleware = env.get('RMW_IMPLEMENTATION', '').strip()
    if middleware:
        installed = installed_package or _in_ament_index
        if not installed(middleware):
            problems.append(f'RMW_IMPLEMENTATION={middleware!r}: no such middleware is '
                            'installed (rmw_fastrtps_cpp is)')
    for variable in PROFILE_VARIABLES:
        path = env.get(variable, '').strip()
        if path and not Path(path).is_file():
            problems.append(f'{variable}={path!r}: no such file (Fast DDS would ignore it '
                            'with a warning in every node\'s log)')
    if env.get('ROS_DISCOVERY_SERVER', '').strip():
        problems += _discovery_server_problems(env['ROS_DISCOVERY_SERVER'])
    return problems


def localhost_discovery_problem(env, participants):
    """Why ``participants`` processes (DDS participants) on this machine's network cannot all
    find each other on one domain in ``env``, or None."""
    if (env.get('ROS_AUTOMATIC_DISCOVERY_RANGE', '').strip() != 'LOCALHOST'
            or env.get('RMW_IMPLEMENTATION', '').strip() not in FAST_DDS_RMWS
            or env.get('ROS_DISCOVERY_SERVER', '').strip()
            or participants <= LOCALHOST_PARTICIPANTS):
        return None
    return (f'ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST: this run has {participants} processes '
            f'here (the runner and its nodes), and Fast DDS on one host finds at most '
            f'{LOCALHOST_PARTICIPANTS} of them so (two beyond the first {LOCALHOST_PARTICIPANTS} '
            'never meet): use SUBNET (the default) or a discovery server '
            '(docs/multi_host.md), or fewer robots')


def _in_ament_index(package):
    from ament_index_python.packages import PackageNotFoundError, get_package_prefix
    try:
        get_package_prefix(package)
    except PackageNotFoundError:
        return False
    return True


class DomainClaim:
    """A run's hold on ROS domain ``domain`` (see the module docstring).

    Attributes
    ----------
    domain : int
    chosen_by : str
        ``--domain``, ``ROS_DOMAIN_ID`` or ``the runner`` (a free domain of the pool).
    """

    def __init__(self, domain, chosen_by, descriptor):
        self.domain, self.chosen_by, self._descriptor = domain, chosen_by, descriptor

    def release(self):
        """Give the domain back (also done by the kernel when the runner exits)."""
        if self._descriptor is not None:
            os.close(self._descriptor)
            self._descriptor = None


def _claims_dir(claims_dir):
    try:
        claims_dir.mkdir(exist_ok=True)
        if claims_dir.stat().st_uid == os.getuid():
            claims_dir.chmod(0o1777)  # every user's runs claim domains here
    except OSError as error:
        raise RunError(f'cannot keep ROS domain claims in {claims_dir}: {error}') from None
    return claims_dir


def try_claim(domain, owner, chosen_by, claims_dir=CLAIMS_DIR):
    """Claim ``domain`` for a run described by ``owner`` (who and where, for whoever finds
    it held). Returns ``(claim, None)``, or ``(None, the holder's description)`` when a
    live run holds it."""
    path = _claims_dir(claims_dir) / f'{domain}.lock'
    try:
        descriptor = os.open(path, os.O_RDWR | os.O_CREAT, 0o666)
    except OSError as error:
        raise RunError(f'cannot claim ROS domain {domain} ({path}): {error}') from None
    try:
        fcntl.flock(descriptor, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:
        holder = os.pread(descriptor, 4096, 0).decode(errors='replace').strip()
        os.close(descriptor)
        return None, holder or 'another run'
    if os.fstat(descriptor).st_uid == os.getuid():
        os.fchmod(descriptor, 0o666)  # another user's run may claim it after this one
    os.ftruncate(descriptor, 0)
    os.pwrite(descriptor, owner.encode(), 0)
    return DomainClaim(domain, chosen_by, descriptor), None


def claim_run_domain(requested, env, owner, claims_dir=CLAIMS_DIR):
    """The run's domain, claimed (the module docstring gives the rule).

    Parameters
    ----------
    requested : str or None
        ``--domain``: an id, ``auto``, or None (not given).
    env : mapping
        The environment (``ROS_DOMAIN_ID``, :data:`RUN_DOMAINS_VARIABLE`).
    owner : str
        What a run that finds the domain held is told about this one.

    Raises
    ------
    RunError
        The named domain is held by a live run, or every domain of the pool is.
    """
    named = env.get('ROS_DOMAIN_ID', '').strip()
    if requested not in (None, 'auto') or (requested is None and named):
        chosen_by = '--domain' if requested is not None else 'ROS_DOMAIN_ID'
        domain = domain_id(requested if requested is not None else named, chosen_by)
        claim, holder = try_claim(domain, owner, chosen_by, claims_dir)
        if claim is None:
            way_out = 'unset ROS_DOMAIN_ID' if named and requested is None else \
                'give --domain auto'
            raise RunError(f'ROS domain {domain} ({chosen_by}) is in use by {holder}: '
                           f'{way_out} to run on a free domain, or name another one')
        return claim
    pool = env.get(RUN_DOMAINS_VARIABLE, '').strip() or DEFAULT_RUN_DOMAINS
    try:
        domains = domain_list(pool)
    except ValueError as error:
        raise RunError(str(error)) from None
    for domain in domains:
        claim, _ = try_claim(domain, owner, 'the runner', claims_dir)
        if claim is not None:
            return claim
    raise RunError(f'every ROS domain of {RUN_DOMAINS_VARIABLE}={pool} is in use by a live run: '
                   f'wait for one to end, or give {RUN_DOMAINS_VARIABLE} more')
