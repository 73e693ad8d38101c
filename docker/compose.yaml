# The server and the flight-controller emulator as separate containers,
# talking the HIL packet protocol over UDP on the compose network — the way a
# bench rig talks to a board on its own computer.
#
#   SAA_SIM_TOKEN=$(openssl rand -hex 16) docker compose -f docker/compose.yaml up -d
#   curl -H "Authorization: Bearer $SAA_SIM_TOKEN" --data-binary @scenarios/head-on.toml \
#        http://127.0.0.1:8080/runs
#
# With an NVIDIA GPU and its container toolkit, uncomment `deploy` below.
name: saa-hil

services:
  fc-emu:
    image: saa-hil:latest
    build:
      context: ..
      dockerfile: docker/Dockerfile
    entrypoint: ["saa-fc-emu"]
    # Every session of the server, one after another, until stopped.
    command: ["--udp", "0.0.0.0:14600", "--sessions", "0"]
    restart: unless-stopped

  server:
    image: saa-hil:latest
    depends_on:
      - fc-emu
    command:
      - serve
      - --listen
      - 0.0.0.0:8080
      - --data
      - /data/serve
      - --root
      - /opt/saa-hil
      # One emulator serves one session at a time: one run at a time.
      - --workers
      - "1"
      - --fc
      - udp:fc-emu:14600
    environment:
      SAA_SIM_TOKEN: ${SAA_SIM_TOKEN:?set SAA_SIM_TOKEN (16 characters or more)}
    ports:
      # SAA_SIM_PORT: the host port (127.0.0.1 only).
      - "127.0.0.1:${SAA_SIM_PORT:-8080}:8080"
    volumes:
      - saa-data:/data
    # SIGTERM stops the server gracefully: queued jobs are cancelled, the
    # running one stops with its files written; give it time to write them.
    stop_grace_period: 30s
    healthcheck:
      test: ["CMD", "bash", "-c", "exec 3<>/dev/tcp/127.0.0.1/8080 && printf 'GET /health HTTP/1.0\\r\\n\\r\\n' >&3 && grep -q ' 200 ' <&3"]
      interval: 10s
      timeout: 3s
      retries: 3
    # deploy:
    #   resources:
    #     reservations:
    #       devices:
    #         - driver: nvidia
    #           count: 1
    #           capabilities: [gpu, graphics]
    restart: unless-stopped

volumes:
  saa-data:
