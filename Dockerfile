# The Dilemma Lab service (and the one-shot trainer job, which shares the image).
FROM python:3.11-slim
ENV PYTHONDONTWRITEBYTECODE=1 PYTHONUNBUFFERED=1 SDL_VIDEODRIVER=offscreen SDL_AUDIODRIVER=dummy
WORKDIR /app
COPY pyproject.toml README.md ./
COPY trainer ./trainer
COPY backend ./backend
COPY frontend ./frontend
COPY migrations ./migrations
RUN pip install --no-cache-dir --index-url https://download.pytorch.org/whl/cpu torch==2.13.0 \
    && pip install --no-cache-dir -e .
RUN useradd --create-home dilemma && mkdir -p /data /runs && chown dilemma /data /runs
USER dilemma
ENV DATA_DIR=/data HOST=0.0.0.0 PORT=8000
EXPOSE 8000
HEALTHCHECK CMD python -c "import urllib.request; urllib.request.urlopen('http://127.0.0.1:8000/healthz')"
CMD ["backend", "serve"]
