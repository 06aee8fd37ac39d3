# The same environment as the README's commands: a Python 3.11 venv made by `make`, then `make test`.
FROM python:3.11-slim

RUN apt-get update \
    && apt-get install -y --no-install-recommends make git libglib2.0-0 \
    && rm -rf /var/lib/apt/lists/*

WORKDIR /depth360
COPY . .
RUN make setup PYTHON=python3.11
ENV WANDB_MODE=offline
CMD ["make", "test"]
