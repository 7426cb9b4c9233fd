# pointmark: pointmark-server and the pointmark client on Debian 12 (bookworm).
#
#   docker build -t pointmark .
#   docker run -d --name pointmark -p 127.0.0.1:50051:50051 -v pointmark-data:/var/lib/pointmark \
#     -v "$PWD/master.key:/run/secrets/master.key:ro" -e POINTMARK_MASTER_KEY_FILE=/run/secrets/master.key pointmark
#   docker logs pointmark          # first start: the first admin token (last line)
#
# docs/deploy.md explains the settings, TLS, the master key and upgrades.

# ---------------------------------------------------------------- build stage
FROM debian:bookworm AS build
# The same script developers use, so the image builds with exactly the
# packages the project is tested against.
# Tests are not run here by default (the core suites want more cores than a
# typical builder); pass --build-arg RUN_TESTS=1 to run them.
ARG RUN_TESTS=0
COPY scripts/install-deps.sh /tmp/install-deps.sh
RUN bash /tmp/install-deps.sh $([ "$RUN_TESTS" = 1 ] || echo --build) && rm -rf /var/lib/apt/lists/*

WORKDIR /src
COPY . .
RUN cmake -S . -B /build -G Ninja \
      -DCMAKE_BUILD_TYPE=Release \
      -DPOINTMARK_BUILD_BENCH=OFF \
      -DPOINTMARK_BUILD_TESTS=$([ "$RUN_TESTS" = 1 ] && echo ON || echo OFF) \
 && cmake --build /build --target pointmark-server pointmark \
 && if [ "$RUN_TESTS" = 1 ]; then cmake --build /build && ctest --test-dir /build --output-on-failure; fi \
 && strip /build/server/pointmark-server /build/client/pointmark

# ---------------------------------------------------------------- runtime stage
FROM debian:bookworm-slim AS runtime
# Runtime libraries only: the shared objects the two binaries link against
# (gRPC pulls in abseil, c-ares and re2 as dependencies).
RUN apt-get update \
 && apt-get install -y --no-install-recommends \
      ca-certificates libgrpc++1.51 libgrpc29 libprotobuf32 libssl3 libsqlite3-0 libpq5 zlib1g \
      libspdlog1.10 libfmt9 liblzf1 libopenblas0 \
 && rm -rf /var/lib/apt/lists/*

# A fixed, non-root uid/gid so volume ownership is predictable across rebuilds.
RUN groupadd --system --gid 10001 pointmark \
 && useradd --system --uid 10001 --gid pointmark --home-dir /var/lib/pointmark \
      --shell /usr/sbin/nologin pointmark \
 && install -d -o pointmark -g pointmark -m 0700 /var/lib/pointmark

COPY --from=build /build/server/pointmark-server /build/client/pointmark /usr/local/bin/
# COPY --chmod needs BuildKit; a RUN chmod works on the classic builder too.
COPY deploy/docker-entrypoint.sh /usr/local/bin/pointmark-entrypoint
# Fail the build, not the first start, if a runtime library is missing.
RUN chmod 0755 /usr/local/bin/pointmark-entrypoint \
 && pointmark --version && pointmark-server --help > /dev/null

# Server settings (POINTMARK_* are read by pointmark-server; see docs/api.md).
# Inside a container the server must listen on all interfaces; without TLS it
# refuses that unless told otherwise. Set POINTMARK_TLS_CERT/POINTMARK_TLS_KEY
# for TLS (docs/deploy.md), after which the insecure flag has no effect.
ENV POINTMARK_DATA_DIR=/var/lib/pointmark \
    POINTMARK_LISTEN=0.0.0.0:50051 \
    POINTMARK_ALLOW_INSECURE_REMOTE=true

USER pointmark:pointmark
VOLUME ["/var/lib/pointmark"]
EXPOSE 50051

# grpc.health.v1 Check over loopback, on whatever port POINTMARK_LISTEN names.
# With TLS, also set POINTMARK_TLS_CA (and POINTMARK_TLS_SERVER_NAME) so the
# client can verify the server's certificate.
HEALTHCHECK --interval=30s --timeout=10s --start-period=20s --retries=3 \
  CMD pointmark health --server "127.0.0.1:${POINTMARK_LISTEN##*:}" --timeout 5 > /dev/null || exit 1

# The entrypoint initialises an empty data dir, then execs pointmark-server,
# which becomes PID 1 and drains in-flight calls on SIGTERM.
ENTRYPOINT ["pointmark-entrypoint"]
CMD ["serve"]
