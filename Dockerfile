# syntax=docker/dockerfile:1
# robust-ac training image. CPU by default:
#   docker build -t robust-ac .
#   docker run --rm -v "$PWD/outputs:/app/outputs" robust-ac python train.py algo=rpg R=0.2
# CUDA: PyTorch's CUDA wheels carry their own CUDA libraries, so the CPU base image works with
# a CUDA wheel index (the host needs the NVIDIA driver and `docker run --gpus all`):
#   docker build -t robust-ac:cuda --build-arg TORCH_INDEX_URL=https://download.pytorch.org/whl/cu128 .
#   docker run --rm --gpus all robust-ac:cuda python train.py device=cuda
# BASE_IMAGE may name another base (e.g. an nvidia/cuda runtime image) as long as it provides
# Python 3.10+ as `python` with pip.
ARG BASE_IMAGE=python:3.11.11-slim-bookworm
FROM ${BASE_IMAGE}

ARG TORCH_INDEX_URL=https://download.pytorch.org/whl/cpu
ENV PYTHONDONTWRITEBYTECODE=1 \
    PYTHONUNBUFFERED=1 \
    PIP_NO_CACHE_DIR=1 \
    PIP_DISABLE_PIP_VERSION_CHECK=1

RUN useradd --create-home --uid 1000 app \
 && mkdir -p /app \
 && chown app:app /app
WORKDIR /app

# 1) Dependencies, in a layer of their own: rebuilt only when pyproject.toml or
#    constraints.txt change. A stub package stands in for the source during this install.
COPY pyproject.toml constraints.txt ./
#    The stubs are the packages pyproject.toml lists (configs/ is mapped to robust_ac.conf).
RUN mkdir -p src/robust_ac/algos src/robust_ac/envs src/robust_ac/evaluation \
             src/robust_ac/uncertainty src/robust_ac/tools src/robust_ac/study configs \
 && touch src/robust_ac/__init__.py src/robust_ac/algos/__init__.py \
          src/robust_ac/envs/__init__.py src/robust_ac/evaluation/__init__.py \
          src/robust_ac/uncertainty/__init__.py src/robust_ac/tools/__init__.py \
          src/robust_ac/study/__init__.py README.md \
 && pip install -e ".[dev]" -c constraints.txt --extra-index-url "${TORCH_INDEX_URL}"

# 2) The source (the editable install above points at /app/src).
COPY --chown=app:app . .

USER app
CMD ["python", "train.py"]
