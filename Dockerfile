# syntax=docker/dockerfile:1
# ptc-brake service image: build with the same command CI uses, run as a non-root user.
#
#   docker build -t ptc-brake .
#   docker run --rm -p 8080:8080 ptc-brake
#
# Configuration: the defaults are embedded in the binary; override with PTC_BRAKE__* variables
# (e.g. -e PTC_BRAKE__POOL__THREADS=4) or mount a file and pass `--config /etc/ptc-brake/local.toml`.

ARG RUST_VERSION=1.95

FROM rust:${RUST_VERSION}-slim-bookworm AS build
WORKDIR /src
# Dependencies first, so a source-only change reuses this layer.
COPY Cargo.toml Cargo.lock ./
RUN mkdir -p src benches \
    && echo 'fn main() {}' > src/main.rs \
    && echo '' > src/lib.rs \
    && echo 'fn main() {}' > benches/engine.rs \
    && cargo build --release --locked \
    && rm -rf src benches
COPY . .
# Make sure cargo rebuilds the crate itself, not the placeholder.
RUN touch src/main.rs src/lib.rs \
    && cargo build --release --locked \
    && cp target/release/ptc-brake /usr/local/bin/ptc-brake

FROM debian:bookworm-slim AS runtime
RUN apt-get update \
    && apt-get install -y --no-install-recommends ca-certificates curl \
    && rm -rf /var/lib/apt/lists/* \
    && groupadd --system --gid 10001 ptc \
    && useradd --system --uid 10001 --gid ptc --home-dir /nonexistent --shell /usr/sbin/nologin ptc
COPY --from=build /usr/local/bin/ptc-brake /usr/local/bin/ptc-brake
USER 10001:10001
ENV PTC_BRAKE__SERVER__BIND=0.0.0.0:8080 \
    PTC_BRAKE__TELEMETRY__FORMAT=json
EXPOSE 8080
HEALTHCHECK --interval=15s --timeout=3s --start-period=5s --retries=3 \
    CMD curl -fsS http://127.0.0.1:8080/healthz || exit 1
# SIGTERM drains in-flight requests within server.shutdown_grace_s (default 30 s).
STOPSIGNAL SIGTERM
ENTRYPOINT ["/usr/local/bin/ptc-brake"]
CMD ["serve"]
