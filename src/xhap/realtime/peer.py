"""The far side of :func:`xhap.realtime.teleop.demo`, as its own process: the loss emulator and
the teleoperator, so that the operator's loop shares no interpreter with them.

    python -m xhap.realtime.peer --npz FILE --to HOST:PORT

``FILE`` holds ``force`` [n, 3] and ``drop`` [n], and for a coded stream ``sent`` and
``keepalive`` [n] (the coder's schedule, :mod:`xhap.realtime.coded`). Line protocol on
stdin/stdout: the peer prints ``ready HOST PORT`` (the emulator's address), reads ``t0
SECONDS`` (CLOCK_MONOTONIC, one clock for every process on the machine; ``stop`` to quit),
sends, and prints one JSON line ``{"sent": n, "stats": {...}}``.
"""

from __future__ import annotations

import argparse
import json
import socket
import sys
import threading
import time

import numpy as np

from .coded import serve_coded
from .teleop import emulate, serve


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m xhap.realtime.peer")
    ap.add_argument("--npz", required=True)
    ap.add_argument("--to", required=True, metavar="HOST:PORT")
    args = ap.parse_args(argv)
    host, _, port = args.to.rpartition(":")
    with np.load(args.npz) as z:
        force = np.asarray(z["force"], np.float32)
        drop = np.asarray(z["drop"], bool)
        coded = (np.asarray(z["sent"], bool), np.asarray(z["keepalive"], bool)) \
            if "sent" in z.files else None
    em_sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    em_sock.bind(("127.0.0.1", 0))
    stop = threading.Event()
    stats: dict = {}
    em = threading.Thread(target=emulate, args=(em_sock, (host, int(port)), drop, stop, stats),
                          daemon=True)
    em.start()
    em_host, em_port = em_sock.getsockname()
    print(f"ready {em_host} {em_port}", flush=True)
    sent = 0
    try:
        word, _, value = sys.stdin.readline().partition(" ")
        if word == "t0":
            if coded is None:
                sent = serve(force, em_sock.getsockname(), float(value), stop)
            else:
                sent = serve_coded(force, *coded, em_sock.getsockname(), float(value), stop)
            time.sleep(0.05)                # let the emulator forward what is in flight
    finally:
        stop.set()
        em.join(5)
        em_sock.close()
    print(json.dumps({"sent": sent, "stats": stats}), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
