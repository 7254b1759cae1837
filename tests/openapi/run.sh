#!/usr/bin/env bash
# tests/openapi/run.sh -- proto/openapi.yaml through two validators from npm
# (package.json, package-lock.json; installed with `npm ci` like
# tests/browser): `redocly lint` with the recommended rules (redocly.yaml;
# the one finding let pass is in .redocly.lint-ignore.yaml, with why) must
# report no error and no warning, and `swagger-cli validate` must pass.
# The last line is "N passed, M failed".
set -u
cd "$(dirname "$0")"
DOC=${OPENAPI_DOC:-../../proto/openapi.yaml}
passed=0
failed=0
fail() { echo "!! openapi: $*"; failed=$((failed + 1)); }

command -v node >/dev/null || { fail "node not installed (apt-get install nodejs npm)"; echo "0 passed, 1 failed"; exit 1; }
if [ ! -x node_modules/.bin/redocly ] || [ ! -x node_modules/.bin/swagger-cli ]; then
    npm ci --no-audit --no-fund --loglevel=error >/dev/null 2>&1 ||
        { fail "npm ci in tests/openapi failed"; echo "0 passed, 1 failed"; exit 1; }
fi

# redocly: the JSON report's totals; warnings count as failures too
out=$(node_modules/.bin/redocly lint "$DOC" --config redocly.yaml --format=json 2>/dev/null)
totals=$(printf '%s' "$out" | node -e '
let s = ""; process.stdin.on("data", d => s += d).on("end", () => {
  try { const t = JSON.parse(s).totals; console.log(`${t.errors} ${t.warnings} ${t.ignored}`); }
  catch (e) { console.log("x"); } });')
read -r errors warnings ignored <<<"$totals"
if [ "$errors" = 0 ] && [ "$warnings" = 0 ]; then
    echo "ok   redocly lint: 0 errors, 0 warnings ($ignored ignored, see .redocly.lint-ignore.yaml)"
    passed=$((passed + 1))
else
    node_modules/.bin/redocly lint "$DOC" --config redocly.yaml --format=stylish 2>&1 | grep -v '[║╔╚]'
    fail "redocly lint: ${errors:-?} errors, ${warnings:-?} warnings"
fi

if v=$(node_modules/.bin/swagger-cli validate "$DOC" 2>&1); then
    echo "ok   swagger-cli validate: $v"
    passed=$((passed + 1))
else
    echo "$v"
    fail "swagger-cli validate failed"
fi
echo "$passed passed, $failed failed"
[ "$failed" -eq 0 ]
