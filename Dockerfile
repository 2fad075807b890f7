# knotfield in a container: the browser app on port 8080.
#
#   docker build -t knotfield . && docker run --rm -p 8080:8080 knotfield
#
# Outside a container knotfield binds 127.0.0.1 only. Inside one, binding all
# interfaces (0.0.0.0) is intended: the container's network is private and
# `docker run -p` decides what the host exposes. Beyond loopback every request
# needs the token printed in the URL at start (see the container's log), or set
# your own with `docker run ... knotfield knotfield serve --host 0.0.0.0 --token T`.
FROM python:3.11-slim

ENV PYTHONDONTWRITEBYTECODE=1 PIP_NO_CACHE_DIR=1 NUMBA_CACHE_DIR=/opt/knotfield/numba-cache
WORKDIR /opt/knotfield
# libgomp: numba's OpenMP threading layer, as on the development machines.
RUN apt-get update && apt-get install -y --no-install-recommends libgomp1 && rm -rf /var/lib/apt/lists/*
COPY pyproject.toml README.md ./
COPY field field
COPY robots robots
COPY app app
# Compile every numba kernel into the image's cache at build time, so the container starts warm. From /,
# so that the installed package is compiled (numba's cache is per source path), not the copy in WORKDIR.
RUN pip install . && cd / && python -m field.precompile

EXPOSE 8080
CMD ["knotfield", "serve", "--host", "0.0.0.0", "--port", "8080"]
