"""The Python side of the transport benchmark (scripts/bench-saa-transport):
an external SAA computer that takes every capture's frames as NumPy arrays
and answers at once with no detections. One run, then it exits."""

import argparse

from saa_client import Server


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--listen", required=True, help="HOST:PORT or unix:PATH")
    ap.add_argument("--frames", choices=["inline", "shm"], default="inline")
    args = ap.parse_args()
    if args.listen.startswith("unix:"):
        server = Server(unix_path=args.listen[5:], name="echo", frames=args.frames)
    else:
        host, port = args.listen.rsplit(":", 1)
        server = Server(host, int(port), name="echo", frames=args.frames)
    with server:
        print(f"listening on {server.address}", flush=True)
        session = server.accept()
        for capture in session.captures():
            # The frames as arrays: touch one pixel each, as a detector would start.
            _ = [int(f[0, 0]) for f in capture.frames.values()]
            session.send_detections(capture.seq, {})
        session.close()


if __name__ == "__main__":
    main()
