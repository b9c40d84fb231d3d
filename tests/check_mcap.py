#!/usr/bin/env python3
"""Independent check of a qcbench run log with the PyPI `mcap` package.

    python3 tests/check_mcap.py RUN.mcap --ticks N [--jsonschema]

Reads the file with mcap's own reader (CRCs validated), decodes every message of every channel
through a JSON decoder factory plugged into mcap's `iter_decoded_messages`, and checks each
decoded message against the channel's embedded JSON schema: every key is a declared property,
every required property is present, every value has its declared type, and each number field
that is left out (NaN/inf) has its IEEE-754 bits under `nonfinite`. With --jsonschema it also
validates every message with the `jsonschema` package (Draft 2020-12).

Counts: N messages on each of /plant /meas /estimate /command, with ticks 0..N-1 in order;
N on /timing if the channel has messages; exactly 1 on /summary. Also checks the `qcbench`
metadata and the two scenario attachments. Exits 1 with a message naming the problem.
"""

import argparse
import json
import math
import struct
import sys

try:
    from mcap.decoder import DecoderFactory
    from mcap.reader import make_reader
except ImportError:  # pragma: no cover
    sys.exit("check_mcap: the PyPI package `mcap` is not installed (pip install mcap)")

PHYSICS = ["/plant", "/meas", "/estimate", "/command"]
TIMING = "/timing"
SUMMARY = "/summary"
TICK_NS = 1_000_000


class Failure(Exception):
    pass


class JsonDecoderFactory(DecoderFactory):
    """Decodes `json` messages whose schema is `jsonschema` (or absent)."""

    def decoder_for(self, message_encoding, schema):
        if message_encoding != "json":
            return None
        if schema is not None and schema.encoding not in ("jsonschema", ""):
            return None
        return lambda data: json.loads(data)


def type_ok(value, want):
    if want == "number":
        return isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)
    if want == "integer":
        return isinstance(value, int) and not isinstance(value, bool)
    if want == "string":
        return isinstance(value, str)
    if want == "object":
        return isinstance(value, dict)
    if want == "boolean":
        return isinstance(value, bool)
    if want == "array":
        return isinstance(value, list)
    if want == "null":
        return value is None
    raise Failure(f"schema uses an unsupported type {want!r}")


def check_object(obj, schema, where):
    """Field names and types of `obj` against an object schema (our subset of JSON Schema)."""
    if not isinstance(obj, dict):
        raise Failure(f"{where}: expected a JSON object, got {type(obj).__name__}")
    props = schema.get("properties")
    if props is None:
        raise Failure(f"{where}: the schema has no `properties`")
    for key in schema.get("required", []):
        if key not in obj:
            raise Failure(f"{where}: required field `{key}` is missing")
    for key, value in obj.items():
        if key not in props:
            if schema.get("additionalProperties", True) is False:
                raise Failure(f"{where}: field `{key}` is not in the schema")
            continue
        p = props[key]
        want = p.get("type")
        if want is not None and not type_ok(value, want):
            raise Failure(f"{where}: field `{key}` = {value!r} is not of type {want}")
        if want == "integer":
            if "minimum" in p and value < p["minimum"]:
                raise Failure(f"{where}: field `{key}` = {value} is below {p['minimum']}")
            if "maximum" in p and value > p["maximum"]:
                raise Failure(f"{where}: field `{key}` = {value} is above {p['maximum']}")
        if want == "object":
            check_object(value, p, f"{where}.{key}")
    # qcbench convention: a number field is left out iff its bits are in `nonfinite`.
    nonfinite = obj.get("nonfinite", {})
    for key, p in props.items():
        if p.get("type") != "number":
            continue
        present, bits = key in obj, nonfinite.get(key)
        if present and bits is not None:
            raise Failure(f"{where}: `{key}` is given both as a number and in `nonfinite`")
        if not present and bits is None:
            raise Failure(f"{where}: number field `{key}` is missing (and not in `nonfinite`)")
        if bits is not None:
            if len(bits) != 16:
                raise Failure(f"{where}: nonfinite.{key} = {bits!r} is not 16 hex digits")
            x = struct.unpack("<d", struct.pack("<Q", int(bits, 16)))[0]
            if math.isfinite(x):
                raise Failure(f"{where}: nonfinite.{key} = {bits} is a finite number")


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("path")
    ap.add_argument("--ticks", type=int, required=True, help="expected number of ticks N")
    ap.add_argument("--jsonschema", action="store_true", help="also validate with the jsonschema package")
    args = ap.parse_args()

    validators = {}
    if args.jsonschema:
        try:
            import jsonschema
        except ImportError:
            raise Failure("--jsonschema needs the PyPI package `jsonschema` (pip install jsonschema)")

    with open(args.path, "rb") as f:
        reader = make_reader(f, validate_crcs=True, decoder_factories=[JsonDecoderFactory()])
        summary = reader.get_summary()
        if summary is None:
            raise Failure("the file has no summary section (truncated or unfinished)")
        schemas = {}
        for sid, s in summary.schemas.items():
            if s.encoding != "jsonschema":
                raise Failure(f"schema {s.name} has encoding {s.encoding!r}, expected jsonschema")
            schemas[sid] = json.loads(s.data)
            if args.jsonschema:
                jsonschema.Draft202012Validator.check_schema(schemas[sid])
                validators[sid] = jsonschema.Draft202012Validator(schemas[sid])
        topics = {c.topic: c for c in summary.channels.values()}
        for t in PHYSICS + [TIMING, SUMMARY]:
            if t not in topics:
                raise Failure(f"channel {t} is missing")
            if topics[t].message_encoding != "json":
                raise Failure(f"channel {t} has message encoding {topics[t].message_encoding!r}")

        counts = {}
        next_tick = {}
        for schema, channel, message, decoded in reader.iter_decoded_messages(log_time_order=False):
            topic = channel.topic
            n = counts.get(topic, 0)
            where = f"{topic} message #{n} (log_time {message.log_time})"
            sch = schemas.get(channel.schema_id)
            if sch is None:
                raise Failure(f"{where}: channel has no schema")
            check_object(decoded, sch, where)
            if args.jsonschema:
                errors = sorted(validators[channel.schema_id].iter_errors(decoded), key=str)
                if errors:
                    raise Failure(f"{where}: jsonschema: {errors[0].message}")
            if topic in PHYSICS or topic == TIMING:
                want = next_tick.get(topic, 0)
                if decoded["tick"] != want:
                    raise Failure(f"{where}: tick {decoded['tick']}, expected tick {want} (missing or repeated message)")
                if message.log_time != want * TICK_NS:
                    raise Failure(f"{where}: log_time is not tick x 1 ms")
                next_tick[topic] = want + 1
            counts[topic] = n + 1

        for t in PHYSICS:
            if counts.get(t, 0) != args.ticks:
                raise Failure(f"{t} has {counts.get(t, 0)} messages, expected {args.ticks}")
        if counts.get(TIMING, 0) not in (0, args.ticks):
            raise Failure(f"{TIMING} has {counts[TIMING]} messages, expected {args.ticks} (or none)")
        if counts.get(SUMMARY, 0) != 1:
            raise Failure(f"{SUMMARY} has {counts.get(SUMMARY, 0)} messages, expected 1")
        stats = summary.statistics
        for cid, c in summary.channels.items():
            if stats.channel_message_counts.get(cid, 0) != counts.get(c.topic, 0):
                raise Failure(f"summary statistics disagree with the data for {c.topic}")

        meta = {m.name: m.metadata for m in reader.iter_metadata()}
        q = meta.get("qcbench")
        if q is None:
            raise Failure("no `qcbench` metadata record")
        for key in ("bench_version", "scenario_name", "seed", "mode", "log_format"):
            if key not in q:
                raise Failure(f"the qcbench metadata has no `{key}`")
        if "summary" not in meta:
            raise Failure("no `summary` metadata record")
        json.loads(meta["summary"]["json"])
        names = {a.name for a in reader.iter_attachments()}
        for a in ("scenario.toml", "scenario.resolved.toml"):
            if a not in names:
                raise Failure(f"attachment {a} is missing")

    total = sum(counts.values())
    print(f"check_mcap: {args.path}: OK: {total} messages decoded and checked against their schemas;")
    for t in sorted(counts):
        print(f"  {t:<10} {counts[t]:>9}")


if __name__ == "__main__":
    try:
        main()
    except Failure as e:
        sys.exit(f"check_mcap: FAILED: {e}")
    except Exception as e:  # the mcap reader's own errors: bad magic, truncated, CRC, ...
        sys.exit(f"check_mcap: FAILED: cannot read {sys.argv[1] if len(sys.argv) > 1 else 'the file'}: {type(e).__name__}: {e}")
