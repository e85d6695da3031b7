# NeRF-VINS localization server image (multi-stage, Debian bookworm).
#
#   docker build -f docker/Dockerfile -t nerfvins/server .              # from the repository root
#   docker build -f docker/Dockerfile --target lb -t nerfvins/lb .      # + nginx gRPC load balancer
#
# Stages:
#   build    debian:bookworm + the -dev packages of tools/scripts/setup_deps.sh;
#            Release build without tests/benchmarks, `cmake --install` into
#            /opt/nerfvins (binaries, plugins, config/ presets under
#            share/nerfvins/config); the runtime package list is derived from the
#            installed files (docker/runtime-packages.sh: ELF NEEDED -> dpkg -S).
#   runtime  debian:bookworm-slim + only those runtime libraries, the binaries
#            (nerfvins-server, nerfvins-client, nerfvins-health-probe, the tools)
#            and the plugins (/opt/nerfvins/lib/nerfvins/plugins, found by the
#            server next to its binary). Runs as the unprivileged user
#            `nerfvins` (uid 10001); listens on 0.0.0.0:50051 with TLS and
#            bearer-token auth (docker/config/server.yaml; the certificate and
#            token come from the secrets volume that docker/secrets-init.sh
#            fills on first start); HEALTHCHECK via nerfvins-health-probe
#            (grpc.health.v1 over TLS).
#   lb       runtime + Debian's nginx, rendering docker/nginx/nginx.conf.template
#            for the replicas named in NERFVINS_LB_BACKENDS.
# See docker/README.md.
ARG DEBIAN_RELEASE=bookworm

# ---------------------------------------------------------------------------
FROM debian:${DEBIAN_RELEASE} AS build
ARG DEBIAN_FRONTEND=noninteractive
# The build packages of tools/scripts/setup_deps.sh (without clang, openssl,
# nginx and docker-compose, which only the tests and CI use).
RUN apt-get update -q \
 && apt-get install -y -q --no-install-recommends \
      build-essential cmake ninja-build pkg-config ccache git \
      libeigen3-dev libopencv-dev libopencv-contrib-dev \
      libgrpc++-dev libprotobuf-dev protobuf-compiler protobuf-compiler-grpc \
      libspdlog-dev libyaml-cpp-dev libcli11-dev nlohmann-json3-dev \
      libgtest-dev libgmock-dev libbenchmark-dev \
 && rm -rf /var/lib/apt/lists/*

WORKDIR /src
# Only the sources the build reads (build-*/ folders of a working tree never enter).
COPY CMakeLists.txt ./
COPY cmake/ cmake/
COPY proto/ proto/
COPY server/ server/
COPY plugins/ plugins/
COPY client/ client/
COPY tools/ tools/
COPY tests/ tests/
COPY config/ config/
COPY docker/runtime-packages.sh docker/

# Parallel jobs of the build ("" = all cores).
ARG NERFVINS_JOBS=""
RUN cmake -S /src -B /build -G Ninja \
      -DCMAKE_BUILD_TYPE=Release \
      -DNERFVINS_BUILD_TESTS=OFF -DNERFVINS_BUILD_BENCH=OFF \
      -DCMAKE_INSTALL_PREFIX=/opt/nerfvins \
 && cmake --build /build --parallel ${NERFVINS_JOBS:-$(nproc)} \
 && cmake --install /build --strip \
 && test -f /opt/nerfvins/share/nerfvins/config/estimator/ar_table.yaml \
 && test -x /opt/nerfvins/bin/nerfvins-health-probe \
 && /src/docker/runtime-packages.sh /opt/nerfvins/bin /opt/nerfvins/lib \
      > /opt/nerfvins/share/nerfvins/runtime-packages.txt \
 && echo "runtime packages:" && cat /opt/nerfvins/share/nerfvins/runtime-packages.txt

