# Two pointmark-server replicas on one PostgreSQL, for trying the scale-out
# setup on one machine (docs/deploy.md, "Replicas on PostgreSQL"). The replicas
# share the blob volume and the database; each publishes its own loopback port.
#
#   openssl rand -hex 32 > deploy/master.key && chmod 400 deploy/master.key \
#     && sudo chown 10001 deploy/master.key                                  # once
#   openssl rand -hex 16 > deploy/postgres.password && chmod 400 deploy/postgres.password
#   docker compose -f deploy/docker-compose.postgresql.yml up -d --build
#   docker compose -f deploy/docker-compose.postgresql.yml logs | grep -A1 'first admin token'
#
# The first replica to start initialises the escrow and logs the first admin
# token; the other finds it initialised. Plaintext on loopback, as in
# docker-compose.yml; configure TLS (docs/deploy.md) before publishing a port.
name: pointmark-replicas

x-pointmark: &pointmark
  build:
    context: ..
    dockerfile: Dockerfile
  image: pointmark:latest
  restart: unless-stopped
  depends_on:
    postgres:
      condition: service_healthy
  volumes:
    - pointmark-blobs:/var/lib/pointmark
  environment: &pointmark-env
    POINTMARK_LOG_LEVEL: info
    POINTMARK_MASTER_KEY_FILE: /run/secrets/pointmark_master_key
  # The URL carries the password; it is read from the secret at start.
  entrypoint:
    - sh
    - -c
    - >-
      POINTMARK_DATABASE="postgresql://pointmark:$$(cat /run/secrets/postgres_password)@postgres:5432/pointmark"
      exec pointmark-entrypoint serve
  secrets:
    - pointmark_master_key
    - postgres_password
  stop_signal: SIGTERM
  stop_grace_period: 40s
  read_only: true
  tmpfs:
    - /tmp
  security_opt:
    - no-new-privileges:true
  cap_drop:
    - ALL
  healthcheck:
    test: ["CMD", "pointmark", "health", "--timeout", "5"]
    interval: 30s
    timeout: 10s
    start_period: 20s
    retries: 3

services:
  postgres:
    # The official image's Debian (bookworm) variant.
    image: postgres:15-bookworm
    restart: unless-stopped
    environment:
      POSTGRES_USER: pointmark
      POSTGRES_DB: pointmark
      POSTGRES_PASSWORD_FILE: /run/secrets/postgres_password
      POSTGRES_INITDB_ARGS: "--encoding=UTF8"
    secrets:
      - postgres_password
    volumes:
      - pointmark-postgres:/var/lib/postgresql/data
    healthcheck:
      test: ["CMD", "pg_isready", "-U", "pointmark", "-d", "pointmark"]
      interval: 5s
      timeout: 5s
      retries: 10

  pointmark-1:
    <<: *pointmark
    ports:
      - "127.0.0.1:50051:50051"

  pointmark-2:
    <<: *pointmark
    ports:
      - "127.0.0.1:50052:50051"

volumes:
  pointmark-blobs:
  pointmark-postgres:

secrets:
  pointmark_master_key:
    file: ./master.key
  postgres_password:
    file: ./postgres.password
