# Deployment: PostGIS + the fleet server (+ optional simulated trucks, profile "demo").
# The same programs and settings as the native `make demo`; see README "Configuration".
name: frictionmap

services:
  db:
    image: postgis/postgis:15-3.4
    environment:
      POSTGRES_USER: frictionmap
      POSTGRES_PASSWORD: ${POSTGRES_PASSWORD:?set POSTGRES_PASSWORD (a long random value) in the environment or .env}
      POSTGRES_DB: frictionmap
    volumes:
      - pgdata:/var/lib/postgresql/data
    healthcheck:
      test: ["CMD-SHELL", "pg_isready -U frictionmap -d frictionmap"]
      interval: 5s
      timeout: 3s
      retries: 20
    restart: unless-stopped

  server:
    build: .
    depends_on:
      db:
        condition: service_healthy
    environment:
      DATABASE_URL: postgresql+psycopg://frictionmap:${POSTGRES_PASSWORD:?set POSTGRES_PASSWORD}@db:5432/frictionmap
      # unset or empty: the server generates a random key on first start and keeps it
      # (mode 0600) in its data volume; set it to share one key between several servers
      FRICTIONMAP_SECRET_KEY: ${FRICTIONMAP_SECRET_KEY:-}
      FRICTIONMAP_DATA_DIR: /var/lib/frictionmap
      FRICTIONMAP_COOKIE_SECURE: ${FRICTIONMAP_COOKIE_SECURE:-false}
      FRICTIONMAP_TILE_URL: ${FRICTIONMAP_TILE_URL:-https://tile.openstreetmap.org/{z}/{x}/{y}.png}
    volumes:
      - serverdata:/var/lib/frictionmap
    ports:
      - "${FRICTIONMAP_PORT:-8000}:8000"
    healthcheck:
      test: ["CMD", "python", "-c", "import urllib.request; urllib.request.urlopen('http://127.0.0.1:8000/health', timeout=2)"]
      interval: 10s
      timeout: 3s
      retries: 5
    restart: unless-stopped

  # optional: the demo's simulated trucks driving against the server
  #   docker compose --profile demo up
  trucks:
    build:
      context: .
      args:
        EXTRAS: server,agent,lab   # the demo (server side) runs edge-agent on the simulator
    profiles: ["demo"]
    depends_on:
      server:
        condition: service_healthy
    environment:
      DATABASE_URL: postgresql+psycopg://frictionmap:${POSTGRES_PASSWORD:?set POSTGRES_PASSWORD}@db:5432/frictionmap
      FRICTIONMAP_DATA_DIR: /tmp/frictionmap
    command: ["frictionmap", "demo", "--server-url", "http://server:8000"]
    restart: unless-stopped

volumes:
  pgdata:
  serverdata:
