#!/usr/bin/env bash
# GET /v1/models (or /v1/models/NAME with an argument).
set -euo pipefail
. "$(dirname "$0")/_common.sh"
"${CURL[@]}" "$REACTD_URL/v1/models${1:+/$1}"
echo
