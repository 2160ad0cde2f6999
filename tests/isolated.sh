#!/bin/sh
# Runs a test in a network namespace of its own when it can (as root, which CI is): its DDS
# participants then see no other test's, whatever domain ids they use, and tests that run in
# parallel (or several checkouts tested at once) cannot cross-talk. Otherwise runs it as is.
if [ "$(id -u)" = 0 ] && unshare -n true 2>/dev/null; then
  exec unshare -n sh -c 'ip link set lo up && exec "$@"' isolated "$@"
fi
exec "$@"
