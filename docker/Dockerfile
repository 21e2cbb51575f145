# Knotwork's image: the REST API (`knotwork serve`) and the Celery workers (`knotwork worker`) run from it.
#
#   docker build -f docker/Dockerfile -t knotwork .        (from the repository root)
#   docker compose -f docker/compose.yaml up --scale worker=4
#
# The install steps are the Makefile's `install` target: pip install of the project (which pins the
# OpenCascade stack in pyproject.toml), `npm ci` for the playground's three.js, then the numba warm-up.
# tests/test_docker.py keeps the two in step; change them together.

# -- the playground's front-end packages (package.json / package-lock.json) ------------------------------
FROM node:22-bookworm-slim AS playground
WORKDIR /build
COPY package.json package-lock.json ./
RUN npm ci --no-audit --no-fund

# -- the service ---------------------------------------------------------------------------------------
FROM python:3.11-slim-bookworm

ENV PYTHONDONTWRITEBYTECODE=1 \
    PYTHONUNBUFFERED=1 \
    PIP_NO_CACHE_DIR=1 \
    PIP_DISABLE_PIP_VERSION_CHECK=1 \
    VIRTUAL_ENV=/opt/venv \
    PATH=/opt/venv/bin:$PATH \
    NUMBA_CACHE_DIR=/var/cache/knotwork/numba \
    KNOTWORK_HOST=0.0.0.0 \
    KNOTWORK_PORT=8000 \
    KNOTWORK_DATA_DIR=/data/var \
    KNOTWORK_STORAGE_URL=file:///data/storage

# OpenCascade's wheels link libGL and libX11 (no display is opened).
RUN apt-get update \
    && apt-get install -y --no-install-recommends libgl1 libx11-6 \
    && rm -rf /var/lib/apt/lists/*

RUN useradd --create-home --uid 10001 --shell /usr/sbin/nologin knotwork \
    && mkdir -p /data /var/cache/knotwork/numba \
    && chown knotwork:knotwork /data /var/cache/knotwork/numba

# The source tree as in the repository (the playground finds node_modules next to service/, as in `make`).
WORKDIR /app
COPY pyproject.toml README.md ./
COPY geometry ./geometry
COPY service ./service
RUN python -m venv "$VIRTUAL_ENV" \
    && python -m pip install --upgrade pip setuptools wheel \
    && python -m pip install -e '.[s3]'
COPY --from=playground /build/node_modules ./node_modules

USER knotwork
# Compile every numba kernel once into NUMBA_CACHE_DIR (written by this user, read at run time).
RUN python -m geometry._warmup

VOLUME ["/data"]
EXPOSE 8000
HEALTHCHECK --interval=30s --timeout=5s --start-period=60s --retries=3 \
    CMD ["python", "-c", "import sys, urllib.request; sys.exit(0 if urllib.request.urlopen('http://127.0.0.1:8000/healthz', timeout=4).status == 200 else 1)"]
CMD ["knotwork", "serve"]
