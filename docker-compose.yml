# The app on the simulated rig with SQLite (default), or with the PostgreSQL service for
# multi-rig labs: `SMASENSE_DB_URL=postgresql://smasense:smasense@db:5432/smasense docker compose --profile postgres up`.
services:
  app:
    build: .
    ports:
      - "127.0.0.1:8000:8000"
    environment:
      SMASENSE_HOST: 0.0.0.0
      SMASENSE_PORT: "8000"
      SMASENSE_RIG: ${SMASENSE_RIG:-sim}
      SMASENSE_DB_URL: ${SMASENSE_DB_URL:-sqlite:////data/smasense.db}
      SMASENSE_SIM_SPEED: ${SMASENSE_SIM_SPEED:-1}
      SMASENSE_API_TOKEN: ${SMASENSE_API_TOKEN:-}
    volumes:
      - smasense-data:/data
    healthcheck:
      test: ["CMD", "python", "-c", "import urllib.request; urllib.request.urlopen('http://127.0.0.1:8000/api/health')"]
      interval: 10s
      timeout: 3s
      retries: 3
    restart: unless-stopped

  db:
    image: postgres:15
    profiles: ["postgres"]
    environment:
      POSTGRES_USER: smasense
      POSTGRES_PASSWORD: smasense
      POSTGRES_DB: smasense
    volumes:
      - smasense-pg:/var/lib/postgresql/data
    healthcheck:
      test: ["CMD-SHELL", "pg_isready -U smasense"]
      interval: 5s
      timeout: 3s
      retries: 10

volumes:
  smasense-data:
  smasense-pg:
