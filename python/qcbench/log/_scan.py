"""Reader, phase 1: the file read with the official ``mcap`` package (CRCs validated). Keeps
the schemas, channels, metadata, attachments and statistics, and per channel the raw message
payloads and log times (decoded later, a topic at a time).

A complete file is read through its summary section and chunk indexes (mcap's seeking reader,
which skips the message indexes: ~1.5x faster than reading every record), with the data
section's CRC checked as the bench does. A file without one (cut, or never finished) is read
record by record (mcap's stream reader), and how the stream ends tells a cut file from a
damaged one, as the bench's reader does: a file that does not end with the MCAP magic and whose
last record is cut (the reader reaches the end of the file inside it, or it claims more bytes
than the file holds) is truncated, and the records before the cut are kept; any other error is
a damaged file.
"""

import os
import struct
import zlib

import zstandard
from mcap.exceptions import McapError, RecordLengthLimitExceeded
from mcap.reader import FOOTER_SIZE, SeekingReader
from mcap.records import Attachment, Channel, DataEnd, Footer, Message, Metadata, Schema, Statistics
from mcap.stream_reader import StreamReader

from ._errors import LogError

# What a cut or damaged file makes the mcap reader raise (CRC errors are ValueErrors).
_READ_ERRORS = (McapError, ValueError, struct.error, zlib.error, zstandard.ZstdError, EOFError)

MAGIC = b"\x89MCAP0\r\n"
SCENARIO_GIVEN = "scenario.toml"
SCENARIO_RESOLVED = "scenario.resolved.toml"


class Scanned:
    """What the pass over the file found."""

    def __init__(self, path, size, intact):
        self.path = path
        self.size = size
        self.intact = intact
        self.truncated = False
        self.schemas = {}  # id -> Schema
        self.channels = {}  # id -> Channel
        self.payloads = {}  # channel id -> [bytes]
        self.log_times = {}  # channel id -> [int]
        self.metadata = {}  # name -> dict
        self.attachments = {}  # name -> bytes
        self.statistics = None
        self.data_end = False
        self.records = 0


def _open(path):
    try:
        size = os.path.getsize(path)
        f = open(path, "rb")
    except OSError as e:
        raise LogError(path, "io", f"cannot open the log: {e.strerror or e}") from None
    head = f.read(len(MAGIC))
    if head != MAGIC:
        f.close()
        raise LogError(path, "not-mcap", "it does not start with the MCAP magic")
    intact = False
    if size >= 2 * len(MAGIC):
        f.seek(size - len(MAGIC))
        intact = f.read(len(MAGIC)) == MAGIC
    f.seek(0)
    return f, size, intact


def scan(path):
    """Reads the file once; returns a :class:`Scanned`."""
    f, size, intact = _open(path)
    with f:
        if intact:
            sc = _scan_indexed(f, path, size)
            if sc is not None:
                return sc
            f.seek(0)
        return _scan_stream(f, path, size, intact)


def _scan_stream(f, path, size, intact):
    """Every record in file order (a cut file: those before the cut)."""
    sc = Scanned(path, size, intact)
    reader = StreamReader(f, validate_crcs=True, record_size_limit=max(size, 64))
    try:
        _read_records(reader, sc)
    except LogError:
        raise
    except MemoryError:
        raise LogError(path, "damaged", "a record claims more memory than the machine has") from None
    except _READ_ERRORS as e:  # a cut or a damaged file
        # A cut file fails on its last record, the one the cut is in: the reader has reached
        # the end of the file (or the record claims more bytes than the file holds).
        at_end = f.tell() >= size or isinstance(e, RecordLengthLimitExceeded)
        if intact or not at_end:
            detail = str(e) or type(e).__name__
            raise LogError(path, "damaged", f"{detail} (after {sc.records} records)") from None
        sc.truncated = True
    if not intact:
        sc.truncated = True
    return sc


DATA_END_OPCODE = 0x0F
DATA_END_LEN = 1 + 8 + 4  # opcode, record length, data section CRC


def _scan_indexed(f, path, size):
    """A complete file through its summary section and chunk indexes; None if it has none (or
    its data section does not end where writers put its DataEnd record): read it linearly."""
    sc = Scanned(path, size, True)
    try:
        reader = SeekingReader(f, validate_crcs=True)
        summary = reader.get_summary()
        footer = _footer(f)
        if summary is None or not summary.chunk_indexes or not _data_crc_ok(f, path, footer.summary_start):
            return None
        sc.schemas, sc.channels, sc.statistics = dict(summary.schemas), dict(summary.channels), summary.statistics
        for cid in sc.channels:
            sc.payloads[cid], sc.log_times[cid] = [], []
        for m in reader.iter_metadata():
            sc.metadata[m.name] = dict(m.metadata)
        for a in reader.iter_attachments():
            sc.attachments[a.name] = a.data
        payloads, log_times = sc.payloads, sc.log_times
        for _, _, msg in reader.iter_messages(log_time_order=False):
            payloads[msg.channel_id].append(msg.data)
            log_times[msg.channel_id].append(msg.log_time)
            sc.records += 1
    except _READ_ERRORS as e:
        raise LogError(path, "damaged", str(e) or type(e).__name__) from None
    except KeyError as e:
        raise LogError(path, "content", f"a message refers to channel {e}, which the summary does not define") from None
    sc.data_end = True
    return sc


def _footer(f):
    """The file's Footer record (just before the end magic), read with mcap's record reader."""
    f.seek(-(FOOTER_SIZE + len(MAGIC)), os.SEEK_END)
    footer = next(StreamReader(f, skip_magic=True).records)
    if not isinstance(footer, Footer):
        raise McapError(f"expected the footer at the end of the file, found {type(footer).__name__}")
    return footer


def _data_crc_ok(f, path, summary_start):
    """Checks the data section's CRC (the DataEnd record's) as the bench's reader does; False
    when the DataEnd record is not just before the summary section (then the linear reader,
    which finds it wherever it is, decides)."""
    if summary_start < len(MAGIC) + DATA_END_LEN:
        return False
    f.seek(summary_start - DATA_END_LEN)
    rec = f.read(DATA_END_LEN)
    opcode, length, crc = struct.unpack("<BQI", rec)
    if opcode != DATA_END_OPCODE or length != 4:
        return False
    if crc != 0:
        f.seek(0)
        left, have = summary_start - DATA_END_LEN, 0
        while left > 0:
            block = f.read(min(left, 1 << 22))
            if not block:
                raise LogError(path, "damaged", "the file ends inside its data section")
            have = zlib.crc32(block, have)
            left -= len(block)
        if have != crc:
            raise LogError(
                path, "damaged", f"crc validation failed in the data section, expected: {crc}, calculated: {have}"
            )
    return True


def _read_records(reader, sc):
    payloads, log_times = sc.payloads, sc.log_times
    message = Message
    for rec in reader.records:
        sc.records += 1
        if type(rec) is message:
            ch = rec.channel_id
            try:
                payloads[ch].append(rec.data)
                log_times[ch].append(rec.log_time)
            except KeyError:
                raise LogError(
                    sc.path,
                    "content",
                    f"a message refers to channel {ch}, which is not defined before it",
                ) from None
        elif isinstance(rec, Channel):
            sc.channels[rec.id] = rec
            payloads.setdefault(rec.id, [])
            log_times.setdefault(rec.id, [])
        elif isinstance(rec, Schema):
            sc.schemas[rec.id] = rec
        elif isinstance(rec, Metadata):
            sc.metadata[rec.name] = dict(rec.metadata)
        elif isinstance(rec, Attachment):
            sc.attachments[rec.name] = rec.data
        elif isinstance(rec, Statistics):
            sc.statistics = rec
        elif isinstance(rec, DataEnd):
            sc.data_end = True