# ---------------------------------------------------------------------------
FROM debian:${DEBIAN_RELEASE}-slim AS runtime
ARG DEBIAN_FRONTEND=noninteractive
# On an amd64 build today the list is: libabsl20220623 libfmt9 libgrpc++1.51
# libgrpc29 libopencv-calib3d406 libopencv-core406 libopencv-features2d406
# libopencv-imgcodecs406 libopencv-imgproc406 libopencv-video406 libprotobuf32
# libspdlog1.10 libyaml-cpp0.7 (+ libc6 libgcc-s1 libstdc++6, already in slim);
# plugins that link more (e.g. opencv_dnn) extend it automatically.
COPY --from=build /opt/nerfvins/share/nerfvins/runtime-packages.txt /tmp/runtime-packages.txt
# openssl: docker/secrets-init.sh makes the deployment's CA, certificate and token.
RUN apt-get update -q \
 && xargs -a /tmp/runtime-packages.txt apt-get install -y -q --no-install-recommends ca-certificates openssl \
 && rm -rf /var/lib/apt/lists/* /tmp/runtime-packages.txt
COPY --from=build /opt/nerfvins /opt/nerfvins
# Every binary and plugin must resolve all its libraries here.
RUN missing="$(find /opt/nerfvins/bin /opt/nerfvins/lib -type f \( -perm -u+x -o -name '*.so' \) \
                 -exec ldd {} + 2>/dev/null | grep 'not found' || true)"; \
    if [ -n "$missing" ]; then echo "unresolved libraries:"; echo "$missing"; exit 1; fi

RUN useradd --system --uid 10001 --user-group --home-dir /var/lib/nerfvins --create-home \
      --shell /usr/sbin/nologin nerfvins \
 && mkdir -p /etc/nerfvins /data/maps /data/results \
 && chown nerfvins:nerfvins /data/results
# The container's server config: listens on 0.0.0.0:50051 (TLS + token), maps from /data/maps.
COPY docker/config/server.yaml /etc/nerfvins/server.yaml
COPY docker/secrets-init.sh /opt/nerfvins/share/nerfvins/secrets-init.sh
RUN mkdir -p /var/lib/nerfvins/secrets && chown nerfvins:nerfvins /var/lib/nerfvins/secrets

ENV PATH=/opt/nerfvins/bin:$PATH \
    NERFVINS_HEALTH_ADDRESS=127.0.0.1:50051 \
    NERFVINS_HEALTH_ARGS="--tls --ca-file /var/lib/nerfvins/secrets/ca.crt --server-name localhost"
USER nerfvins
WORKDIR /data
EXPOSE 50051
STOPSIGNAL SIGTERM
# Exit 0 only while the server reports SERVING (it turns NOT_SERVING when it
# starts shutting down). NERFVINS_HEALTH_ARGS: TLS with the deployment's CA.
HEALTHCHECK --interval=10s --timeout=5s --start-period=30s --retries=3 \
  CMD nerfvins-health-probe --address "$NERFVINS_HEALTH_ADDRESS" --timeout 3 --quiet $NERFVINS_HEALTH_ARGS
ENTRYPOINT ["nerfvins-server"]
CMD ["--config", "/etc/nerfvins/server.yaml"]

# ---------------------------------------------------------------------------
FROM runtime AS lb
USER root
RUN apt-get update -q \
 && apt-get install -y -q --no-install-recommends nginx \
 && rm -rf /var/lib/apt/lists/*
COPY docker/nginx/nginx.conf.template docker/nginx/render-nginx-conf.sh docker/nginx/lb-entrypoint.sh \
     /opt/nerfvins/share/nerfvins/nginx/
ENV NERFVINS_LB_BACKENDS="server-1:50051 server-2:50051 server-3:50051" \
    NERFVINS_LB_LISTEN=0.0.0.0:50051 \
    NERFVINS_LB_RUNTIME_DIR=/tmp/nginx
USER nerfvins
# The probe goes through nginx (TLS) to a replica's health service.
HEALTHCHECK --interval=10s --timeout=5s --start-period=10s --retries=3 \
  CMD nerfvins-health-probe --address 127.0.0.1:50051 --timeout 3 --quiet $NERFVINS_HEALTH_ARGS
ENTRYPOINT ["/opt/nerfvins/share/nerfvins/nginx/lb-entrypoint.sh"]
CMD []
