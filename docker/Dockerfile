# grainheat images: `runtime` (CPU onnxruntime, no torch: service, workers, FVM) and
# `training` (adds the CPU build of torch for `grainheat train`).
FROM python:3.11-slim AS runtime
ENV PYTHONDONTWRITEBYTECODE=1 PYTHONUNBUFFERED=1 \
    NUMBA_CACHE_DIR=/tmp/numba-cache NUMBA_NUM_THREADS=1 OMP_NUM_THREADS=1
WORKDIR /app
COPY pyproject.toml setup.py README.md ./
COPY services ./services
COPY clients ./clients
COPY db ./db
RUN pip install --no-cache-dir ".[serve,plots,cluster]" && useradd --create-home grainheat
USER grainheat
ENV GRAINHEAT_DB=/data/grainheat.sqlite
VOLUME ["/data"]
ENTRYPOINT ["grainheat"]

FROM runtime AS training
USER root
RUN pip install --no-cache-dir --index-url https://download.pytorch.org/whl/cpu torch==2.13.0 \
    && pip install --no-cache-dir "onnxscript>=0.3" "onnx>=1.16"
USER grainheat
