"""
The replay's one-line status in a terminal: bag time, messages played, rate (each second).

player_node writes it to stderr when stderr is a terminal (as `ros2 bag play` shows its
progress), rewriting one line with a carriage return; into a log file or a pipe it writes
nothing, so logs keep only the node's log lines.
"""

import time


def status_text(bag_s: float, total_s: float, messages: int, rate_msg_s: float) -> str:
    """Return the status line: `replay: 3.0 / 15.0 s of bag time, 930 messages, 310 msg/s`."""
    total = f' / {total_s:.1f}' if total_s > 0.0 else ''
    return (f'replay: {bag_s:.1f}{total} s of bag time, {messages} messages, '
            f'{rate_msg_s:.0f} msg/s')


class StatusLine:
    """
    Write the status at most once per `period_s` to `stream` when it is a terminal.

    tick(bag_s, messages) after each message; finish() ends the line. `enabled` is False
    when the stream is not a terminal (then both do nothing).
    """

    def __init__(self, stream, total_s: float = 0.0, period_s: float = 1.0, clock=time.monotonic):
        try:
            self.enabled = bool(stream.isatty())
        except (AttributeError, ValueError):
            self.enabled = False
        self._stream = stream
        self._total_s = total_s
        self._period_s = period_s
        self._clock = clock
        self._t_last = None
        self._n_last = 0
        self._written = False

    def tick(self, bag_s: float, messages: int) -> None:
        if not self.enabled:
            return
        now = self._clock()
        if self._t_last is None:
            self._t_last, self._n_last = now, messages
            return
        dt = now - self._t_last
        if dt < self._period_s:
            return
        rate = (messages - self._n_last) / dt
        self._t_last, self._n_last = now, messages
        self._write(status_text(bag_s, self._total_s, messages, rate))

    def _write(self, text):
        try:
            self._stream.write('\r' + text + '\x1b[K')
            self._stream.flush()
            self._written = True
        except (OSError, ValueError):    # the terminal went away: stop writing
            self.enabled = False

    def finish(self) -> None:
        if self.enabled and self._written:
            try:
                self._stream.write('\n')
                self._stream.flush()
            except (OSError, ValueError):
                pass
        self._written = False
