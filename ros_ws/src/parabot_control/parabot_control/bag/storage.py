"""
The MCAP storage of a bag: one file walked record by record, damage found and stepped over.

rosbag2_storage_mcap's part: the mcap library parses the records (Schema, Channel, Message,
Chunk, the summary); this module frames them and decides what is damaged.

Framing. A record is `opcode (1 byte) + length (u64) + body`. A record is taken as framed
when its opcode is an MCAP opcode (0x01-0x0F), it ends inside the file, and, for the records
whose fields fix their size (header, schema, channel, chunk, message index, metadata, data
end, footer), the length equals what the fields add up to; a footer must sit right before
the closing magic.

Damage. A chunk whose CRC or decompression fails is reported and skipped (its length is
intact: the walk goes on after it). A record that is not framed has a damaged length (its
own, or that of the record before it). For a chunk whose length field disagrees with its
fields, the fields' length is tried first: if the chunk then passes its CRC and a framed
record follows, it is read whole. Otherwise the walk resynchronises: it scans forward for
the first offset where an opcode byte is followed by a length below 4 GiB (one regular
expression over the memory-mapped file), and accepts it only if the record there is framed
and confirmed: a chunk whose CRC of its uncompressed records matches, a footer before the
closing magic, or any other record followed by a second framed record. The report names the
record (chunk k of n where the summary indexes it), the byte offset and how many bytes were
skipped. A finished file's summary section is trusted only if its CRC (footer) matches.
"""

from dataclasses import dataclass
import io
import mmap
import re
import struct
from typing import Dict, List, Optional
import zlib

from mcap.data_stream import ReadDataStream
from mcap.opcode import Opcode
from mcap.reader import make_reader
from mcap.records import Channel, Chunk, Message, Schema
from mcap.stream_reader import breakup_chunk, MAGIC_SIZE

PROFILE = 'ros2'
MCAP_MAGIC = bytes((137, 77, 67, 65, 80, 48, 13, 10))
MAX_PROBLEMS_PER_FILE = 20
FOOTER_SIZE = 1 + 8 + 20
# An MCAP opcode followed by a length below 4 GiB: the resynchronisation candidates.
_CANDIDATE = re.compile(rb'(?=[\x01-\x0f][\x00-\xff]{4}\x00\x00\x00\x00)', re.DOTALL)
_NAMES = {Opcode.HEADER: 'header', Opcode.FOOTER: 'footer', Opcode.SCHEMA: 'schema',
          Opcode.CHANNEL: 'channel', Opcode.MESSAGE: 'message', Opcode.CHUNK: 'chunk',
          Opcode.MESSAGE_INDEX: 'message index', Opcode.CHUNK_INDEX: 'chunk index',
          Opcode.ATTACHMENT: 'attachment', Opcode.ATTACHMENT_INDEX: 'attachment index',
          Opcode.STATISTICS: 'statistics', Opcode.METADATA: 'metadata',
          Opcode.METADATA_INDEX: 'metadata index', Opcode.SUMMARY_OFFSET: 'summary offset',
          Opcode.DATA_END: 'data end'}


@dataclass(frozen=True)
class BagProblem:
    """A part of a file that could not be read: where, and why."""

    file: str
    offset: int
    message: str
    topic: str = ''

    def __str__(self):
        where = f'{self.file} at byte offset {self.offset}'
        return f'{where}: {self.topic + ": " if self.topic else ""}{self.message}'


@dataclass
class FileSummary:
    """What a finished file's summary section says (trusted only when its CRC matches)."""

    schemas: Dict[int, Schema]
    channels: Dict[int, Channel]
    chunk_offsets: List[int]        # chunk_start_offset of each chunk index, ascending


def describe(exc) -> str:
    """Return 'ExcType: text' of an exception (its type alone if it has no text)."""
    text = str(exc) or type(exc).__name__
    return f'{type(exc).__name__}: {text}' if str(exc) else text


def read_summary(path):
    """
    Return (FileSummary or None, offset, problem text or '') of one .mcap file.

    None without a problem for a file without a summary or without a footer (truncated: the
    walk reports that); a summary whose CRC does not match the footer's is not used and is
    reported.
    """
    try:
        with open(path, 'rb') as fh:
            size = fh.seek(0, io.SEEK_END)
            if size < 2 * MAGIC_SIZE + FOOTER_SIZE:
                return None, 0, ''
            footer_at = size - MAGIC_SIZE - FOOTER_SIZE
            fh.seek(footer_at)
            tail = fh.read(FOOTER_SIZE + MAGIC_SIZE)
            if tail[FOOTER_SIZE:] != MCAP_MAGIC or tail[0] != Opcode.FOOTER:
                return None, 0, ''
            summary_start, _, crc = struct.unpack_from('<QQI', tail, 9)
            if summary_start == 0:
                return None, 0, ''
            if not MAGIC_SIZE <= summary_start <= footer_at:
                return None, footer_at, (f'footer: summary start {summary_start} is outside '
                                         f'the file; the summary is not used')
            if crc:
                fh.seek(summary_start)
                covered = fh.read(size - MAGIC_SIZE - 4 - summary_start)
                if zlib.crc32(covered) != crc:
                    return None, summary_start, ('summary section damaged (its CRC does not '
                                                 "match the footer's); read without it")
            fh.seek(0)
            summary = make_reader(fh).get_summary()
    except Exception as exc:
        return None, 0, f'summary section unreadable ({describe(exc)}); read without it'
    if summary is None:
        return None, 0, ''
    offsets = sorted(c.chunk_start_offset for c in summary.chunk_indexes)
    return FileSummary(dict(summary.schemas), dict(summary.channels), offsets), 0, ''


def _expected_length(buf, opcode, b):
    """
    Return the body length a record's own fields add up to (None: they do not fix it).

    `b` is the offset of the body; -1 when the fields run past the end of the buffer.
    """
    u32 = struct.Struct('<I').unpack_from
    try:
        if opcode == Opcode.FOOTER:
            return 20
        if opcode == Opcode.DATA_END:
            return 4
        if opcode in (Opcode.HEADER, Opcode.METADATA):       # string, string or map
            n = u32(buf, b)[0]
            return 8 + n + u32(buf, b + 4 + n)[0]
        if opcode == Opcode.SCHEMA:                          # u16, string, string, bytes
            n = u32(buf, b + 2)[0]
            e = u32(buf, b + 6 + n)[0]
            return 14 + n + e + u32(buf, b + 10 + n + e)[0]
        if opcode == Opcode.CHANNEL:                         # u16, u16, string, string, map
            t = u32(buf, b + 4)[0]
            m = u32(buf, b + 8 + t)[0]
            return 16 + t + m + u32(buf, b + 12 + t + m)[0]
        if opcode == Opcode.CHUNK:        # u64 x3, u32 crc, string compression, u64 + records
            c = u32(buf, b + 28)[0]
            return 40 + c + struct.unpack_from('<Q', buf, b + 32 + c)[0]
        if opcode == Opcode.MESSAGE_INDEX:                   # u16, u32 + (u64, u64) pairs
            n = u32(buf, b + 2)[0]
            return 6 + n if n % 16 == 0 else -1
    except struct.error:
        return -1
    return None


def frame_reason(buf, off, size) -> str:
    """Return '' if a framed record starts at `off` (see the module text), else why not."""
    if off + 9 > size:
        return 'the file ends inside a record header (truncated)'
    opcode, length = struct.unpack_from('<BQ', buf, off)
    if opcode not in _NAMES:
        return f'no record starts here (byte 0x{opcode:02x} is not an MCAP opcode)'
    end = off + 9 + length
    if end > size:
        return (f'its length field says {length} bytes, running past the end of the file at '
                f'{size} (truncated, or a corrupt length)')
    expected = _expected_length(buf, opcode, off + 9)
    if expected is not None and expected != length:
        return (f'its length field says {length} bytes but its own fields '
                + (f'add up to {expected}' if expected >= 0 else 'do not fit in it')
                + ' (a damaged length)')
    if opcode == Opcode.FOOTER and (end + MAGIC_SIZE != size or
                                    buf[end:end + MAGIC_SIZE] != MCAP_MAGIC):
        return 'a footer that is not at the end of the file'
    return ''


def _chunk_ok(buf, off, length) -> bool:
    """
    Check a chunk body and its records' CRC.

    True if the chunk body at `off` (record start) parses and its records' CRC matches.
    """
    try:
        chunk = Chunk.read(ReadDataStream(io.BytesIO(buf[off + 9:off + 9 + length])))
        if chunk.uncompressed_crc == 0:
            return False
        breakup_chunk(chunk, validate_crc=True)
        return True
    except Exception:
        return False


def _confirmed(buf, off, size) -> bool:
    """Return whether a framed record starts at `off` and is confirmed (see the module text)."""
    if frame_reason(buf, off, size):
        return False
    opcode, length = struct.unpack_from('<BQ', buf, off)
    if opcode == Opcode.FOOTER:
        return True
    if opcode == Opcode.CHUNK and _chunk_ok(buf, off, length):
        return True
    return not frame_reason(buf, off + 9 + length, size)


def resync(buf, off, size) -> Optional[int]:
    """Return the offset of the first confirmed record after `off`, or None."""
    pos = off + 1
    while True:
        match = _CANDIDATE.search(buf, pos)
        if match is None:
            return None
        pos = match.start()
        if _confirmed(buf, pos, size):
            return pos
        pos += 1


def _parse_record(opcode, body):
    stream = ReadDataStream(io.BytesIO(body))
    if opcode == Opcode.SCHEMA:
        return Schema.read(stream)
    if opcode == Opcode.CHANNEL:
        return Channel.read(stream)
    if opcode == Opcode.MESSAGE:
        return Message.read(stream, len(body))
    return Chunk.read(stream)


