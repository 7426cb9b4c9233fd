# pointmark-server with a named volume for the escrow.
#
#   openssl rand -hex 32 > deploy/master.key && chmod 400 deploy/master.key \
#     && sudo chown 10001 deploy/master.key                                # once
#   docker compose -f deploy/docker-compose.yml up -d --build
#   docker compose -f deploy/docker-compose.yml logs pointmark | tail -n 1   # first admin token
#
# The port is published on the host's loopback only: the server speaks
# plaintext here. For remote clients, configure TLS (docs/deploy.md) and
# publish "50051:50051".
name: pointmark

services:
  pointmark:
    build:
      context: ..
      dockerfile: Dockerfile
    image: pointmark:latest
    restart: unless-stopped
    ports:
      - "127.0.0.1:50051:50051"
    volumes:
      - pointmark-data:/var/lib/pointmark
    environment:
      POINTMARK_LOG_LEVEL: info
      # The master key from a secret, not from the volume: the server refuses
      # a key inside the data dir, where every copy of the volume would hold it.
      POINTMARK_MASTER_KEY_FILE: /run/secrets/pointmark_master_key
      #
      # TLS: mount the files and set
      # POINTMARK_TLS_CERT: /run/secrets/tls.crt
      # POINTMARK_TLS_KEY: /run/secrets/tls.key
      # POINTMARK_TLS_CA: /run/secrets/ca.crt        # for the health check's client
      # POINTMARK_TLS_SERVER_NAME: pointmark.example.com
    secrets:
      - pointmark_master_key
    # On `docker compose stop` the server drains in-flight calls for up to
    # shutdown_grace_seconds (default 30); give it a little more than that.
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

volumes:
  pointmark-data:

secrets:
  pointmark_master_key:
    file: ./master.key
