#!/usr/bin/env bash
# POST /v1/react with a request body file (default: request-hh8.json here,
# 40 synthetic hh8 frames from GET /v1/examples/hh8/waving?frames=40).
set -euo pipefail
. "$(dirname "$0")/_common.sh"
body=${1:-$(dirname "$0")/request-hh8.json}
"${CURL[@]}" -H "Content-Type: application/json" --data-binary "@$body" "$REACTD_URL/v1/react"
echo
