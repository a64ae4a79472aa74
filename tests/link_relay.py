"""
The emulated wire between two TAP devices, and the UDP probes that measure it.

Delay with jitter (order kept), random loss, optional multicast blocking.

What `tc qdisc add dev tap0 root netem delay 10ms 2ms loss 1%` does on a kernel built with
CONFIG_NET_SCH_NETEM, done in user space because this machine's kernel has no netem (and
blocking multicast without nft/iptables). Run as a script:

  link_relay.py relay --fds A,B [--delay-ms D --jitter-ms J --loss P --block-multicast
                      --seed S --stats FILE --priority N --watch-port P]
      copies Ethernet frames between the TAP fds A and B (inherited), in both directions, until
      SIGINT; then writes its counts as JSON to FILE. Each direction delays a frame by
      d(t) = D + J * s(t), s a random path through [-1, 1] (linear between uniform knots every
      KNOT_S), and keeps each direction's frames in order (a FIFO; d changes by at most
      2 J / KNOT_S per second, far below 1, so no frame is due before the one ahead of it).
      Each frame is lost with probability P (independently, both directions). With
      --block-multicast, frames to an IPv4 (01:00:5e:...) or IPv6 (33:33:...) multicast MAC
      are dropped; ARP (broadcast) passes. --watch-port counts the UDP datagrams to port P.
  link_relay.py probe-recv --port P --count N --out FILE --ready FILE --timeout S [--priority N]
  link_relay.py probe-send --to HOST:P --count N --interval-ms I [--priority N]
      one-way UDP probes: each carries its sequence number and its send time on
      CLOCK_MONOTONIC (one clock for every namespace of a machine); the receiver writes
      [seq, one-way delay in ns] per probe received.
"""

import argparse
import collections
import json
import os
import random
import select
import signal
import socket
import struct
import sys
import time

KNOT_S = 0.05                  # the delay path's knots are this far apart
PROBE = struct.Struct('!qq')   # sequence (negative: warm-up), send time (CLOCK_MONOTONIC, ns)


def _now():
    return time.clock_gettime(time.CLOCK_MONOTONIC)


