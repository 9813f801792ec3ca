# PostgreSQL, the service (migrates, then serves with several workers; its image holds no trainer)
# and a one-shot job that trains, records, publishes and imports the default policies. Secrets must be set: compose refuses to start
# without them (POSTGRES_PASSWORD, SECRET_KEY).
services:
  db:
    image: postgres:15
    environment:
      POSTGRES_DB: dilemma
      POSTGRES_USER: dilemma
      POSTGRES_PASSWORD: ${POSTGRES_PASSWORD:?Variable not set}
    volumes:
      - db-data:/var/lib/postgresql/data
    healthcheck:
      test: ["CMD-SHELL", "pg_isready -U dilemma -d dilemma"]
      interval: 5s
      timeout: 3s
      retries: 20

  trainer:
    build: {context: ., target: trainer}
    command: ["sh", "-c", "trainer defaults --out /runs/default && trainer publish --out /runs/publication && backend import /runs/publication /runs/default/*/*-seed0"]
    environment: &service-env
      ENVIRONMENT: production
      SECRET_KEY: ${SECRET_KEY:?Variable not set}
      DATABASE_URL: postgresql://dilemma:${POSTGRES_PASSWORD:?Variable not set}@db:5432/dilemma
      DATA_DIR: /data
    volumes:
      - runs:/runs
      - data:/data
    depends_on:
      db:
        condition: service_healthy
    restart: "no"

  app:
    build: {context: ., target: service}
    command: ["backend", "serve", "--host", "0.0.0.0", "--port", "8000", "--workers", "${WORKERS:-2}"]
    environment:
      <<: *service-env
      COMPLETION_REDIRECT_URL: ${COMPLETION_REDIRECT_URL:-}
      HTTPS: ${HTTPS:-false}
      EVENT_LOOP: ${EVENT_LOOP:-auto}
      STUDY_ITEMS: ${STUDY_ITEMS:-catalog}
      DILEMMAS_PER_RESPONDENT: ${DILEMMAS_PER_RESPONDENT:-0}
    ports:
      - "8000:8000"
    volumes:
      - data:/data
    depends_on:
      db:
        condition: service_healthy
    restart: unless-stopped

volumes:
  db-data:
  runs:
  data:
