# One server with its database on a volume, and a scalable pool of workers:
#   export VBI_CLIENT_TOKEN=$(openssl rand -hex 32) VBI_WORKER_TOKEN=$(openssl rand -hex 32)
#   docker compose -f docker/compose.yaml up -d --scale worker=4
# The image listens on 0.0.0.0:8080 inside the compose network, so both tokens are required.
# Its HEALTHCHECK (curl /healthz) gates the workers' start; the workers, which serve no HTTP,
# switch it off.
services:
  server:
    build:
      context: ..
      dockerfile: docker/Dockerfile
    image: vbi
    environment:
      VBI_CLIENT_TOKEN: ${VBI_CLIENT_TOKEN:?set VBI_CLIENT_TOKEN}
      VBI_WORKER_TOKEN: ${VBI_WORKER_TOKEN:?set VBI_WORKER_TOKEN}
    volumes:
      - vbi-data:/var/lib/vbi/data
    ports:
      - "127.0.0.1:8080:8080"
    stop_grace_period: 30s
    restart: unless-stopped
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
    healthcheck:
      disable: true
    stop_grace_period: 30s
    restart: unless-stopped
    deploy:
      replicas: 2
volumes:
  vbi-data:
