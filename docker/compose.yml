# The local stack: inference service, a Dask scheduler, N RVE workers, and one-shot jobs for
# a campaign and for training, sharing the database through the `data` volume.
#   GRAINHEAT_API_TOKEN=... docker compose -f docker/compose.yml up -d inference
#   docker compose -f docker/compose.yml up -d --scale worker=4 scheduler worker
#   docker compose -f docker/compose.yml run --rm campaign campaign plan --preset paper
#   docker compose -f docker/compose.yml run --rm campaign
#   docker compose -f docker/compose.yml run --rm train
x-image: &image
  build:
    context: ..
    dockerfile: docker/Dockerfile
    target: runtime
  image: grainheat:runtime
  volumes:
    - data:/data

services:
  seed-data:  # copy the shipped database and model into the volume on first start
    <<: *image
    entrypoint: ["sh", "-c", "test -f /data/grainheat.sqlite || cp -r /app/db/data/. /data/"]
    restart: "no"

  inference:
    <<: *image
    command: ["serve", "--host", "0.0.0.0", "--port", "8000", "--model", "/data/surrogate.onnx"]
    environment:
      GRAINHEAT_API_TOKEN: ${GRAINHEAT_API_TOKEN:?Variable not set}
    ports:
      - "127.0.0.1:8000:8000"
    depends_on:
      seed-data:
        condition: service_completed_successfully
    healthcheck:
      test: ["CMD", "python", "-c", "import httpx; httpx.get('http://127.0.0.1:8000/readyz').raise_for_status()"]
      interval: 10s
      timeout: 5s
      retries: 6

  scheduler:
    <<: *image
    entrypoint: ["dask", "scheduler"]
    command: ["--port", "8786", "--dashboard-address", ":8787"]

  worker:
    <<: *image
    command: ["worker", "--scheduler", "tcp://scheduler:8786", "--nworkers", "1"]
    depends_on:
      - scheduler

  campaign:
    <<: *image
    command: ["campaign", "run", "--scheduler", "tcp://scheduler:8786"]
    depends_on:
      - scheduler
      - worker
    restart: "no"
    profiles: ["jobs"]

  train:
    <<: *image
    build:
      context: ..
      dockerfile: docker/Dockerfile
      target: training
    image: grainheat:training
    command: ["train", "--db", "/data/grainheat.sqlite", "--out", "/data"]
    restart: "no"
    profiles: ["jobs"]

volumes:
  data:
