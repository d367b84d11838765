# Multi-stage build of both vbi binaries. Build from the repository root:
#   docker build -f docker/Dockerfile -t vbi .
# The image holds vbi-server and vbi-worker; the compose file picks one per service.
FROM rust:1-slim-bookworm AS build
WORKDIR /src
COPY . .
RUN cargo build --release --locked -p vbi-server -p vbi-worker \
 && cp target/release/vbi-server target/release/vbi-worker /usr/local/bin/

FROM debian:bookworm-slim
RUN apt-get update \
 && apt-get install -y --no-install-recommends ca-certificates curl \
 && rm -rf /var/lib/apt/lists/* \
 && useradd --system --home /var/lib/vbi --create-home vbi \
 && install -d -o vbi -g vbi /var/lib/vbi/data
COPY --from=build /usr/local/bin/vbi-server /usr/local/bin/vbi-worker /usr/local/bin/
COPY examples /usr/share/vbi/examples
USER vbi
WORKDIR /var/lib/vbi
EXPOSE 8080
ENTRYPOINT ["vbi-server"]
