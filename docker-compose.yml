# PostgreSQL for the study's data. The web service and the one-shot trainer job join this file
# once the backend exists; until then `make run` trains on the host.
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
      retries: 10
volumes:
  db-data:
