#!/usr/bin/env python3
"""An independent client of the Foxglove WebSocket protocol (foxglove.websocket.v1, as published
in foxglove/ws-protocol), for the end-to-end tests of `bench run --live` and `bench play`.

    python3 tests/live_client.py receive ws://HOST:PORT OUT.json
        connects (subprotocol foxglove.websocket.v1, PyPI `websockets`), reads serverInfo and
        advertise, subscribes to every advertised channel, prints "subscribed" and reads every
        message until the server closes the connection; writes what it got to OUT.json.
    python3 tests/live_client.py check OUT.json RUN.mcap [--min-fraction F] [--first-pass]
        checks what was received against the log (PyPI `mcap` reader): the advertised channels
        are the log's (topic, encoding, schema name, schema encoding, schema text), every channel
        got at least F (default 0.95) of the log's messages, and every received message has the
        log time and the exact bytes of the log's message of that tick. Prints one line per
        channel; exits 1 naming the first problem.
    python3 tests/live_client.py stall HOST PORT
        a raw-socket client with a tiny receive buffer: handshake, advertise, subscribe to every
        channel, print "subscribed", then never read the socket again (it waits on stdin).
"""

import asyncio
import base64
import json
import os
import socket
import struct
import sys

SUBPROTOCOL = "foxglove.websocket.v1"


def fail(msg):
    print(f"live_client: {msg}", file=sys.stderr)
    sys.exit(1)


async def receive(url, out_path):
    try:
        from websockets.asyncio.client import connect
    except ImportError:  # pragma: no cover
        fail("the PyPI package `websockets` is not installed (pip install -r tests/requirements.txt)")
    got = {"server_info": None, "channels": [], "messages": {}, "statuses": [], "close": None}
    async with connect(url, subprotocols=[SUBPROTOCOL], max_size=None, max_queue=None) as ws:
        if ws.subprotocol != SUBPROTOCOL:
            fail(f"server chose subprotocol {ws.subprotocol!r}")
        while not got["channels"]:
            msg = json.loads(await ws.recv())
            if msg["op"] == "serverInfo":
                got["server_info"] = msg
            elif msg["op"] == "advertise":
                got["channels"] = msg["channels"]
        if got["server_info"] is None:
            fail("advertise came before serverInfo")
        subs = [{"id": 100 + i, "channelId": c["id"]} for i, c in enumerate(got["channels"])]
        topic_of = {100 + i: c["topic"] for i, c in enumerate(got["channels"])}
        await ws.send(json.dumps({"op": "subscribe", "subscriptions": subs}))
        print("subscribed", flush=True)
        msgs = {c["topic"]: [] for c in got["channels"]}
        async for m in ws:
            if isinstance(m, str):
                got["statuses"].append(json.loads(m))
                continue
            if m[0] != 1:
                fail(f"unexpected binary opcode {m[0]}")
            sub, log_time = struct.unpack_from("<IQ", m, 1)
            if sub not in topic_of:
                fail(f"message for unknown subscription {sub}")
            msgs[topic_of[sub]].append([log_time, m[13:].decode()])
        got["close"] = [ws.close_code, ws.close_reason]
        got["messages"] = msgs
    with open(out_path, "w") as f:
        json.dump(got, f)


def check(out_path, log_path, min_fraction, first_pass):
    try:
        from mcap.reader import make_reader
    except ImportError:  # pragma: no cover
        fail("the PyPI package `mcap` is not installed (pip install -r tests/requirements.txt)")
    with open(out_path) as f:
        got = json.load(f)
    log = {}
    chans = {}
    with open(log_path, "rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        if summary is None:
            fail(f"{log_path}: no summary section")
        for channel in summary.channels.values():
            chans[channel.topic] = (channel, summary.schemas[channel.schema_id])
            log[channel.topic] = {}
        for schema, channel, message in reader.iter_messages():
            # A tick may hold several messages of one topic (/fault: one per faulted sample).
            log[channel.topic].setdefault(message.log_time, []).append(message.data.decode())
    adv = {c["topic"]: c for c in got["channels"]}
    if sorted(adv) != sorted(chans):
        fail(f"advertised topics {sorted(adv)} != the log's {sorted(chans)}")
    for topic, (channel, schema) in chans.items():
        a = adv[topic]
        want = {
            "encoding": channel.message_encoding,
            "schemaName": schema.name,
            "schemaEncoding": schema.encoding,
            "schema": schema.data.decode(),
        }
        for k, v in want.items():
            if a.get(k) != v:
                fail(f"{topic}: advertised {k} {a.get(k)!r:.80} != the log's {v!r:.80}")
    meta = got["server_info"].get("metadata", {})
    for k in ("bench_version", "scenario_name", "seed", "mode"):
        if k not in meta:
            fail(f"serverInfo metadata lacks {k}")
    for topic in sorted(chans):
        want = log.get(topic, {})
        recv = got["messages"].get(topic, [])
        if first_pass:
            recv = [m for m in recv if m[0] in want]
        # Messages received per log time; the i-th of a log time is the log's i-th.
        seen = {}
        for log_time, text in recv:
            if log_time not in want:
                fail(f"{topic}: received a message at log time {log_time} that the log does not have")
            i = seen.get(log_time, 0)
            if i >= len(want[log_time]):
                fail(f"{topic}: log time {log_time} received twice")
            if text != want[log_time][i]:
                fail(f"{topic}: the message at log time {log_time} differs from the log's:\n{text}\n{want[log_time][i]}")
            seen[log_time] = i + 1
            json.loads(text)
        if not want and recv:
            fail(f"{topic}: received {len(recv)} messages; the log has none")
        n_seen = sum(seen.values())
        n_want = sum(len(v) for v in want.values())
        frac = n_seen / n_want if n_want else 1.0
        print(f"{topic}: received {n_seen} of {n_want} messages ({100 * frac:.1f} %), equal to the log")
        if frac < min_fraction:
            fail(f"{topic}: received {n_seen} of {n_want} messages, under {100 * min_fraction:.0f} %")


def stall(host, port):
    s = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
    s.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 4096)
    s.connect((host, port))
    key = base64.b64encode(os.urandom(16)).decode()
    s.sendall(
        (
            f"GET / HTTP/1.1\r\nHost: {host}:{port}\r\nUpgrade: websocket\r\nConnection: Upgrade\r\n"
            f"Sec-WebSocket-Key: {key}\r\nSec-WebSocket-Version: 13\r\n"
            f"Sec-WebSocket-Protocol: {SUBPROTOCOL}\r\n\r\n"
        ).encode()
    )
    buf = b""
    while b"\r\n\r\n" not in buf:
        chunk = s.recv(1)
        if not chunk:
            fail("closed during the handshake")
        buf += chunk
    if not buf.startswith(b"HTTP/1.1 101"):
        fail(f"handshake refused: {buf!r}")

    def read_exact(n):
        out = b""
        while len(out) < n:
            c = s.recv(n - len(out))
            if not c:
                fail("closed")
            out += c
        return out

    def read_frame():
        b0, b1 = read_exact(2)
        n = b1 & 0x7F
        if n == 126:
            (n,) = struct.unpack(">H", read_exact(2))
        elif n == 127:
            (n,) = struct.unpack(">Q", read_exact(8))
        return b0 & 0x0F, read_exact(n)

    channels = None
    while channels is None:
        op, payload = read_frame()
        if op == 1:
            msg = json.loads(payload)
            if msg["op"] == "advertise":
                channels = msg["channels"]
    body = json.dumps(
        {"op": "subscribe", "subscriptions": [{"id": i, "channelId": c["id"]} for i, c in enumerate(channels)]}
    ).encode()
    mask = os.urandom(4)
    n = len(body)
    head = bytes([0x81]) + (bytes([0x80 | n]) if n < 126 else bytes([0x80 | 126]) + struct.pack(">H", n))
    s.sendall(head + mask + bytes(b ^ mask[i % 4] for i, b in enumerate(body)))
    print("subscribed", flush=True)
    # Never read the socket again: wait until the test closes our stdin.
    sys.stdin.read()
    s.close()


def main():
    args = sys.argv[1:]
    if len(args) == 3 and args[0] == "receive":
        asyncio.run(receive(args[1], args[2]))
    elif len(args) >= 3 and args[0] == "check":
        frac = 0.95
        if "--min-fraction" in args:
            frac = float(args[args.index("--min-fraction") + 1])
        check(args[1], args[2], frac, "--first-pass" in args)
    elif len(args) == 3 and args[0] == "stall":
        stall(args[1], int(args[2]))
    else:
        fail(__doc__)


if __name__ == "__main__":
    main()
