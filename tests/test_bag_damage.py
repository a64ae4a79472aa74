"""
Bags under damage (issue 16.5, 16.7): every chunk and every length field damaged in turn.

The bag is written here with bag.BagWriter (two topics, 150 messages in 7 chunks). What each chunk
holds comes from the undamaged file itself, read with the mcap library: its chunk index
(offsets) and each chunk record opened with mcap's Chunk parser; the top-level records are
walked with the MCAP framing of the specification (opcode u8, length u64 little endian).
Expected: no exception, every message of every intact chunk read, nothing read that was not
written, and the damage reported.
"""

import io
import os
import random
import struct
import subprocess
import sys

from mcap.data_stream import ReadDataStream
from mcap.reader import make_reader
from mcap.records import Chunk, Message
from mcap.stream_reader import breakup_chunk
from parabot_control import bag
import pytest
from rclpy.qos import QoSProfile
from rclpy.serialization import serialize_message
from sensor_msgs.msg import JointState
from std_msgs.msg import String
import yaml

T0 = 1_700_000_000_000_000_000
CHUNK_OPCODE = 0x06


def _write(bag_dir, compression='zstd', n=120):
    """Two topics; log times unique (a message is identified by topic and log time)."""
    with bag.BagWriter(bag_dir, chunk_size_bytes=2048, compression=compression) as w:
        w.add_topic('/joint_states', 'sensor_msgs/msg/JointState', [QoSProfile(depth=10)])
        w.add_topic('/note', 'std_msgs/msg/String', [QoSProfile(depth=10)])
        for k in range(n):
            js = JointState(name=['joint1', 'joint2'], position=[0.01 * k, -0.5])
            w.write('/joint_states', serialize_message(js), T0 + 2 * k * 1_000_000)
            if k % 4 == 0:
                w.write('/note', serialize_message(String(data=f'note {k}')),
                        T0 + (2 * k + 1) * 1_000_000)
    return bag_dir / f'{bag_dir.name}_0.mcap'


def _top_level_records(data):
    """[(offset, opcode, length)] of the records between the two magics."""
    out, off = [], 8
    while off < len(data) - 8:
        opcode, length = struct.unpack_from('<BQ', data, off)
        out.append((off, opcode, length))
        off += 9 + length
    assert off == len(data) - 8
    return out


class Layout:
    """The undamaged file: its records, its chunks and the messages each chunk holds."""

    def __init__(self, path):
        self.data = path.read_bytes()
        self.records = _top_level_records(self.data)
        with open(path, 'rb') as f:
            summary = make_reader(f).get_summary()
        topics = {c.id: c.topic for c in summary.channels.values()}
        self.chunks = {}            # chunk offset -> [(topic, log time, data)]
        for ci in sorted(summary.chunk_indexes, key=lambda c: c.chunk_start_offset):
            body = self.data[ci.chunk_start_offset + 9:
                             ci.chunk_start_offset + ci.chunk_length]
            chunk = Chunk.read(ReadDataStream(io.BytesIO(body)))
            self.chunks[ci.chunk_start_offset] = [
                (topics[r.channel_id], r.log_time, r.data)
                for r in breakup_chunk(chunk) if isinstance(r, Message)]
        self.all = [m for msgs in self.chunks.values() for m in msgs]


@pytest.fixture(scope='module')
def layouts(tmp_path_factory):
    out = {}
    for compression in ('zstd', 'none'):
        root = tmp_path_factory.mktemp(f'damage_{compression}')
        path = _write(root / 'rec', compression)
        out[compression] = (path, Layout(path))
    return out


def _read(path, data):
    """Write `data` to the bare .mcap `path` and read it: (messages, problems)."""
    path.write_bytes(bytes(data))
    reader = bag.BagReader(path)
    got = [(m.topic, m.log_time_ns, m.data) for m in reader.messages()]
    return got, list(reader.problems)


def _check(layout, got, problems, lost_chunk, what):
    written = layout.all
    # Nothing invented: what is read is what was written, in the written order.
    positions = [written.index(m) for m in got if m in written]
    assert len(positions) == len(got), f'{what}: read a message never written'
    assert positions == sorted(positions), f'{what}: order changed'
    intact = [m for off, msgs in layout.chunks.items() if off != lost_chunk for m in msgs]
    missing = [m for m in intact if m not in got]
    assert not missing, f'{what}: {len(missing)} messages of intact chunks lost; {problems}'
    assert problems, f'{what}: the damage is not reported'


def test_every_chunk_damaged_in_turn(layouts, tmp_path):
    path, layout = layouts['zstd']
    work = tmp_path / 'copy.mcap'
    assert len(layout.chunks) >= 6
    for off, msgs in layout.chunks.items():
        data = bytearray(layout.data)
        length = struct.unpack_from('<Q', data, off + 1)[0]
        data[off + 9 + length - 5] ^= 0xFF          # inside the compressed records
        got, problems = _read(work, data)
        _check(layout, got, problems, off, f'chunk at {off}')
        assert len(got) == len(layout.all) - len(msgs)
        assert len(problems) == 1 and problems[0].offset == off
        assert 'damaged chunk' in problems[0].message


@pytest.mark.parametrize('compression', ['zstd', 'none'])
def test_every_length_field_damaged_in_turn(layouts, tmp_path, compression):
    """
    Each record's length and each chunk's records length, damaged in turn.

    A small change inside the file and a huge one: the damaged record's own messages may be
    lost, no other.
    """
    path, layout = layouts[compression]
    work = tmp_path / 'copy.mcap'
    cases = []
    for off, opcode, _ in layout.records:
        cases.append((off, off + 1, 0x01, opcode))        # length low byte: +-1
        cases.append((off, off + 1, 0x40, opcode))        # +-64
        cases.append((off, off + 8, 0x7F, opcode))        # high byte: past the end
        if opcode == CHUNK_OPCODE:                        # the chunk's records length
            c = struct.unpack_from('<I', layout.data, off + 9 + 28)[0]
            cases.append((off, off + 9 + 32 + c, 0x01, opcode))
    recovered = 0
    for rec, pos, flip, opcode in cases:
        data = bytearray(layout.data)
        data[pos] ^= flip
        got, problems = _read(work, data)
        what = f'{compression}: record 0x{opcode:02x} at {rec}, byte {pos} ^ 0x{flip:02x}'
        _check(layout, got, problems, rec if opcode == CHUNK_OPCODE else None, what)
        assert all(p.offset <= len(data) for p in problems), what
        recovered += len(got) == len(layout.all)
    # Most damaged lengths cost nothing: the chunk is read by its own fields.
    assert recovered > len(cases) // 2, (recovered, len(cases))


@pytest.mark.parametrize('compression', ['zstd', 'none'])
def test_random_byte_flips_anywhere(layouts, tmp_path, compression):
    """
    300 single bytes flipped at seeded random places of the whole file.

    Header, chunks, indexes, summary, footer: never an exception, nothing invented, every
    chunk that does not hold the flipped byte read whole, and a lost chunk reported.
    """
    path, layout = layouts[compression]
    work = tmp_path / 'copy.mcap'
    spans = [(off, off + 9 + struct.unpack_from('<Q', layout.data, off + 1)[0])
             for off in layout.chunks]
    rng = random.Random(16_5)
    for _ in range(300):
        pos = rng.randrange(len(layout.data))
        flip = rng.randrange(1, 256)
        data = bytearray(layout.data)
        data[pos] ^= flip
        hit = next((a for a, b in spans if a <= pos < b), None)
        got, problems = _read(work, data)
        what = f'{compression}: byte {pos} ^ 0x{flip:02x}'
        positions = [layout.all.index(m) for m in got if m in layout.all]
        assert len(positions) == len(got) and positions == sorted(positions), what
        intact = [m for off, msgs in layout.chunks.items() if off != hit for m in msgs]
        assert all(m in got for m in intact), f'{what}: {problems}'
        if hit is not None and len(got) < len(layout.all):
            assert problems, what


