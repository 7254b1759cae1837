# @redocly/cli lint of proto/openapi.yaml: the recommended rules, all of
# them, with one turned off and why.
extends:
  - recommended
rules:
  # The repository has no licence file yet, so the document names none
  # (inventing one here would be wrong); turn this back on with one.
  info-license: off
