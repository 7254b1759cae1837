#!/bin/sh
# nice_session.sh COMMAND... -- run COMMAND ahead of niced background work:
# in a session of its own (setsid) whose scheduler autogroup is set to nice
# -5, and at process nice -5.  Where autogroups are on
# (/proc/sys/kernel/sched_autogroup_enabled), plain `nice -n -5` orders a
# process only against its own session, so a benchmark started from a shell
# shares each core 50/50 with a training started from another; this is what
# docs/performance.md's step-4 figures ran under.  Needs CAP_SYS_NICE (root).
exec setsid sh -c 'echo -5 > /proc/self/autogroup && exec nice -n -5 "$@"' sh "$@"
