#!/usr/bin/env bash
# The ament package `ins_health` as a ROS 2 user builds it: a colcon workspace build from
# this checkout (colcon, colcon-ros-cargo and its cargo-ament-build from PyPI, into the
# virtualenv of tests/python/run.sh), the install tree and the launch files checked
# (check_install.py), and the installed executable started as `ros2 run` starts it,
# answering a Cyclone DDS peer (check_node.py, in a network namespace; skipped unless root).
#
# colcon builds the node with `cargo build --release --locked` into the workspace's
# build/ins_health; that directory is a link to this checkout's target/, so the build is
# the release build of CI's earlier steps, not a second one. ins_health_msgs (msg/) is
# an ament_cmake package: it needs a ROS installation and is not built here; colcon then
# takes it for a package of the underlay, as it does any exec_depend it does not build.
#
# Usage: tests/ros_package/run.sh [WORKSPACE]   (default: a temporary directory)
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/../.." && pwd)"
cd "$root"
ws="${1:-$(mktemp -d)}"
[ -x .venv/bin/python ] || python3 -m venv .venv
.venv/bin/python -m pip install --quiet --disable-pip-version-check -r tests/ros_package/requirements.txt
export PATH="$root/.venv/bin:$PATH"
mkdir -p "$ws/build" "$root/target"
ln -sfn "$root/target" "$ws/build/ins_health"
# Only this package in the workspace: ins_health_msgs in it would be a dependency that
# must be built first (the README's workspace on a ROS machine has both).
(cd "$ws" && colcon build --base-paths "$root" --event-handlers console_direct- \
    --cargo-args --release --locked)
.venv/bin/python tests/ros_package/check_install.py "$root" "$ws/install"
if [ "$(id -u)" != 0 ]; then
    echo "SKIPPED the installed node over DDS: not root (needs ip netns)"
    exit 0
fi
.venv/bin/python -m pip install --quiet --disable-pip-version-check -r tests/python/requirements.txt
ns="insh-colcon-$$"
ip netns add "$ns"
trap 'ip netns del "$ns" 2>/dev/null || true' EXIT
ip netns exec "$ns" ip link set lo up
timeout 300 ip netns exec "$ns" .venv/bin/python tests/ros_package/check_node.py "$ws/install"
