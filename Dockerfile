# One image for every umevo process: server, coordinator, worker, migrations.
FROM python:3.11-slim

# The dependencies first, from pyproject.toml alone: this layer is rebuilt only when they change,
# not at every edit of the source.
WORKDIR /app
COPY pyproject.toml ./
RUN python -c "import tomllib; print('\n'.join(tomllib.load(open('pyproject.toml', 'rb'))['project']['dependencies']))" > /tmp/requirements.txt \
    && pip install --no-cache-dir -r /tmp/requirements.txt \
    && rm /tmp/requirements.txt

# Everything runs as an unprivileged user, which owns only the data and numba cache folders.
RUN useradd --system --uid 10001 --user-group --create-home umevo \
    && mkdir -p /data /var/cache/umevo/numba \
    && chown -R umevo:umevo /data /var/cache/umevo
ENV UMEVO_DATA_DIR=/data \
    NUMBA_CACHE_DIR=/var/cache/umevo/numba

# Then the source, installed without its dependencies (already there), its bytecode compiled
# while /app is still writable.
COPY README.md alembic.ini ./
COPY core core
COPY server server
COPY worker worker
COPY migrations migrations
RUN pip install --no-cache-dir --no-deps -e . \
    && python -m compileall -q core server worker migrations

USER umevo
# Compile numba's kernels into NUMBA_CACHE_DIR now (numba compiles on first call, not on
# import): the warm-up every worker runs at start, one tiny evaluation. Every process of the
# image then loads them instead of compiling; on a CPU unlike the build machine's numba
# recompiles once and writes the cache again (the folder stays writable by umevo).
RUN python -c "from worker.jobs import warm_up; warm_up()"

EXPOSE 8000
CMD ["umevo", "serve", "--host", "0.0.0.0"]
