# syntax=docker/dockerfile:1
# saa-hil in a container: `saa-sim` (run, suite, merge, serve) and
# `saa-fc-emu`, headless. The renderer takes a GPU's Vulkan driver when one is
# passed in (docker run --gpus all with the NVIDIA container toolkit, which
# mounts the driver because of NVIDIA_DRIVER_CAPABILITIES below; podman
# --device nvidia.com/gpu=all with its CDI spec), else Mesa's lavapipe,
# Vulkan on the CPU.
#
#   docker build -f docker/Dockerfile -t saa-hil .
#   docker run --rm saa-hil run scenarios/head-on.toml --out /data/head-on
#
# Build arguments (the defaults are the public images):
#   RUST_IMAGE     the build stage's image (a Rust toolchain on Debian 12)
#   RUNTIME_IMAGE  the image we ship on (Debian 12)
#   BINARIES       `source`: cargo builds them in RUST_IMAGE (the default);
#                  `prebuilt`: they are taken from target/container/ (what
#                  scripts/test-containers stages from the host's build, where
#                  no Rust image can be pulled). Only the chosen stage runs.
ARG RUST_IMAGE=rust:1.95-bookworm
ARG RUNTIME_IMAGE=debian:bookworm-slim
ARG BINARIES=source

FROM ${RUST_IMAGE} AS binaries-source
# JSBSim's C++ is compiled by jsbsim-sys, from the source archive that pip
# downloads (hash-pinned in jsbsim-sys/build.rs).
# hadolint ignore=DL3008
RUN apt-get update \
    && apt-get install -y --no-install-recommends g++ python3 python3-pip \
    && rm -rf /var/lib/apt/lists/*
WORKDIR /src
COPY . .
RUN cargo build --release --locked -p sim-server --bins \
    && mkdir -p /out \
    && install -m 0755 -s target/release/saa-sim target/release/saa-fc-emu /out/

FROM ${RUNTIME_IMAGE} AS binaries-prebuilt
COPY target/container/saa-sim target/container/saa-fc-emu /out/

# hadolint ignore=DL3006
FROM binaries-${BINARIES} AS binaries

# hadolint ignore=DL3006
FROM ${RUNTIME_IMAGE}
# Mesa's Vulkan drivers (lavapipe) and the loader; a GPU's own driver comes
# from the host at run time.
# hadolint ignore=DL3008
RUN apt-get update \
    && apt-get install -y --no-install-recommends libvulkan1 mesa-vulkan-drivers \
    && rm -rf /var/lib/apt/lists/* \
    && useradd --create-home --uid 10001 saa \
    && mkdir -p /data && chown saa /data
COPY --from=binaries /out/saa-sim /out/saa-fc-emu /usr/local/bin/
COPY --chown=saa scenarios /opt/saa-hil/scenarios
COPY --chown=saa suites /opt/saa-hil/suites
COPY --chown=saa bench/encounters /opt/saa-hil/bench/encounters
ENV NVIDIA_VISIBLE_DEVICES=all \
    NVIDIA_DRIVER_CAPABILITIES=graphics,compute,utility \
    NODEVICE_SELECT=1 \
    XDG_CACHE_HOME=/home/saa/.cache
USER 10001
WORKDIR /opt/saa-hil
VOLUME ["/data"]
EXPOSE 8080
ENTRYPOINT ["saa-sim"]
CMD ["serve", "--listen", "0.0.0.0:8080", "--data", "/data/serve", "--root", "/opt/saa-hil"]
