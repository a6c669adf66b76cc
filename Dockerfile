# A container image of cpsbench for assets/k8s/matrix-job.yaml: the release
# binary, the plant files (envs/) and the matrices, presets and references
# (assets/).
#
#   docker build -t cpsbench:latest .
#   docker run --rm cpsbench:latest cpsbench matrix /app/assets/matrices/paper.toml --out /results/paper
#
# Note: the machines this project is developed on have no Docker daemon, so
# this file has not been built there. Its syntax was parsed and every COPY
# source checked against the repository; the commands it runs are the
# project's own (`cargo build --release --locked`, the README's build).
#
# The binary's build id (a hash of src/, envs/ and Cargo.lock, recorded in
# each cell's done.json) is the same as a local build of the same commit, so
# shards computed in the container and elsewhere merge.

# ---- builder: the toolchain the crate asks for (rust-version = 1.95) --------
FROM rust:1.95-bookworm AS builder
WORKDIR /src
# Everything the build reads: the manifests and lock file of the workspace
# (python/ is a member, so its manifest and sources must be present even
# though only the CLI is built), the build script, sources, the plant files
# it embeds, the assets the sources include_str!, and the declared benches.
COPY Cargo.toml Cargo.lock build.rs ./
COPY python/Cargo.toml python/Cargo.toml
COPY python/src python/src
COPY src src
COPY envs envs
COPY assets assets
COPY benches benches
RUN cargo build --release --locked --bin cpsbench \
    # Debug line tables are most of the binary's size; symbols stay, so a
    # panic's backtrace still names functions.
    && strip --strip-debug target/release/cpsbench

# ---- runtime: glibc, libgcc and libm are all the binary links --------------
FROM debian:bookworm-slim
COPY --from=builder /src/target/release/cpsbench /usr/local/bin/cpsbench
COPY envs /app/envs
COPY assets /app/assets
WORKDIR /app
CMD ["cpsbench", "--help"]
