# Two ptc-brake replicas behind haproxy, sharing one Redis as their second-level cache.
# See docs/deploy.md. From the project root:
#
#   docker compose -f deploy/compose.yaml up --build --scale ptc-brake=3    # 2 by default
#   curl -i 'http://127.0.0.1:8080/predict?wagons=3&speed_kmh=90&mu=0.2'   # see x-cache
#
# tests/deploy.rs checks this file against config/default.toml, the Dockerfile and the routes.
name: ptc-brake

services:
  redis:
    image: redis:7-bookworm
    # A cache, not a store: no persistence; the oldest entries go when memory is full.
    command: ["redis-server", "--save", "", "--appendonly", "no",
              "--maxmemory", "512mb", "--maxmemory-policy", "allkeys-lru"]
    expose: ["6379"]
    healthcheck:
      test: ["CMD", "redis-cli", "ping"]
      interval: 10s
      timeout: 2s
      retries: 3

  ptc-brake:
    build:
      context: ..
      dockerfile: Dockerfile
    image: ptc-brake:latest
    command: ["serve"]
    deploy:
      replicas: 2
    environment:
      PTC_BRAKE__SERVER__BIND: "0.0.0.0:8080"
      PTC_BRAKE__CACHE__REDIS_URL: "redis://redis:6379/0"
      PTC_BRAKE__CACHE__REDIS_TIMEOUT_MS: "100"
      PTC_BRAKE__TELEMETRY__FORMAT: "json"
    expose: ["8080"]
    # Started after Redis, but not held back by it: a replica serves without Redis.
    depends_on:
      redis:
        condition: service_started
    healthcheck:
      test: ["CMD", "curl", "-fsS", "http://127.0.0.1:8080/healthz"]
      interval: 15s
      timeout: 3s
      retries: 3
    # SIGTERM drains in-flight requests for up to server.shutdown_grace_s (30 s).
    stop_grace_period: 35s

  haproxy:
    image: haproxy:2.6
    volumes:
      - ./haproxy.cfg:/usr/local/etc/haproxy/haproxy.cfg:ro
    ports:
      - "8080:8080"
    depends_on:
      - ptc-brake