class McapScan:
    """
    Walks one .mcap file: yields (record offset, Schema | Channel | Message) in file order.

    Records inside a chunk carry the chunk's offset. Every damaged part becomes one call of
    `report(offset, text)`; at most MAX_PROBLEMS_PER_FILE per file, then the rest is skipped.
    `chunk_offsets` (from the summary) lets a report say "chunk k of n".
    """

    def __init__(self, path, report, chunk_offsets=()):
        self.path = path
        self._report_to = report
        self._chunks = {o: k for k, o in enumerate(chunk_offsets)}
        self._n_chunks = len(self._chunks)
        self.reported = 0

    def _report(self, offset, text):
        self.reported += 1
        self._report_to(offset, text)

    def _name(self, buf, off, size):
        if off in self._chunks:
            return f'chunk {self._chunks[off] + 1} of {self._n_chunks}'
        if off + 1 <= size and buf[off] in _NAMES:
            return f'{_NAMES[buf[off]]} record (opcode 0x{buf[off]:02x})'
        return 'record'

    def records(self):
        with open(self.path, 'rb') as fh:
            magic = fh.read(MAGIC_SIZE)
            size = fh.seek(0, io.SEEK_END)
            if size < MAGIC_SIZE + 9:
                self._report(0, 'not an MCAP file (bad magic)')
                return
            buf = mmap.mmap(fh.fileno(), 0, access=mmap.ACCESS_READ)
            try:
                if magic != MCAP_MAGIC:
                    # A damaged magic before a framed header record: read on, say so.
                    if buf[MAGIC_SIZE] != Opcode.HEADER or frame_reason(buf, MAGIC_SIZE, size):
                        self._report(0, 'not an MCAP file (bad magic)')
                        return
                    self._report(0, 'damaged leading magic (a framed header record follows '
                                 'it: read on)')
                yield from self._walk(buf, size)
            finally:
                try:
                    buf.close()
                except BufferError:        # a slice still referenced: freed with it
                    pass

    def _read_by_fields(self, buf, off, size):
        """
        Return the length of a chunk whose length field is damaged, read by its fields.

        A chunk whose length field is damaged: its fields' length if that reads whole.
        """
        if buf[off] != Opcode.CHUNK:
            return None
        expected = _expected_length(buf, Opcode.CHUNK, off + 9)
        if expected is None or expected < 0 or off + 9 + expected > size:
            return None
        if _chunk_ok(buf, off, expected) and not frame_reason(buf, off + 9 + expected, size):
            return expected
        return None

    def _walk(self, buf, size):
        off = MAGIC_SIZE
        prev = None
        while True:
            if self.reported >= MAX_PROBLEMS_PER_FILE:
                self._report(off, 'too many damaged records; rest of file skipped')
                return
            if off >= size:
                self._report(off, 'file ends without a footer (truncated: the recording was '
                             'killed or the copy is incomplete)')
                return
            reason = frame_reason(buf, off, size)
            length = None
            if reason:
                name = self._name(buf, off, size)
                length = self._read_by_fields(buf, off, size)
                if length is not None:
                    self._report(off, f'{name}: {reason}; read by its own fields '
                                 f'({length} bytes, CRC matches)')
                else:
                    nxt = resync(buf, off, size)
                    if buf[off] not in _NAMES and prev is not None:
                        reason += (f': the length of the {self._name(buf, prev, size)} at '
                                   f'byte offset {prev} is damaged')
                    if nxt is None:
                        self._report(off, f'{name}: {reason}; no valid record after it: the '
                                     f'rest of the file ({size - off} bytes) is skipped')
                        return
                    self._report(off, f'{name}: {reason}; skipped {nxt - off} bytes to the '
                                 f'next valid record ({_NAMES[buf[nxt]]}, opcode '
                                 f'0x{buf[nxt]:02x}) at byte offset {nxt}')
                    prev, off = None, nxt
                    continue
            opcode = buf[off]
            if length is None:
                length = struct.unpack_from('<Q', buf, off + 1)[0]
            rec_off, prev = off, off
            off += 9 + length
            if opcode == Opcode.FOOTER:
                return
            if opcode not in (Opcode.SCHEMA, Opcode.CHANNEL, Opcode.MESSAGE, Opcode.CHUNK):
                continue    # header, indexes, summary, metadata, attachments: not needed
            body = buf[rec_off + 9:off]
            try:
                record = _parse_record(opcode, body)
            except Exception as exc:
                self._report(rec_off, f'unreadable record (opcode 0x{opcode:02x}, {length} '
                             f'bytes): {describe(exc)}')
                continue
            if isinstance(record, Chunk):
                try:
                    inner = breakup_chunk(record, validate_crc=True)
                except Exception as exc:
                    kind = record.compression or 'uncompressed'
                    name = self._name(buf, rec_off, size)
                    self._report(rec_off, f'damaged chunk ({kind}, log times '
                                 f'{record.message_start_time}..{record.message_end_time} ns'
                                 f'{", " + name if name.startswith("chunk ") else ""}) '
                                 f'skipped: {describe(exc)}')
                    continue
            else:
                inner = [record]
            for r in inner:
                yield rec_off, r
