#!/usr/bin/env bash
# Run a command in a private network namespace whose only interface is loopback,
# with a multicast route on lo, so LCM's udpm traffic can never leave the machine.
# Needs root (or CAP_SYS_ADMIN). Usage: scripts/netns_run.sh CMD [ARGS...]
set -euo pipefail
if [ "${WAM_IN_NETNS:-0}" = 1 ]; then exec "$@"; fi
export LCM_DEFAULT_URL="udpm://239.255.76.67:7667?ttl=0"
export WAM_IN_NETNS=1
exec unshare --net -- bash -c 'ip link set lo up && ip route add 224.0.0.0/4 dev lo && exec "$@"' netns "$@"
