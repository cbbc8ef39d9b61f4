# The API and a queue worker sharing one PostgreSQL (jobs through procrastinate).
# Set HEXAPLAN_API_TOKENS (>= 16 characters) in the environment or an .env file first:
#   HEXAPLAN_API_TOKENS=$(python -c "import secrets; print(secrets.token_urlsafe(32))") docker compose up
services:
  db:
    image: postgres:15
    environment:
      POSTGRES_USER: hexaplan
      POSTGRES_PASSWORD: hexaplan
      POSTGRES_DB: hexaplan
    volumes:
      - pgdata:/var/lib/postgresql/data
    healthcheck:
      test: ["CMD-SHELL", "pg_isready -U hexaplan -d hexaplan"]
      interval: 5s
      timeout: 5s
      retries: 10

  api:
    build: .
    command: ["serve", "--host", "0.0.0.0", "--port", "8000", "--viser-port", "8080"]
    environment:
      HEXAPLAN_DATABASE_URL: postgresql://hexaplan:hexaplan@db:5432/hexaplan
      HEXAPLAN_API_TOKENS: ${HEXAPLAN_API_TOKENS:?set HEXAPLAN_API_TOKENS}
      # the 3D scene listens on every interface in the container (it has no login of its own:
      # publish 8080 only where the API's token holders are)
      HEXAPLAN_VISER_HOST: 0.0.0.0
    ports:
      - "8000:8000"
      - "8080:8080"
    depends_on:
      db:
        condition: service_healthy

  worker:
    build: .
    command: ["worker", "--concurrency", "1"]
    healthcheck:
      disable: true  # no HTTP in a worker
    environment:
      HEXAPLAN_DATABASE_URL: postgresql://hexaplan:hexaplan@db:5432/hexaplan
    depends_on:
      db:
        condition: service_healthy
    deploy:
      replicas: 2

volumes:
  pgdata:
