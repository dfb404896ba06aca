#!/usr/bin/env bash
# Runs a command in a private network namespace that has only loopback, with multicast on
# `lo` and a 224.0.0.0/4 route, so that DDS discovery works and no packet leaves the machine.
# Usage: scripts/netns.sh COMMAND [ARGS...]   (needs root, or user namespaces)
set -euo pipefail
if [[ ${PLUME_IN_NETNS:-} != 1 ]]; then
  if [[ $(id -u) -eq 0 ]]; then
    exec env PLUME_IN_NETNS=1 unshare --net -- "$0" "$@"
  fi
  exec env PLUME_IN_NETNS=1 unshare --net --map-root-user -- "$0" "$@"
fi
ip link set lo up
ip link set lo multicast on
ip route add 224.0.0.0/4 dev lo 2>/dev/null || true
export ROS_LOCALHOST_ONLY=1
exec "$@"
