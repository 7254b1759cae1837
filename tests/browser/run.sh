#!/usr/bin/env bash
# tests/browser/run.sh -- the web viewer in headless Chromium: starts reactd
# with the shipped models on a free port, runs viewer.test.js
# (playwright-core, /usr/bin/chromium), stops the daemon.
# Screenshots go to build/artifacts/.  The last line is "N passed, M failed".
#
#   REACTD_BIN     the daemon (default build/reactd)
#   REACTD_MODELS  its models (default model/weights)
#   CHROMIUM    the browser (default /usr/bin/chromium)
set -u
cd "$(dirname "$0")/../.."
REPO=$PWD
BIN=${REACTD_BIN:-build/reactd}
REACTGAN=build/reactgan
ART=$REPO/build/artifacts
export CHROMIUM=${CHROMIUM:-/usr/bin/chromium}

fail() { echo "!! browser: $*"; echo "0 passed, 1 failed"; exit 1; }

[ -x "$BIN" ] && [ -x "$REACTGAN" ] || fail "$BIN or $REACTGAN not built (make)"
command -v node >/dev/null || fail "node not installed (apt-get install nodejs npm)"
[ -x "$CHROMIUM" ] || fail "$CHROMIUM not installed (apt-get install chromium)"
if [ ! -d tests/browser/node_modules/playwright-core ]; then
    (cd tests/browser && npm ci --no-audit --no-fund --loglevel=error) >/dev/null 2>&1 ||
        fail "npm ci in tests/browser failed (playwright-core)"
fi

tmp=$(mktemp -d)
pid=
cleanup() {
    if [ -n "$pid" ] && kill -0 "$pid" 2>/dev/null; then kill -TERM "$pid"; wait "$pid"; fi
    rm -rf "$tmp"
}
trap cleanup EXIT

# the shipped (trained) models, as `./build/reactd` serves them: what a
# person sees, so that the figures' shape can be judged (random models'
# reactors are not bodies)
MODELS=${REACTD_MODELS:-model/weights}
ls "$MODELS"/*.safetensors >/dev/null 2>&1 || fail "no models in $MODELS"

OPENBLAS_NUM_THREADS=1 "$BIN" --models "$MODELS" --port 0 --threads 2 2>"$tmp/reactd.log" >/dev/null &
pid=$!
port=
for _ in $(seq 1 300); do
    port=$(sed -nE 's/.*reactd listening on http:\/\/[^ ]+:([0-9]+) .*/\1/p' "$tmp/reactd.log" | head -1)
    [ -n "$port" ] && break
    kill -0 "$pid" 2>/dev/null || break
    sleep 0.05
done
[ -n "$port" ] || { cat "$tmp/reactd.log"; fail "reactd did not start"; }

mkdir -p "$ART"
node tests/browser/viewer.test.js "http://127.0.0.1:$port" "$ART" >"$tmp/out.txt" 2>&1
rc=$?
kill -TERM "$pid"
wait "$pid"
drc=$?
pid=
cat "$tmp/out.txt"
last=$(grep -E '^[0-9]+ passed, [0-9]+ failed' "$tmp/out.txt" | tail -1)
p=$(sed -E 's/^([0-9]+) passed.*/\1/' <<<"${last:-0 passed, 0 failed}")
f=$(sed -E 's/^[0-9]+ passed, ([0-9]+) failed.*/\1/' <<<"${last:-0 passed, 0 failed}")
if [ "$drc" -ne 0 ]; then
    echo "!! reactd exited with $drc"; tail -20 "$tmp/reactd.log"; f=$((f + 1))
fi
if [ "$rc" -ne 0 ] && [ "$f" -eq 0 ]; then f=1; fi
echo "screenshots: $ART/viewer-*.png"
echo "$p passed, $f failed"
[ "$f" -eq 0 ]
