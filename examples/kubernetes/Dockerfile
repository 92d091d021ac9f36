# The image of examples/kubernetes/*.yaml: the `hydro` command line (it
# carries its built-in library) and the paper's system models.
# From the repository root:
#   docker build -f examples/kubernetes/Dockerfile -t registry.example.com/hydro:latest .
#   docker push registry.example.com/hydro:latest
FROM rust:1-bookworm AS build
WORKDIR /src
COPY . .
RUN cargo install --locked --path hydro-lib --root /usr/local

FROM debian:bookworm-slim
COPY --from=build /usr/local/bin/hydro /usr/local/bin/hydro
COPY models/lifting_system.hyd models/platform4.hyd /opt/hydro/models/
ENTRYPOINT []
