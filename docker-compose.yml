# Distributed umevo: Postgres + Redis, a migration step, the API server, a standalone
# coordinator and a scalable worker pool (`docker compose up --scale worker=8`).
# UMEVO_API_TOKEN has no default: compose refuses to start until it is set, e.g.
#   export UMEVO_API_TOKEN=$(openssl rand -hex 32)
x-umevo: &umevo
  build: .
  image: umevo:latest
  environment:
    UMEVO_DATABASE_URL: postgresql+psycopg://umevo:umevo@postgres:5432/umevo
    UMEVO_REDIS_URL: redis://redis:6379/0
    UMEVO_API_TOKEN: ${UMEVO_API_TOKEN:?set UMEVO_API_TOKEN to a long random secret (openssl rand -hex 32) before docker compose up}
    # Redis publishes no port: only this file's workers reach it, over compose's private
    # network, so their names are trusted (docs/RELIABILITY.md row 30). Before a worker on
    # another machine joins, issue it an identity (umevo worker-token create NAME) and set
    # UMEVO_WORKER_AUTH: required here.
    UMEVO_WORKER_AUTH: names

services:
  postgres:
    image: postgres:16
    environment:
      POSTGRES_USER: umevo
      POSTGRES_PASSWORD: umevo
      POSTGRES_DB: umevo
    volumes: [pgdata:/var/lib/postgresql/data]
    restart: unless-stopped
    healthcheck:
      # Over TCP: during its first-start init Postgres listens on the socket only, so a socket
      # check would pass before the server that others connect to is up.
      test: ["CMD", "pg_isready", "-h", "127.0.0.1", "-U", "umevo", "-d", "umevo"]
      interval: 2s
      timeout: 3s
      retries: 30

  redis:
    image: redis:7
    command: ["redis-server", "--save", "", "--appendonly", "no"]
    restart: unless-stopped
    healthcheck:
      test: ["CMD", "redis-cli", "ping"]
      interval: 2s
      timeout: 3s
      retries: 30
    # Separate Redis accounts (README "Going distributed"): replace the two passwords in
    # deploy/redis-acl.conf, then use instead
    #   command: ["redis-server", "/etc/redis/acl.conf", "--save", "", "--appendonly", "no"]
    #   volumes: ["./deploy/redis-acl.conf:/etc/redis/acl.conf:ro"]
    # the accounts in the URLs: UMEVO_REDIS_URL redis://umevo:PASSWORD@redis:6379/0 in
    # x-umevo above, redis://umevo-worker:PASSWORD@redis:6379/0 for the workers below, and
    # an account for the healthcheck: ["CMD", "redis-cli", "--user", "umevo", "--pass",
    # "PASSWORD", "ping"] (unauthenticated clients are refused).

  migrate:
    <<: *umevo
    command: ["umevo", "db", "upgrade"]
    restart: "no"
    depends_on:
      postgres: {condition: service_healthy}

  server:
    <<: *umevo
    command: ["umevo", "serve", "--host", "0.0.0.0", "--no-coordinator"]
    ports: ["8000:8000"]
    restart: unless-stopped
    healthcheck:
      # GET /health answers 503 when the database or Redis is unreachable: urlopen raises.
      test:
        - CMD
        - python
        - -c
        - import urllib.request; urllib.request.urlopen('http://127.0.0.1:8000/health', timeout=3)
      interval: 5s
      timeout: 5s
      retries: 5
      start_period: 20s
    depends_on:
      migrate: {condition: service_completed_successfully}
      redis: {condition: service_healthy}

  coordinator:
    <<: *umevo
    command: ["umevo", "coordinator"]
    restart: unless-stopped
    depends_on:
      migrate: {condition: service_completed_successfully}
      redis: {condition: service_healthy}

  worker:
    # Workers get only Redis: no database credentials, no API token. With identities
    # (UMEVO_WORKER_AUTH: required above), add UMEVO_WORKER_TOKEN with the token that
    # `docker compose exec coordinator umevo worker-token create compose-workers` prints.
    build: .
    image: umevo:latest
    command: ["umevo", "worker"]
    environment:
      UMEVO_REDIS_URL: redis://redis:6379/0
    # Any exit, a clean one too (a worker leaves when Redis shuts down), brings it back; RQ's
    # shutdown command over Redis ends a worker with status 75, which on-failure policies
    # restart as well.
    restart: unless-stopped
    depends_on:
      redis: {condition: service_healthy}
    deploy:
      replicas: 2

volumes:
  pgdata:
