# What @redocly/cli lint (tests/openapi/run.sh) is told to let pass, and why.
# Paths are relative to this directory, where run.sh runs the linter.
../../proto/openapi.yaml:
  # GET /v1/stream is the WebSocket upgrade: its success is 101 Switching
  # Protocols (RFC 6455), never a 2XX, so the rule cannot hold there.
  operation-2xx-response:
    - '#/paths/~1v1~1stream/get/responses'
