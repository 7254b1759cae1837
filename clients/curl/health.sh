#!/usr/bin/env bash
# GET /healthz -- {"status":"ok"} once the models are loaded.
set -euo pipefail
. "$(dirname "$0")/_common.sh"
"${CURL[@]}" "$REACTD_URL/healthz"
echo