class DelayPath:
    """d(t) = delay + jitter * s(t): linear between uniform random knots every KNOT_S."""

    def __init__(self, delay_s, jitter_s, rng, t0):
        self.delay_s, self.jitter_s, self.rng = delay_s, jitter_s, rng
        self.t0 = t0
        self.k = 0
        self.a, self.b = rng.uniform(-1, 1), rng.uniform(-1, 1)

    def __call__(self, t):
        k = int((t - self.t0) // KNOT_S)
        if k > self.k + 1:                  # idle for a while: restart the path here
            self.k, self.a, self.b = k, self.rng.uniform(-1, 1), self.rng.uniform(-1, 1)
        while self.k < k:                   # at most one step (see above)
            self.k, self.a, self.b = self.k + 1, self.b, self.rng.uniform(-1, 1)
        u = (t - self.t0) / KNOT_S - self.k
        return self.delay_s + self.jitter_s * (self.a + (self.b - self.a) * u)


class Direction:
    """One way of the wire: frames read from `src`, written to `dst` when due."""

    def __init__(self, name, src, dst, args, rng, t0):
        self.name, self.src, self.dst = name, src, dst
        self.args, self.rng = args, rng
        self.delay = DelayPath(args.delay_ms / 1e3, args.jitter_ms / 1e3, rng, t0)
        self.queue = collections.deque()
        self.counts = collections.Counter()
        self.max_late_s = 0.0

    def receive(self):
        while True:
            try:
                frame = os.read(self.src, 65536)
            except BlockingIOError:
                return
            t = _now()
            self.counts['frames'] += 1
            multicast = frame[:3] == b'\x01\x00\x5e' or frame[:2] == b'\x33\x33'
            if multicast and self.args.block_multicast:
                self.counts['multicast_blocked'] += 1
                continue
            if self.rng.random() < self.args.loss:
                self.counts['lost'] += 1
                continue
            self.queue.append((t + self.delay(t), frame, multicast))

    def send_due(self, t):
        """Write the frames due by `t`; returns the time the next one is due (or None)."""
        while self.queue and self.queue[0][0] <= t:
            due, frame, multicast = self.queue.popleft()
            self.max_late_s = max(self.max_late_s, t - due)
            try:
                os.write(self.dst, frame)
            except OSError:             # the other end is gone or full: a wire drops it
                self.counts['write_failed'] += 1
                continue
            self.counts['forwarded'] += 1
            self.counts['multicast_forwarded'] += multicast
            if _is_udp(frame):
                self.counts['udp_forwarded'] += 1
                if self.args.watch_port and _udp_dport(frame) == self.args.watch_port:
                    self.counts['to_watched_port'] += 1
            t = _now()
        return self.queue[0][0] if self.queue else None

    def report(self):
        return dict(self.counts, max_late_ms=round(self.max_late_s * 1e3, 3))


def _is_udp(frame):
    return len(frame) > 23 and frame[12:14] == b'\x08\x00' and frame[23] == 17


def _udp_dport(frame):
    ihl = (frame[14] & 0x0f) * 4
    return struct.unpack_from('!H', frame, 14 + ihl + 2)[0] if len(frame) >= 18 + ihl else -1


def _drain(fd):
    n = 0
    while True:
        try:
            os.read(fd, 65536)
        except BlockingIOError:
            return n
        n += 1


def _realtime(priority):
    """SCHED_FIFO for this process (the link's timing must not depend on the machine's load)."""
    if priority > 0:
        from parabot_control.realtime import set_fifo
        refused = set_fifo(priority)
        if refused:
            print(f'link_relay: {refused}; timing may suffer under load', flush=True)


def relay(args):
    fa, fb = (int(x) for x in args.fds.split(','))
    _realtime(args.priority)
    for fd in (fa, fb):
        os.set_blocking(fd, False)
    stale = _drain(fa) + _drain(fb)       # frames left over from an earlier run
    rng = random.Random(args.seed)
    t0 = _now()
    ways = {fa: Direction('a_to_b', fa, fb, args, rng, t0),
            fb: Direction('b_to_a', fb, fa, args, rng, t0)}
    stop = []
    signal.signal(signal.SIGINT, lambda *_: stop.append(1))
    signal.signal(signal.SIGTERM, lambda *_: stop.append(1))
    print(f'link_relay: running (delay {args.delay_ms} ms +- {args.jitter_ms} ms, loss '
          f'{args.loss}, multicast {"blocked" if args.block_multicast else "passed"}, seed '
          f'{args.seed})', flush=True)
    timeout = 0.1      # never None: select() resumes after a signal (PEP 475), so a
    #                    relay that sees no frame at all must still wake to see `stop`
    while not stop:
        try:
            readable, _, _ = select.select([fa, fb], [], [], timeout)
        except InterruptedError:
            continue
        for fd in readable:
            ways[fd].receive()
        t = _now()
        dues = [d for d in (w.send_due(t) for w in ways.values()) if d is not None]
        # (bounded: a signal's handler only sets `stop`, and select resumes after it)
        timeout = min(0.1, max(0.0, min(dues) - _now())) if dues else 0.1
    stats = {w.name: w.report() for w in ways.values()}
    stats.update(stale_drained=stale, seed=args.seed)
    if args.stats:
        with open(args.stats + '.tmp', 'w') as f:
            json.dump(stats, f)
        os.replace(args.stats + '.tmp', args.stats)
    return 0


def probe_recv(args):
    _realtime(args.priority)
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sock.bind(('0.0.0.0', args.port))
    sock.settimeout(0.2)
    with open(args.ready, 'w') as f:
        f.write('ready\n')
    got, last = [], _now()
    deadline = last + args.timeout
    while len(got) < args.count and _now() < deadline:
        try:
            data = sock.recv(64)
        except socket.timeout:
            if got and _now() - last > 1.0:    # the sender is done; the rest is lost
                break
            continue
        t_ns = time.clock_gettime_ns(time.CLOCK_MONOTONIC)
        seq, sent_ns = PROBE.unpack(data[:PROBE.size])
        if seq >= 0:
            got.append([seq, t_ns - sent_ns])
            last = _now()
    with open(args.out, 'w') as f:
        json.dump(got, f)
    return 0


def probe_send(args):
    _realtime(args.priority)
    host, port = args.to.rsplit(':', 1)
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    period = args.interval_ms / 1e3
    # Warm-up (ARP and the first frames), not counted by the receiver.
    for k in range(20):
        sock.sendto(PROBE.pack(-1 - k, 0), (host, int(port)))
        time.sleep(0.01)
    t0 = _now() + 0.05
    for seq in range(args.count):
        wait = t0 + seq * period - _now()
        if wait > 0:
            time.sleep(wait)      # no busy wait: at SCHED_FIFO it would take a whole core
        sock.sendto(PROBE.pack(seq, time.clock_gettime_ns(time.CLOCK_MONOTONIC)),
                    (host, int(port)))
    return 0


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.strip().split('\n')[0])
    sub = p.add_subparsers(dest='cmd', required=True)
    r = sub.add_parser('relay')
    r.add_argument('--fds', required=True)
    r.add_argument('--delay-ms', type=float, default=0.0)
    r.add_argument('--jitter-ms', type=float, default=0.0)
    r.add_argument('--loss', type=float, default=0.0)
    r.add_argument('--block-multicast', action='store_true')
    r.add_argument('--seed', type=int, default=None)
    r.add_argument('--stats', default='')
    r.add_argument('--watch-port', type=int, default=0,
                   help='count the UDP datagrams forwarded to this port (to_watched_port)')
    rv = sub.add_parser('probe-recv')
    rv.add_argument('--port', type=int, required=True)
    rv.add_argument('--count', type=int, required=True)
    rv.add_argument('--out', required=True)
    rv.add_argument('--ready', required=True)
    rv.add_argument('--timeout', type=float, default=20.0)
    sd = sub.add_parser('probe-send')
    sd.add_argument('--to', required=True)
    sd.add_argument('--count', type=int, required=True)
    sd.add_argument('--interval-ms', type=float, default=1.0)
    for parser in (r, rv, sd):
        parser.add_argument('--priority', type=int, default=0,
                            help='SCHED_FIFO priority (0: normal scheduling)')
    args = p.parse_args(argv)
    if args.cmd == 'relay':
        if not (0.0 <= args.loss <= 1.0 and args.delay_ms >= args.jitter_ms >= 0.0):
            p.error(f'need 0 <= loss <= 1 and delay >= jitter >= 0, got loss {args.loss}, '
                    f'delay {args.delay_ms}, jitter {args.jitter_ms}')
        if args.seed is None:
            args.seed = random.SystemRandom().randrange(2 ** 32)
        return relay(args)
    return probe_recv(args) if args.cmd == 'probe-recv' else probe_send(args)


if __name__ == '__main__':
    sys.exit(main())
