# Two images from one file:
#   service (default target of `app`): the web service alone; no torch, gymnasium or highway-env.
#   trainer: the service plus the trainer, for the one-shot job that trains, publishes, imports.
FROM python:3.11-slim AS service
ENV PYTHONDONTWRITEBYTECODE=1 PYTHONUNBUFFERED=1
WORKDIR /app
COPY pyproject.toml README.md ./
COPY dilemma_contract ./dilemma_contract
COPY backend ./backend
COPY frontend ./frontend
COPY migrations ./migrations
RUN pip install --no-cache-dir -e '.[service]'
RUN useradd --create-home dilemma && mkdir -p /data /runs && chown dilemma /data /runs
USER dilemma
# Production unless told otherwise: the service then refuses to start without a real SECRET_KEY.
ENV ENVIRONMENT=production DATA_DIR=/data HOST=0.0.0.0 PORT=8000
EXPOSE 8000
HEALTHCHECK CMD python -c "import urllib.request; urllib.request.urlopen('http://127.0.0.1:8000/healthz')"
CMD ["backend", "serve"]

FROM service AS trainer
USER root
ENV SDL_VIDEODRIVER=offscreen SDL_AUDIODRIVER=dummy
COPY trainer ./trainer
RUN pip install --no-cache-dir --index-url https://download.pytorch.org/whl/cpu torch==2.13.0 \
    && pip install --no-cache-dir -e '.[trainer,service]'
USER dilemma
CMD ["trainer", "defaults", "--out", "/runs/default"]
