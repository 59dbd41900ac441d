# syntax=docker/dockerfile:1
#
# The one `dexgrasp` binary in a small runtime image. Build from the repository root:
#
#     docker build -f deploy/Dockerfile -t dexgrasp:latest .
#
# The same image runs the coordinator (`dexgrasp coordinator`, the default command) and the
# workers (`dexgrasp worker`); see docker-compose.yml and deploy/k8s/.

# ---- build stage: the full Rust toolchain, discarded afterwards ----------------------------
FROM rust:1.95-slim-bookworm AS build
WORKDIR /src
# Manifests first so the dependency layer is cached while only sources change.
COPY . .
RUN --mount=type=cache,target=/usr/local/cargo/registry \
    --mount=type=cache,target=/src/target \
    cargo build --release --locked -p dexgrasp-cli --bin dexgrasp \
 && install -m 0755 target/release/dexgrasp /usr/local/bin/dexgrasp

# ---- runtime stage: Debian slim, CA roots, curl for the health check, a non-root user ----------
FROM debian:bookworm-slim AS runtime
RUN apt-get update \
 && apt-get install -y --no-install-recommends ca-certificates curl \
 && rm -rf /var/lib/apt/lists/* \
 && groupadd --system --gid 10001 dexgrasp \
 && useradd --system --uid 10001 --gid dexgrasp --no-create-home --shell /usr/sbin/nologin dexgrasp
COPY --from=build /usr/local/bin/dexgrasp /usr/local/bin/dexgrasp
USER 10001:10001
# REST (dataset API, /healthz, /readyz, /metrics) and the workers' gRPC port.
EXPOSE 8080 50051
# Liveness of the coordinator's REST server. Worker containers override this (see compose).
HEALTHCHECK --interval=10s --timeout=3s --start-period=20s --retries=3 \
  CMD ["curl", "-fsS", "http://127.0.0.1:8080/healthz"]
ENTRYPOINT ["dexgrasp"]
CMD ["coordinator"]
