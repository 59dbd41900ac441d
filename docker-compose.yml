# One-host deployment: PostgreSQL, one coordinator (scheduler + worker gRPC + dataset REST API)
# and stateless workers.
#
#     cp .env.example .env        # then set real tokens and the database password
#     docker compose up -d --build
#     docker compose up -d --scale worker=4
#
# See docs/operations.md for scaling, monitoring, backups and upgrades.
name: dexgrasp

x-dexgrasp-image: &dexgrasp-image
  image: ${DEXGRASP_IMAGE:-dexgrasp:latest}
  build:
    context: .
    dockerfile: deploy/Dockerfile

services:
  postgres:
    image: postgres:15-bookworm
    restart: unless-stopped
    # WAL buffers of 64 MB instead of the 4 MB PostgreSQL derives from its default shared_buffers:
    # a completion of 5 000 validated grasps writes ~7 MB of WAL, which then no longer has to be
    # written out by the completing backend itself halfway (grasp ingestion over gRPC ~1.3 times
    # faster on a 2-core host; docs/operations.md).
    command: ["postgres", "-c", "wal_buffers=64MB"]
    environment:
      POSTGRES_USER: dexgrasp
      POSTGRES_PASSWORD: ${POSTGRES_PASSWORD:?set POSTGRES_PASSWORD in .env (see .env.example)}
      POSTGRES_DB: dexgrasp
    volumes:
      - pgdata:/var/lib/postgresql/data
    healthcheck:
      test: ["CMD-SHELL", "pg_isready -U dexgrasp -d dexgrasp"]
      interval: 5s
      timeout: 3s
      retries: 20
      start_period: 10s
    stop_grace_period: 30s

  coordinator:
    <<: *dexgrasp-image
    restart: unless-stopped
    command: ["coordinator"]
    depends_on:
      postgres:
        condition: service_healthy
    environment:
      # Migrations are applied by the coordinator at start, before it serves anything.
      DEXGRASP_DATABASE_URL: postgres://dexgrasp:${POSTGRES_PASSWORD}@postgres:5432/dexgrasp
      DEXGRASP_LISTEN: 0.0.0.0:8080
      DEXGRASP_GRPC_LISTEN: 0.0.0.0:50051
      DEXGRASP_WORKER_TOKEN: ${DEXGRASP_WORKER_TOKEN:?set DEXGRASP_WORKER_TOKEN in .env}
      DEXGRASP_OPERATOR_TOKEN: ${DEXGRASP_OPERATOR_TOKEN:?set DEXGRASP_OPERATOR_TOKEN in .env}
      DEXGRASP_READ_TOKEN: ${DEXGRASP_READ_TOKEN:-}
      DEXGRASP_LOG_FORMAT: json
      DEXGRASP_LOG: ${DEXGRASP_LOG:-info}
    ports:
      - "${DEXGRASP_REST_PORT:-8080}:8080"
      - "${DEXGRASP_GRPC_PORT:-50051}:50051"
    healthcheck:
      test: ["CMD", "curl", "-fsS", "http://127.0.0.1:8080/readyz"]
      interval: 10s
      timeout: 3s
      retries: 3
      start_period: 20s
    stop_grace_period: 30s

  worker:
    <<: *dexgrasp-image
    restart: unless-stopped
    command: ["worker"]
    depends_on:
      coordinator:
        condition: service_healthy
    environment:
      DEXGRASP_COORDINATOR: http://coordinator:50051
      DEXGRASP_WORKER_TOKEN: ${DEXGRASP_WORKER_TOKEN:?set DEXGRASP_WORKER_TOKEN in .env}
      DEXGRASP_CONCURRENCY: ${DEXGRASP_WORKER_CONCURRENCY:-2}
      # Drain deadline after SIGTERM; stays below stop_grace_period.
      DEXGRASP_GRACE_SECONDS: "90"
      DEXGRASP_LOG_FORMAT: json
      DEXGRASP_LOG: ${DEXGRASP_LOG:-info}
    # Workers serve no HTTP (they are gRPC clients); the image's health check targets the
    # coordinator's port, so it is disabled here. A dead worker's leases expire and are retried.
    healthcheck:
      disable: true
    # SIGTERM: stop leasing, finish held jobs, release the rest. Must exceed the drain deadline.
    stop_signal: SIGTERM
    stop_grace_period: 2m
    deploy:
      replicas: 2

volumes:
  pgdata:
