# One server with its database on a volume, and a scalable pool of workers:
#   VBI_CLIENT_TOKEN=... VBI_WORKER_TOKEN=... docker compose -f docker/compose.yaml up --scale worker=4
# The server listens beyond loopback inside the compose network, so both tokens are required.
services:
  server:
    build:
      context: ..
      dockerfile: docker/Dockerfile
    image: vbi
    environment:
      VBI_LISTEN: 0.0.0.0:8080
      VBI_DATABASE: /var/lib/vbi/data/vbi.sqlite
      VBI_LOCAL_WORKERS: "0"
      VBI_CLIENT_TOKEN: ${VBI_CLIENT_TOKEN:?set VBI_CLIENT_TOKEN}
      VBI_WORKER_TOKEN: ${VBI_WORKER_TOKEN:?set VBI_WORKER_TOKEN}
    volumes:
      - vbi-data:/var/lib/vbi/data
    ports:
      - "127.0.0.1:8080:8080"
    healthcheck:
      test: ["CMD", "curl", "-fsS", "http://127.0.0.1:8080/healthz"]
      interval: 10s
      timeout: 3s
      retries: 5
  worker:
    build:
      context: ..
      dockerfile: docker/Dockerfile
    image: vbi
    depends_on:
      server:
        condition: service_healthy
    entrypoint: ["vbi-worker"]
    command: ["run"]
    environment:
      VBI_SERVER: http://server:8080
      VBI_WORKER_TOKEN: ${VBI_WORKER_TOKEN:?set VBI_WORKER_TOKEN}
    deploy:
      replicas: 2
volumes:
  vbi-data:
