"""
Two test hosts on one machine: network namespaces joined by one emulated Ethernet link.

Nothing but the Linux kernel and the standard library (no iproute2, nft, iptables or tc):
each host is a network namespace made with unshare(CLONE_NEWNET) on a thread of its own (a
namespace change is per thread), holding a TAP device `tap0` created inside it
(/dev/net/tun, IFF_TAP | IFF_NO_PI), its IPv4 address, `lo` up and a default route on tap0.
The namespace lives as long as this process holds its file descriptor (or a process runs in
it); the TAP device as long as its fd is open. The two TAP fds go to `link_relay.py`, the
emulated wire (delay, loss, multicast blocking).

A program runs on a host through `exec_prefix(host)`: this file, run as a script, enters the
namespace (setns) and execs the program, so the PID, and a SIGINT sent to it, are the
program's own (the same as `ip netns exec`). `Hosts.close()` closes everything and reports
any process still inside a namespace.

Root (CAP_NET_ADMIN and CAP_SYS_ADMIN) is required.
"""

import ctypes
import fcntl
import ipaddress
import os
import socket
import struct
import sys
import threading

CLONE_NEWNET = 0x40000000
TUNSETIFF = 0x400454ca
IFF_UP = 0x1
IFF_TAP = 0x0002
IFF_NO_PI = 0x1000
SIOCGIFFLAGS = 0x8913
SIOCSIFFLAGS = 0x8914
SIOCSIFADDR = 0x8916
SIOCSIFNETMASK = 0x891c
SIOCADDRT = 0x890b
RTF_UP = 0x1
TAP_NAME = 'tap0'

_libc = ctypes.CDLL(None, use_errno=True)


def _check(ret, what):
    if ret != 0:
        err = ctypes.get_errno()
        raise OSError(err, f'{what}: {os.strerror(err)}')


def _setns(fd):
    _check(_libc.setns(fd, CLONE_NEWNET), 'setns(CLONE_NEWNET)')


class _Sockaddr(ctypes.Structure):
    _fields_ = [('family', ctypes.c_ushort), ('data', ctypes.c_char * 14)]


class _Rtentry(ctypes.Structure):
    # struct rtentry of <net/route.h> (the SIOCADDRT argument)
    _fields_ = [('rt_pad1', ctypes.c_ulong), ('rt_dst', _Sockaddr), ('rt_gateway', _Sockaddr),
                ('rt_genmask', _Sockaddr), ('rt_flags', ctypes.c_ushort),
                ('rt_pad2', ctypes.c_short), ('rt_pad3', ctypes.c_ulong),
                ('rt_pad4', ctypes.c_void_p), ('rt_metric', ctypes.c_short),
                ('rt_dev', ctypes.c_char_p), ('rt_mtu', ctypes.c_ulong),
                ('rt_window', ctypes.c_ulong), ('rt_irtt', ctypes.c_ushort)]


def _ifreq_addr(name, address):
    sin = struct.pack('HH4s8x', socket.AF_INET, 0, socket.inet_aton(address))
    return struct.pack('16s16s8x', name.encode(), sin)


def _set_up(sock, name):
    ifr = fcntl.ioctl(sock, SIOCGIFFLAGS, struct.pack('16sH22x', name.encode(), 0))
    flags = struct.unpack('16sH22x', ifr)[1]
    fcntl.ioctl(sock, SIOCSIFFLAGS, struct.pack('16sH22x', name.encode(), flags | IFF_UP))


def _default_route(sock, device):
    rt = _Rtentry()
    rt.rt_dst.family = rt.rt_genmask.family = socket.AF_INET
    rt.rt_flags = RTF_UP
    dev = ctypes.c_char_p(device.encode())
    rt.rt_dev = dev
    _check(_libc.ioctl(sock.fileno(), SIOCADDRT, ctypes.byref(rt)), f'default route on {device}')


def _make_host(interface):
    """
    Make a network namespace with tap0 at `interface`; returns (namespace fd, TAP fd).

    Runs on the calling thread (`interface`: an ipaddress.IPv4Interface); the thread is back
    in its own namespace on return.
    """
    own = os.open('/proc/thread-self/ns/net', os.O_RDONLY)
    ns_fd = tap_fd = None
    try:
        _check(_libc.unshare(CLONE_NEWNET), 'unshare(CLONE_NEWNET)')
        ns_fd = os.open('/proc/thread-self/ns/net', os.O_RDONLY)
        tap_fd = os.open('/dev/net/tun', os.O_RDWR | os.O_NONBLOCK)
        fcntl.ioctl(tap_fd, TUNSETIFF, struct.pack('16sH22x', TAP_NAME.encode(),
                                                   IFF_TAP | IFF_NO_PI))
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
            _set_up(s, 'lo')
            fcntl.ioctl(s, SIOCSIFADDR, _ifreq_addr(TAP_NAME, str(interface.ip)))
            fcntl.ioctl(s, SIOCSIFNETMASK, _ifreq_addr(TAP_NAME, str(interface.netmask)))
            _set_up(s, TAP_NAME)
            # Everything, multicast included, leaves by the link: there is nothing else.
            _default_route(s, TAP_NAME)
        return ns_fd, tap_fd
    except BaseException:
        for fd in (ns_fd, tap_fd):
            if fd is not None:
                os.close(fd)
        raise
    finally:
        _setns(own)
        os.close(own)


class Host:
    """One test host: `name`, `address` (str), its namespace fd and TAP fd."""

    def __init__(self, name, interface):
        self.name = name
        self.address = str(interface.ip)
        out = {}

        def work():
            try:
                out['fds'] = _make_host(interface)
            except BaseException as exc:   # re-raised on the caller's thread
                out['error'] = exc
        t = threading.Thread(target=work, name=f'netns-{name}')
        t.start()
        t.join()
        if 'error' in out:
            raise out['error']
        self.ns_fd, self.tap_fd = out['fds']
        self.ns_inode = os.fstat(self.ns_fd).st_ino

    def ns_path(self):
        """Return a path that opens this host's namespace while this process holds it."""
        return f'/proc/{os.getpid()}/fd/{self.ns_fd}'

    def pids(self):
        """Return the PIDs of the processes running in this host's namespace."""
        found = []
        for entry in os.listdir('/proc'):
            if not entry.isdigit():
                continue
            try:
                if os.stat(f'/proc/{entry}/ns/net').st_ino == self.ns_inode:
                    found.append(int(entry))
            except OSError:
                continue       # gone meanwhile, or not ours to look at
        return found

    def close(self):
        for fd in (self.tap_fd, self.ns_fd):
            try:
                os.close(fd)
            except OSError:
                pass


class Hosts:
    """
    The two test hosts, 'robot' and 'operator'.

    On `network` (default 192.0.2.0/24, TEST-NET-1): .robot at .1, .operator at .2. Use as
    a context manager; `close()` tears down.
    """

    def __init__(self, network='192.0.2.0/24'):
        net = ipaddress.IPv4Network(network)
        if os.geteuid() != 0:
            raise PermissionError(
                'the multi-host test needs root (CAP_NET_ADMIN, CAP_SYS_ADMIN) to make its two '
                f'network namespaces; this process runs as uid {os.geteuid()}')
        self.robot = Host('robot', ipaddress.IPv4Interface(f'{net[1]}/{net.prefixlen}'))
        try:
            self.operator = Host('operator',
                                 ipaddress.IPv4Interface(f'{net[2]}/{net.prefixlen}'))
        except BaseException:
            self.robot.close()
            raise

    def leftover_pids(self):
        return {h.name: h.pids() for h in (self.robot, self.operator) if h.pids()}

    def close(self):
        """
        Close the TAP and namespace fds; returns {host: [pids]} of processes still inside.

        The devices and namespaces go with their last reference; a process still inside keeps
        its namespace alive.
        """
        left = self.leftover_pids()
        self.robot.close()
        self.operator.close()
        return left

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


def exec_prefix(host):
    """Return the argv prefix that runs a program inside `host`'s namespace under its own PID."""
    return [sys.executable, os.path.abspath(__file__), host.ns_path(), '--']


def _enter_and_exec(argv):
    """Script use: netns_hosts.py NAMESPACE_PATH -- PROGRAM [ARGS...]."""
    if len(argv) < 3 or argv[1] != '--':
        sys.stderr.write('usage: netns_hosts.py NAMESPACE_PATH -- PROGRAM [ARGS...]\n')
        return 2
    fd = os.open(argv[0], os.O_RDONLY)
    _setns(fd)
    os.close(fd)
    os.execvp(argv[2], argv[2:])


if __name__ == '__main__':
    sys.exit(_enter_and_exec(sys.argv[1:]))
