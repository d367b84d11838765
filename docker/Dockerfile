# Multi-stage build of both vbi binaries. Build from the repository root:
#   docker build -f docker/Dockerfile -t vbi .
# The image holds vbi-server (the default command) and vbi-worker; the compose file and the
# Kubernetes manifests pick one per service. It runs as the unprivileged user 10001 and keeps
# the database on the volume /var/lib/vbi/data.
FROM rust:1-slim-bookworm AS build
WORKDIR /src

# Dependency layer: the manifests and the lock file with empty crates in place of the sources,
# so the crates.io dependencies are built once and cached until Cargo.toml or Cargo.lock change.
COPY Cargo.toml Cargo.lock ./
# The build's settings (the bundled SQLite's compile options) belong to the dependency layer.
COPY .cargo/config.toml .cargo/
COPY shared/Cargo.toml shared/
COPY shared/workspace-hack/Cargo.toml shared/workspace-hack/
COPY server/Cargo.toml server/
COPY worker/Cargo.toml worker/
COPY tests/Cargo.toml tests/
RUN for crate in shared shared/workspace-hack server tests; do mkdir -p "$crate/src" && touch "$crate/src/lib.rs"; done \
 && for target in server/src/main worker/src/main tests/e2e/main shared/benches/simulate \
        shared/benches/study server/benches/roundtrip; do \
        mkdir -p "$(dirname "$target")" && echo 'fn main() {}' > "$target.rs"; \
    done \
 && cargo build --release --locked -p vbi-server -p vbi-worker \
 && rm -rf shared/src shared/workspace-hack/src server/src worker/src tests/src tests/e2e shared/benches server/benches

# The workspace itself; the entry points are touched so cargo rebuilds them over the stubs.
COPY . .
RUN find shared server worker -name '*.rs' -exec touch {} + \
 && cargo build --release --locked -p vbi-server -p vbi-worker \
 && cp target/release/vbi-server target/release/vbi-worker /usr/local/bin/

FROM debian:bookworm-slim
# curl serves the health check. Debian's stable packages are not pinned: the release pins them.
# hadolint ignore=DL3008
RUN apt-get update \
 && apt-get install -y --no-install-recommends ca-certificates curl \
 && rm -rf /var/lib/apt/lists/* \
 && groupadd --system --gid 10001 vbi \
 && useradd --system --uid 10001 --gid 10001 --home-dir /var/lib/vbi --create-home vbi \
 && install -d -o 10001 -g 10001 /var/lib/vbi/data
COPY --from=build /usr/local/bin/vbi-server /usr/local/bin/vbi-worker /usr/local/bin/
COPY examples /usr/share/vbi/examples
ENV VBI_LISTEN=0.0.0.0:8080 \
    VBI_DATABASE=/var/lib/vbi/data/vbi.sqlite \
    VBI_LOCAL_WORKERS=0
VOLUME ["/var/lib/vbi/data"]
USER 10001:10001
WORKDIR /var/lib/vbi
EXPOSE 8080
HEALTHCHECK --interval=10s --timeout=3s --start-period=5s --retries=3 \
    CMD ["curl", "-fsS", "http://127.0.0.1:8080/healthz"]
ENTRYPOINT ["vbi-server"]
