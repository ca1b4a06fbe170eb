# wavetank service image: the REST API, the dashboard and an embedded Dask cluster (one worker per core).
#
#   docker build -t wavetank .
#   docker run --rm -p 8000:8000 -e WAVETANK_TOKEN="$(openssl rand -hex 32)" -v wavetank-data:/data wavetank
#
# It binds 0.0.0.0 inside the container, so the service refuses to start without WAVETANK_TOKEN
# (16 characters at least). docs/service.md describes the API and the settings.
FROM python:3.11-slim

ENV PYTHONDONTWRITEBYTECODE=1 \
    PYTHONUNBUFFERED=1 \
    PIP_NO_CACHE_DIR=1 \
    PIP_DISABLE_PIP_VERSION_CHECK=1 \
    WAVETANK_DATA=/data \
    NUMBA_CACHE_DIR=/data/.numba-cache

WORKDIR /src
COPY pyproject.toml README.md ./
COPY engine ./engine
COPY validation ./validation
COPY workflows ./workflows
COPY service ./service
RUN pip install . \
 && rm -rf /src \
 && useradd --create-home --uid 10001 wavetank \
 && mkdir -p /data \
 && chown wavetank:wavetank /data

USER wavetank
WORKDIR /home/wavetank
VOLUME ["/data"]
EXPOSE 8000
HEALTHCHECK --interval=30s --timeout=5s --start-period=60s \
  CMD python -c "import json, sys, urllib.request; h = json.load(urllib.request.urlopen('http://127.0.0.1:8000/api/health', timeout=4)); sys.exit(0 if h['status'] == 'ok' else 1)"
CMD ["wavetank", "serve", "--host", "0.0.0.0", "--port", "8000"]
