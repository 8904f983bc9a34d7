# The fleet server image: the same package and CLI as the native demo.
# EXTRAS picks what is installed: `server` for the fleet server (the default); the demo's
# simulated trucks (compose profile "demo") run the edge agent on the simulator and build
# with EXTRAS=server,agent,lab.
FROM python:3.11-slim-bookworm
ARG EXTRAS=server
# numba (lab only) caches the estimator's compiled loops; /app is root-owned, so cache where the user may write
ENV PYTHONDONTWRITEBYTECODE=1 PYTHONUNBUFFERED=1 NUMBA_CACHE_DIR=/tmp/numba-cache
WORKDIR /app
COPY pyproject.toml README.md alembic.ini ./
COPY domain ./domain
COPY server ./server
COPY edge_agent ./edge_agent
COPY frictionlab ./frictionlab
COPY migrations ./migrations
COPY web ./web
RUN pip install --no-cache-dir -e ".[${EXTRAS}]"
COPY docker/entrypoint.sh /usr/local/bin/frictionmap-entrypoint
RUN useradd --system --uid 10001 frictionmap \
 && install -d -o frictionmap -g frictionmap -m 0700 /var/lib/frictionmap
# the generated session-signing key lives here (mount a volume to keep it across restarts)
ENV FRICTIONMAP_DATA_DIR=/var/lib/frictionmap
USER frictionmap
EXPOSE 8000
HEALTHCHECK --interval=10s --timeout=3s --retries=5 \
  CMD python -c "import urllib.request,sys; urllib.request.urlopen('http://127.0.0.1:8000/health', timeout=2)" || exit 1
ENTRYPOINT ["frictionmap-entrypoint"]
