# Sourced by the scripts here: the base URL and, when set, the API key.
#   REACTD_URL      default http://127.0.0.1:8080
#   REACTD_API_KEY  sent as "Authorization: Bearer KEY" when set
REACTD_URL=${REACTD_URL:-http://127.0.0.1:8080}
REACTD_URL=${REACTD_URL%/}
auth=()
if [ -n "${REACTD_API_KEY:-}" ]; then auth=(-H "Authorization: Bearer $REACTD_API_KEY"); fi
# --fail-with-body: exit 22 on an HTTP error, still printing reactd's JSON error
CURL=(curl -sS --fail-with-body "${auth[@]}")
