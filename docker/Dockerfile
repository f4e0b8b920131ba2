# Plateau server image: build stage with the full toolchain, slim runtime stage.
# Build: buildah build --isolation=chroot --network=host -f docker/Dockerfile -t plateau .
FROM debian:bookworm-slim AS build
COPY docker/install-deps.sh /tmp/install-deps.sh
RUN bash /tmp/install-deps.sh && rm -rf /var/lib/apt/lists/*
WORKDIR /src
COPY . /src
# The web client's three.js (install-deps ran before the sources were here, so no npm ci yet).
# Behind a TLS-intercepting proxy, pass its CA bundle: --build-arg NODE_EXTRA_CA_CERTS=FILE
# together with a --volume that makes FILE visible in the build.
ARG NODE_EXTRA_CA_CERTS
RUN rm -rf web/node_modules && cd web && npm ci --omit=dev --no-audit --no-fund
RUN cmake -S . -B /build -DCMAKE_BUILD_TYPE=Release -DPLATEAU_BUILD_TESTS=OFF -DPLATEAU_BUILD_BENCH=OFF \
 && cmake --build /build -j"$(nproc)" \
 && cmake --install /build --prefix /opt/plateau

FROM debian:bookworm-slim AS runtime
COPY docker/install-deps.sh /tmp/install-deps.sh
RUN bash /tmp/install-deps.sh --runtime && rm -rf /var/lib/apt/lists/* /tmp/install-deps.sh \
 && useradd --system --home /var/lib/plateau --create-home plateau
COPY --from=build /opt/plateau /opt/plateau
USER plateau
WORKDIR /var/lib/plateau
EXPOSE 8080 8081
ENTRYPOINT ["/opt/plateau/bin/plateau"]
CMD ["serve", "--host", "0.0.0.0"]
