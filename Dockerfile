FROM python:3.11-slim
WORKDIR /app
COPY pyproject.toml README.md ./
COPY backend ./backend
COPY frontend ./frontend
RUN pip install --no-cache-dir -e '.[postgres,hardware]'
ENV SMASENSE_HOST=0.0.0.0 SMASENSE_PORT=8000 SMASENSE_DB_URL=sqlite:////data/smasense.db
VOLUME /data
EXPOSE 8000
CMD ["smasense", "serve"]
