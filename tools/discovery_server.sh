#!/usr/bin/env bash
# Fast DDS discovery server of this workspace: ROS 2 nodes with
# ROS_DISCOVERY_SERVER=<this host's address>:<port> discover each other through it
# instead of multicast (docs/multi_host.md).
#   tools/discovery_server.sh -i 0 -l 192.168.1.10 -p 11811
#   tools/discovery_server.sh -h                   every option of fast-discovery-server
# The PyPI wheels ship fast-discovery-server in the venv's bin/ but its run path does not
# find their libraries (the venv's lib/ and site-packages/ros_*.libs): this sets
# LD_LIBRARY_PATH for it, then execs it, so it gets the signals sent to this script.
set -euo pipefail
repo=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
venv=${VIRTUAL_ENV:-$repo/.venv}
server=$venv/bin/fast-discovery-server
if [ ! -x "$server" ]; then
    # A full ROS 2 install (/opt/ros/jazzy) has it on PATH, with working run paths.
    server=$(command -v fast-discovery-server) || {
        echo "discovery_server.sh: no fast-discovery-server in $venv/bin or on PATH" \
             "(run 'make setup', or source /opt/ros/jazzy/setup.bash)" >&2
        exit 1
    }
    exec "$server" "$@"
fi
libs=$venv/lib
for dir in "$venv"/lib/python3*/site-packages/ros_*.libs; do
    [ -d "$dir" ] && libs=$libs:$dir
done
export LD_LIBRARY_PATH=$libs${LD_LIBRARY_PATH:+:$LD_LIBRARY_PATH}
exec "$server" "$@"