def test_damaged_first_chunk_keeps_every_other_chunk(layouts, tmp_path):
    """
    Issue 16.5: a damaged chunk 1 (it holds the Schema and Channel records).

    The summary's channels still name every message of the intact chunks (was: 0 read,
    'message on unknown channel id').
    """
    path, layout = layouts['zstd']
    first = min(layout.chunks)
    data = bytearray(layout.data)
    length = struct.unpack_from('<Q', data, first + 1)[0]
    data[first + 9 + length // 2] ^= 0x55
    work = tmp_path / 'first.mcap'
    got, problems = _read(work, data)
    expected = [m for off, msgs in layout.chunks.items() if off != first for m in msgs]
    assert got == expected and len(expected) > 0
    assert [p.offset for p in problems] == [first]
    assert not any('unknown channel' in p.message for p in problems)


def test_damaged_chunk_length_is_resynchronised_and_reported(layouts, tmp_path):
    """
    Issue 16.5: a damaged length no longer stops the reading (was: 345 of 2121).

    With the length and the records length both wrong, the chunk cannot be read by its
    fields: the walk scans to the next valid record and says how many bytes it skipped.
    """
    path, layout = layouts['zstd']
    offsets = sorted(layout.chunks)
    bad = offsets[3]
    data = bytearray(layout.data)
    data[bad + 1] ^= 0x40                               # length +-64
    c = struct.unpack_from('<I', data, bad + 9 + 28)[0]
    data[bad + 9 + 32 + c + 1] ^= 0x01                  # records length +-256
    got, problems = _read(tmp_path / 'len.mcap', data)
    expected = [m for off, msgs in layout.chunks.items() if off != bad for m in msgs]
    assert got == expected
    (p,) = problems
    assert p.offset == bad and f'chunk 4 of {len(offsets)}' in p.message
    assert 'damaged length' in p.message and 'skipped' in p.message
    # The next valid record is the first one after the damaged chunk (its message index).
    after = next(off for off, _, _ in layout.records if off > bad)
    assert f'skipped {after - bad} bytes' in p.message and f'byte offset {after}' in p.message


def test_cli_info_reports_the_damage_without_a_traceback(layouts, tmp_path):
    path, layout = layouts['zstd']
    bag_dir = tmp_path / 'b'
    bag_dir.mkdir()
    data = bytearray(layout.data)
    data[min(layout.chunks) + 8] ^= 0x7F
    (bag_dir / 'b_0.mcap').write_bytes(bytes(data))
    r = subprocess.run([sys.executable, '-m', 'parabot_control.bag', 'info', str(bag_dir)],
                       capture_output=True, text=True, timeout=60)
    assert r.returncode == 1, r.stdout + r.stderr
    assert 'Traceback' not in r.stderr and f'messages: {len(layout.all)} over' in r.stdout
    assert r.stdout.count('damaged:') == 1 and 'read by its own fields' in r.stdout


def _mixed_bag(bag_dir):
    """Write a bag whose second topic's schema names a service type (a crafted bag)."""
    with bag.BagWriter(bag_dir) as w:
        w.add_topic('/chatter', 'std_msgs/msg/String', [QoSProfile(depth=10)])
        w.add_topic('/crafted', 'parabot_interfaces/srv/SolveIK', [QoSProfile(depth=10)],
                    type_description_hash='', definition='bool position_only\n')
        for k in range(5):
            w.write('/chatter', serialize_message(String(data=f'm{k}')), T0 + k * 10_000_000)
            w.write('/crafted', b'\x00\x01\x00\x00\x01', T0 + k * 10_000_000 + 1)
    return bag_dir


def test_service_type_in_a_bag_is_refused_by_name(node_processes, tmp_path):
    """Issue 16.5: a schema naming a service (or action) type is not a message type."""
    cls, reason = bag.message_class('parabot_interfaces/srv/SolveIK')
    assert cls is None and reason == \
        "'parabot_interfaces/srv/SolveIK' is a service type, not a message type"
    cls, reason = bag.message_class('parabot_interfaces/action/Move')
    assert cls is None and 'is an action type' in reason
    assert bag.message_class('parabot_interfaces/srv/SolveIK_Event')[0] is not None
    path = _mixed_bag(tmp_path / 'mixed')
    proc = node_processes('player_node', ros_args=[
        '-p', f'bag:={path}', '-p', 'start_delay_s:=0.0'], log_path=tmp_path / 'play.log')
    rc = proc.proc.wait(30.0)
    log = (tmp_path / 'play.log').read_text()
    assert rc == 1, log
    assert 'Traceback' not in log, log
    lines = [line for line in log.splitlines() if 'parabot_interfaces/srv/SolveIK' in line]
    assert len(lines) == 1 and 'topic /crafted:' in lines[0] and 'service type' in lines[0]
    assert 'replay finished: 5 messages published' in log, log


def _bag_dir_with(tmp_path, name, rels):
    """Make a bag directory whose metadata.yaml lists `rels` as its files."""
    path = _write(tmp_path / name, n=8).parent
    meta_path = path / 'metadata.yaml'
    doc = yaml.safe_load(meta_path.read_text())
    doc['rosbag2_bagfile_information']['relative_file_paths'] = rels
    meta_path.write_text(yaml.safe_dump(doc))
    return path


@pytest.mark.parametrize('kind', ['dotdot', 'absolute'])
def test_metadata_paths_outside_the_bag_are_refused(node_processes, tmp_path, kind):
    """
    Issue 16.7: absolute or .. paths in metadata.yaml are refused by name.

    By info, the reader, the player and reindex, which never open the file.
    """
    outside = _write(tmp_path / 'other', n=4)           # a readable bag file elsewhere
    rel = '../other/other_0.mcap' if kind == 'dotdot' else str(outside)
    path = _bag_dir_with(tmp_path, 'b', [rel])
    reader, reason = bag.open_bag(path)
    assert reader is None and repr(rel) in reason and 'outside the bag directory' in reason
    r = subprocess.run([sys.executable, '-m', 'parabot_control.bag', 'info', str(path)],
                       capture_output=True, text=True, timeout=60)
    assert r.returncode == 2 and repr(rel) in r.stdout and 'Traceback' not in r.stderr
    proc = node_processes('player_node', ros_args=['-p', f'bag:={path}'],
                          log_path=tmp_path / 'play.log')
    assert proc.proc.wait(30.0) == 2
    log = (tmp_path / 'play.log').read_text()
    assert repr(rel) in log and 'outside the bag directory' in log and 'Traceback' not in log
    problems, reason = bag.reindex(path, overwrite=True)
    assert reason == '' and any(repr(rel) in str(p) for p in problems)
    rebuilt = yaml.safe_load((path / 'metadata.yaml').read_text())
    assert rebuilt['rosbag2_bagfile_information']['relative_file_paths'] == ['b_0.mcap']
    assert rebuilt['rosbag2_bagfile_information']['message_count'] == 8 + 2


def test_mcap_link_leading_out_of_the_bag_is_refused(tmp_path):
    outside = _write(tmp_path / 'other', n=4)
    path = tmp_path / 'b'
    path.mkdir()
    os.symlink(outside, path / 'b_0.mcap')
    reader, reason = bag.open_bag(path)
    assert reader is None and 'leads outside the bag directory' in reason
    problems, reason = bag.reindex(path)
    assert 'symbolic link' in reason and str(path / 'b_0.mcap') in reason


def _killed_bag(tmp_path, name):
    """Make a bag as a SIGKILLed recorder leaves it: no metadata.yaml, the file cut short."""
    mcap = _write(tmp_path / name, n=60)
    (mcap.parent / 'metadata.yaml').unlink()
    mcap.write_bytes(mcap.read_bytes()[:-200])
    return mcap.parent


def test_reindex_does_not_follow_planted_links(tmp_path):
    """
    Issue 16.7: links planted at the names the old reindex wrote through.

    At the temporary names (metadata.yaml.tmp, <file>.recovering) and at the kept copy's
    name: the files they point to are untouched, reindex still works, and it leaves no
    temporary file behind.
    """
    path = _killed_bag(tmp_path, 'b')
    victims = {}
    for planted in ('metadata.yaml.tmp', 'b_0.mcap.recovering', 'b_0.mcap.damaged'):
        victim = tmp_path / f'victim_{planted}'
        victim.write_text('precious\n')
        os.symlink(victim, path / planted)
        victims[victim] = planted
    damaged_before = (path / 'b_0.mcap').read_bytes()
    problems, reason = bag.reindex(path)
    assert reason == '' and problems and 'truncated' in str(problems[0])
    for victim, planted in victims.items():
        assert victim.read_text() == 'precious\n', planted
        assert (path / planted).is_symlink()
    # The kept original took the first name that did not exist.
    assert (path / 'b_0.mcap.damaged.1').read_bytes() == damaged_before
    assert sorted(p.name for p in path.iterdir()) == sorted(
        ['metadata.yaml', 'b_0.mcap', 'b_0.mcap.damaged.1', *victims.values()])
    msgs, problems = bag.read_messages(path)
    assert problems == [] and msgs


def test_reindex_refuses_links_to_other_files(tmp_path):
    path = _killed_bag(tmp_path, 'b')
    victim = tmp_path / 'victim.yaml'
    victim.write_text('precious\n')
    os.symlink(victim, path / 'metadata.yaml')
    problems, reason = bag.reindex(path, overwrite=True)
    assert 'symbolic link' in reason and str(path / 'metadata.yaml') in reason
    assert victim.read_text() == 'precious\n'
    link = tmp_path / 'link'
    os.symlink(_killed_bag(tmp_path, 'c'), link)
    problems, reason = bag.reindex(link)
    assert 'bag directory is a symbolic link' in reason
    assert not (tmp_path / 'c' / 'metadata.yaml').exists()


def test_recorder_metadata_is_written_through_a_fresh_file(tmp_path):
    """
    The writer's metadata.yaml goes through the same exclusive temporary file.

    A link planted at the old fixed name is left alone.
    """
    path = tmp_path / 'w'
    victim = tmp_path / 'victim'
    victim.write_text('precious\n')
    w = bag.BagWriter(path)
    os.symlink(victim, path / 'metadata.yaml.tmp')
    w.close()
    assert victim.read_text() == 'precious\n'
    assert yaml.safe_load((path / 'metadata.yaml').read_text())[
        'rosbag2_bagfile_information']['message_count'] == 0
    assert oct((path / 'metadata.yaml').stat().st_mode & 0o777) == oct(0o644)
    assert sorted(p.name for p in path.iterdir()) == ['metadata.yaml', 'metadata.yaml.tmp',
                                                      'w_0.mcap']
