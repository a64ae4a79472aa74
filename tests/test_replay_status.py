"""
The replay's status line: each second on a terminal, nothing in a log file (issue 15).

The line's numbers by hand (a fake clock and terminal), then player_node on a real
pseudo-terminal (os.openpty) replaying the committed demo bag: a status line at least each
second or so, its message count growing; with the output in a file, no status line at all.
"""

import os
from pathlib import Path
import re
import select
import signal
import subprocess
import time

from parabot_control.processes import config_dir, node_executable, NodeProcess
from parabot_control.replay_status import status_text, StatusLine

REPO = Path(__file__).resolve().parents[1]
BAG = REPO / 'bags' / 'demo'
STATUS = re.compile(r'replay: ([0-9.]+) / ([0-9.]+) s of bag time, (\d+) messages, (\d+) msg/s')


class _Terminal:
    def __init__(self, tty=True):
        self.text, self._tty = '', tty

    def isatty(self):
        return self._tty

    def write(self, s):
        self.text += s

    def flush(self):
        pass


def test_status_line_by_hand():
    assert status_text(3.04, 15.0, 930, 310.2) == \
        'replay: 3.0 / 15.0 s of bag time, 930 messages, 310 msg/s'
    now = [100.0]
    term = _Terminal()
    line = StatusLine(term, total_s=15.0, clock=lambda: now[0])
    line.tick(0.0, 1)                     # starts the first window
    now[0] = 100.5
    line.tick(0.5, 100)                   # within the second: nothing
    assert term.text == ''
    now[0] = 101.0
    line.tick(1.0, 251)                   # 250 messages in 1 s
    assert term.text == '\rreplay: 1.0 / 15.0 s of bag time, 251 messages, 250 msg/s\x1b[K'
    now[0] = 103.0
    line.tick(3.0, 651)                   # 400 in 2 s
    assert term.text.endswith('\rreplay: 3.0 / 15.0 s of bag time, 651 messages, 200 msg/s'
                              '\x1b[K')
    line.finish()
    assert term.text.endswith('\n')
    quiet = _Terminal(tty=False)
    line = StatusLine(quiet, clock=lambda: now[0])
    for k in range(5):
        now[0] += 1.0
        line.tick(float(k), k)
    line.finish()
    assert quiet.text == '' and not line.enabled


def test_player_node_on_a_terminal_prints_a_status_each_second(tmp_path):
    master, slave = os.openpty()
    cmd = [node_executable('player_node'), '--ros-args', '--params-file',
           str(config_dir() / 'player_node.yaml'), '-p', f'bag:={BAG}', '-p',
           'start_delay_s:=0.0', '-p', 'exit_when_done:=false']
    proc = subprocess.Popen(cmd, stdin=subprocess.DEVNULL, stdout=slave, stderr=slave,
                            start_new_session=True)
    os.close(slave)
    out = b''
    try:
        deadline = time.monotonic() + 30.0
        while len(STATUS.findall(out.decode(errors='replace'))) < 3:
            assert proc.poll() is None and time.monotonic() < deadline, out
            ready, _, _ = select.select([master], [], [], 0.2)
            if ready:
                out += os.read(master, 4096)
    finally:
        proc.send_signal(signal.SIGINT)
        code = proc.wait(30.0)
        os.close(master)
    found = STATUS.findall(out.decode(errors='replace'))
    counts = [int(f[2]) for f in found]
    assert counts == sorted(counts) and counts[-1] > counts[0], found
    assert all(float(f[1]) > 10.0 for f in found)     # the demo bag: about 15 s
    assert code == 0


def test_player_node_into_a_file_prints_no_status(tmp_path):
    log = tmp_path / 'player.log'
    proc = NodeProcess('player_node', config_dir() / 'player_node.yaml',
                       ['-p', f'bag:={BAG}', '-p', 'start_delay_s:=0.0', '-p', 'rate:=10.0'],
                       log_path=log)
    try:
        assert proc.proc.wait(60.0) == 0, log.read_text()
    finally:
        proc.stop()
    text = log.read_text()
    assert 'replay finished' in text and 'msg/s' not in text, text
