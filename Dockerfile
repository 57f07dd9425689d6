# One image for every umevo process: server, coordinator, worker, migrations.
FROM python:3.11-slim
WORKDIR /app
COPY pyproject.toml README.md ./
COPY core core
COPY server server
COPY worker worker
COPY migrations migrations
COPY alembic.ini ./
RUN pip install --no-cache-dir -e . \
    && python -c "import core.evaluation.rollout"  # warm numba's cache into the image
ENV UMEVO_DATA_DIR=/data
EXPOSE 8000
CMD ["umevo", "serve", "--host", "0.0.0.0"]
