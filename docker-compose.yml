# Distributed umevo: Postgres + Redis, a migration step, the API server, a standalone
# coordinator and a scalable worker pool (`docker compose up --scale worker=8`).
x-umevo: &umevo
  build: .
  image: umevo:latest
  environment:
    UMEVO_DATABASE_URL: postgresql+psycopg://umevo:umevo@postgres:5432/umevo
    UMEVO_REDIS_URL: redis://redis:6379/0
    UMEVO_API_TOKEN: ${UMEVO_API_TOKEN:-change-me}

services:
  postgres:
    image: postgres:16
    environment:
      POSTGRES_USER: umevo
      POSTGRES_PASSWORD: umevo
      POSTGRES_DB: umevo
    volumes: [pgdata:/var/lib/postgresql/data]
    healthcheck:
      test: ["CMD-SHELL", "pg_isready -U umevo"]
      interval: 2s
      retries: 30

  redis:
    image: redis:7
    command: ["redis-server", "--save", "", "--appendonly", "no"]

  migrate:
    <<: *umevo
    command: ["umevo", "db", "upgrade"]
    depends_on:
      postgres: {condition: service_healthy}

  server:
    <<: *umevo
    command: ["umevo", "serve", "--host", "0.0.0.0", "--no-coordinator"]
    ports: ["8000:8000"]
    depends_on:
      migrate: {condition: service_completed_successfully}
      redis: {condition: service_started}

  coordinator:
    <<: *umevo
    command: ["umevo", "coordinator"]
    depends_on:
      migrate: {condition: service_completed_successfully}
      redis: {condition: service_started}

  worker:
    # Workers get only Redis: no database credentials.
    image: umevo:latest
    command: ["umevo", "worker"]
    environment:
      UMEVO_REDIS_URL: redis://redis:6379/0
    depends_on:
      redis: {condition: service_started}
    deploy:
      replicas: 2

volumes:
  pgdata:
