# hexaplan REST API: `docker build -t hexaplan . && docker run -e HEXAPLAN_API_TOKENS=... -p 8000:8000 hexaplan`
# Slim Python, non-root, SQLite on a volume, a token required (the server refuses 0.0.0.0 without one).
FROM python:3.11-slim-bookworm

ENV PYTHONDONTWRITEBYTECODE=1 \
    PYTHONUNBUFFERED=1 \
    PIP_NO_CACHE_DIR=1 \
    PIP_DISABLE_PIP_VERSION_CHECK=1 \
    HEXAPLAN_SQLITE_PATH=/data/hexaplan.db \
    HEXAPLAN_STATIC_DIR=/app/static

RUN groupadd --system --gid 10001 hexaplan \
    && useradd --system --uid 10001 --gid hexaplan --home-dir /app --shell /usr/sbin/nologin hexaplan \
    && mkdir -p /data /app \
    && chown hexaplan:hexaplan /data /app

WORKDIR /app
COPY --chown=hexaplan:hexaplan pyproject.toml README.md ./
COPY --chown=hexaplan:hexaplan planning ./planning
COPY --chown=hexaplan:hexaplan app ./app
COPY --chown=hexaplan:hexaplan examples ./examples
# the clinician page (served at /; installed packages find it through HEXAPLAN_STATIC_DIR)
COPY --chown=hexaplan:hexaplan static ./static
RUN pip install --no-cache-dir . \
    && python -c "import app.main, planning" \
    && test -f /app/static/index.html

USER 10001:10001
VOLUME ["/data"]
# 8000: REST API; 8080: the 3D viewer (viser)
EXPOSE 8000 8080

HEALTHCHECK --interval=30s --timeout=5s --start-period=20s --retries=3 \
    CMD ["python", "-c", "import sys, urllib.request; sys.exit(urllib.request.urlopen('http://127.0.0.1:8000/health', timeout=4).status != 200)"]

ENTRYPOINT ["hexaplan"]
CMD ["serve", "--host", "0.0.0.0", "--port", "8000", "--viser-port", "8080"]
