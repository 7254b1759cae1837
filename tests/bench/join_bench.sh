#!/bin/bash
# join_bench.sh -- clients joining a busy daemon (issue #15 step 6):
#
#   tests/bench/join_bench.sh MODEL ROUNDS REACTD...
#
# For each round and each reactd binary in turn (interleaved): the daemon
# starts with --threads 2 on 127.0.0.1, `wrk -t1 -c8 -d9s` loads POST
# /v1/react (hh8, T 40, daemon_bench.py's request), and a second
# `wrk -t1 -c8 -d7s` starts one second later, while both workers are busy.
# One line a run: the 1-minute load, the per-worker split of connections
# read mid-run (reactd_worker_connections, when the daemon has it), and
# each wrk's req/s, p50 and p99.  Needs wrk (apt-get install -y wrk).
set -eu
[ $# -ge 3 ] || { echo "usage: $0 MODEL ROUNDS REACTD..." >&2; exit 2; }
model=$(realpath "$1")
rounds=$2
shift 2
here=$(cd "$(dirname "$0")" && pwd)
tmp=$(mktemp -d /tmp/join-bench.XXXXXX)
trap 'rm -rf "$tmp"' EXIT
mkdir "$tmp/models"
cp "$model" "$tmp/models/hh8.safetensors"
/usr/bin/python3 - "$tmp/body.json" "$here" <<'PY'
import json, sys
sys.path.insert(0, sys.argv[2]); sys.path.insert(0, sys.argv[2] + "/../ref")
import daemon_bench
open(sys.argv[1], "w").write(json.dumps({"model": "hh8", "actor": daemon_bench.make_actor(40)}))
PY
cat > "$tmp/react.lua" <<LUA
wrk.method = "POST"
wrk.headers["Content-Type"] = "application/json"
local f = io.open("$tmp/body.json"); wrk.body = f:read("*a"); f:close()
LUA
figures() { # $1: wrk's output
    echo "$(awk '/Requests\/sec/ {print $2}' "$1") req/s p50 $(awk '$1 == "50%" {print $2}' "$1")" \
         "p99 $(awk '$1 == "99%" {print $2}' "$1")"
}
for r in $(seq "$rounds"); do
    for bin in "$@"; do
        OPENBLAS_NUM_THREADS=1 "$bin" --models "$tmp/models" --port 0 --host 127.0.0.1 \
            --threads 2 2> "$tmp/daemon.log" &
        pid=$!
        port=
        for _ in $(seq 100); do
            port=$(grep -o 'listening on http://127.0.0.1:[0-9]*' "$tmp/daemon.log" | cut -d: -f3) || true
            [ -n "$port" ] && break
            sleep 0.1
        done
        [ -n "$port" ] || { echo "$bin did not start" >&2; kill "$pid"; exit 1; }
        url=http://127.0.0.1:$port/v1/react
        wrk -t1 -c8 -d9s --latency -s "$tmp/react.lua" "$url" > "$tmp/a.txt" &
        a=$!
        sleep 1
        wrk -t1 -c8 -d7s --latency -s "$tmp/react.lua" "$url" > "$tmp/b.txt" &
        b=$!
        sleep 3
        split=$(curl -s "http://127.0.0.1:$port/metrics" |
                awk '/^reactd_worker_connections/ {printf "%s%s", s, $2; s = "/"}')
        wait "$a" "$b"
        kill -TERM "$pid"
        wait "$pid" || true
        echo "round $r $bin load $(cut -d' ' -f1 /proc/loadavg) split ${split:--}" \
             "| first 8: $(figures "$tmp/a.txt") | joining 8: $(figures "$tmp/b.txt")"
    done
done
