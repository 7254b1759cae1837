# reactd as three replicas behind nginx, with Docker Compose:
#
#   docker compose -f deploy/compose/docker-compose.yml up -d --build   # from the repository root
#   curl -s localhost:8080/v1/models
#   docker compose -f deploy/compose/docker-compose.yml kill -s HUP reactd-1   # reload one replica's models
#   docker compose -f deploy/compose/docker-compose.yml down            # SIGTERM: each replica drains
#
# The image is deploy/docker/Dockerfile's (built once, as reactd:latest, and
# run three times); the models are the repository's shipped ones
# (model/weights), mounted read-only at /models: point the bind mount at
# your own directory to serve others.  nginx balances as
# deploy/nginx/reactd.conf does on a systemd host (nginx.conf here is that
# file with the three replicas' names as its upstream servers;
# tests/deploy/test_compose.py keeps the two the same): offline requests to
# the replica with the fewest open ones, skipping one that fails or drains;
# a /v1/stream session stays on one replica.  nginx resolves the replicas'
# names when it starts (open-source nginx 1.26 does not re-resolve them), so
# it waits for all three to be healthy first; after recreating a replica,
# reload nginx (docker compose ... exec nginx nginx -s reload).
#
# Checked statically by tests/deploy/test_compose.py (docker-compose config,
# nginx -t, the flags and routes it names); there is no Docker engine in CI.

x-reactd: &reactd
  image: reactd:latest
  environment:
    REACTD_THREADS: "2"
    REACTD_MAX_INFLIGHT: "64"
  volumes:
    - type: bind
      source: ../../model/weights
      target: /models
      read_only: true
  # more than the drain (REACTD_DRAIN_TIMEOUT, 10 s in the image): docker
  # sends SIGTERM, reactd finishes what is in flight, then exits 0
  stop_grace_period: 20s
  stop_signal: SIGTERM
  read_only: true
  cap_drop: [ALL]
  security_opt: ["no-new-privileges:true"]
  # the image's HEALTHCHECK, restated so depends_on can wait on it
  healthcheck:
    test: ["CMD", "bash", "-c", "exec 3<>/dev/tcp/127.0.0.1/8080 && printf 'GET /v2/health/ready HTTP/1.0\\r\\nHost: localhost\\r\\n\\r\\n' >&3 && read -r -t 2 _ code _ <&3 && [ \"$$code\" = 200 ]"]
    interval: 10s
    timeout: 3s
    start_period: 30s
    retries: 3
  restart: unless-stopped
  expose: ["8080"]

services:
  reactd-1:
    <<: *reactd
    # the one that builds the image; the others run it
    build:
      context: ../..
      dockerfile: deploy/docker/Dockerfile
  reactd-2:
    <<: *reactd
    depends_on:
      reactd-1:
        condition: service_started
  reactd-3:
    <<: *reactd
    depends_on:
      reactd-1:
        condition: service_started

  nginx:
    image: nginx:1.26-bookworm
    ports:
      - "8080:80"
    volumes:
      - type: bind
        source: ./nginx.conf
        target: /etc/nginx/conf.d/default.conf
        read_only: true
    depends_on:
      reactd-1:
        condition: service_healthy
      reactd-2:
        condition: service_healthy
      reactd-3:
        condition: service_healthy
    healthcheck:
      # no curl in the image either: bash's /dev/tcp asks the balancer's own health
      test: ["CMD", "bash", "-c", "exec 3<>/dev/tcp/127.0.0.1/80 && printf 'GET /nginx/health HTTP/1.0\r\nHost: localhost\r\n\r\n' >&3 && read -r -t 2 _ code _ <&3 && [ \"$$code\" = 200 ]"]
      interval: 10s
      timeout: 3s
      retries: 3
    restart: unless-stopped
