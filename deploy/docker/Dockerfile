# syntax=docker/dockerfile:1
# reactd in a container: built on Debian 12 with the README's commands, run
# from a slim Debian 12 image with only the runtime libraries, as a non-root
# user, models from the volume /models.
#
#   docker build -f deploy/docker/Dockerfile -t reactd .        # from the repository root
#   docker run -d -p 8080:8080 -v /srv/reactd/models:/models:ro reactd
#
# Flags are REACTD_* environment variables (-e REACTD_THREADS=4) or
# arguments after the image name (reactd --help lists them).  The build uses
# -mavx2 -mfma (the Makefile's SIMD) by default, for x86-64 CPUs with AVX2;
# `--build-arg SIMD=` builds an image for any CPU (and for arm64).

FROM debian:12 AS build
RUN apt-get update \
 && DEBIAN_FRONTEND=noninteractive apt-get install -y --no-install-recommends \
        build-essential pkg-config libcjson-dev libopenblas-dev libmicrohttpd-dev libpng-dev \
        nettle-dev \
 && rm -rf /var/lib/apt/lists/*
WORKDIR /src
COPY Makefile ./
COPY model/ model/
COPY tools/ tools/
COPY proto/ proto/
COPY server/ server/
COPY clients/web/ clients/web/
# clients/web/reactd-client.js, embedded with the viewer, is a symlink to this
COPY clients/js/reactd-client.js clients/js/
ARG SIMD="-mavx2 -mfma"
RUN make -j"$(nproc)" SIMD="$SIMD" build/reactd build/reactgan

FROM debian:12-slim
RUN apt-get update \
 && DEBIAN_FRONTEND=noninteractive apt-get install -y --no-install-recommends \
        libcjson1 libopenblas0 libmicrohttpd12 libpng16-16 libnettle8 \
 && rm -rf /var/lib/apt/lists/* \
 && useradd --system --uid 10001 --user-group --no-create-home --home-dir /nonexistent \
        --shell /usr/sbin/nologin reactd \
 && mkdir /models
COPY --from=build /src/build/reactd /src/build/reactgan /usr/local/bin/
ENV REACTD_HOST=0.0.0.0 \
    REACTD_PORT=8080 \
    REACTD_MODELS=/models \
    REACTD_LOG_FORMAT=json \
    REACTD_DRAIN_TIMEOUT=10 \
    OPENBLAS_NUM_THREADS=1
VOLUME /models
EXPOSE 8080
USER 10001:10001
# docker stop sends SIGTERM and waits 10 s by default: give it more than the
# drain timeout (docker stop -t 20, or stop_grace_period: 20s in compose).
STOPSIGNAL SIGTERM
# No curl in the image: bash's /dev/tcp asks for readiness (200, or 503 while
# draining or before the models are loaded).
HEALTHCHECK --interval=10s --timeout=3s --start-period=30s --retries=3 \
    CMD ["bash", "-c", "exec 3<>/dev/tcp/127.0.0.1/${REACTD_PORT:-8080} && printf 'GET /v2/health/ready HTTP/1.0\\r\\nHost: localhost\\r\\n\\r\\n' >&3 && read -r -t 2 _ code _ <&3 && [ \"$code\" = 200 ]"]
ENTRYPOINT ["/usr/local/bin/reactd"]
