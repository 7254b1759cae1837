#!/usr/bin/env bash
# GET /v1/examples, or with SKELETON/CLASS [FRAMES [MODEL]] one ready-to-POST
# request body:  ./examples.sh hh8/waving 40 hh8 > request.json
set -euo pipefail
. "$(dirname "$0")/_common.sh"
if [ $# -eq 0 ]; then
    "${CURL[@]}" "$REACTD_URL/v1/examples"
else
    q=()
    [ -n "${2:-}" ] && q+=("frames=$2")
    [ -n "${3:-}" ] && q+=("model=$3")
    query=$(IFS='&'; echo "${q[*]:-}")
    "${CURL[@]}" "$REACTD_URL/v1/examples/$1${query:+?$query}"
fi
echo
