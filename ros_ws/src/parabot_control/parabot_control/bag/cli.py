"""
`python -m parabot_control.bag info|reindex BAG`: the ros2bag verbs we need.

info: files, message count and time span, topics with type and count, every damaged part
(exit 1 when there is one, 2 when the bag cannot be opened); reindex: rebuild metadata.yaml
(see repair.reindex; --force replaces an existing one).
"""

import argparse
from pathlib import Path
from typing import Dict

from .metadata import METADATA_FILE
from .reader import open_bag
from .repair import reindex


def main(argv=None) -> int:
    """Run the command line `argv` (default: sys.argv[1:]); return the exit status."""
    parser = argparse.ArgumentParser(prog='python -m parabot_control.bag',
                                     description='rosbag2 MCAP bags: info, reindex')
    sub = parser.add_subparsers(dest='command', required=True)
    p_info = sub.add_parser('info', help='topics, counts, time span, damaged parts')
    p_info.add_argument('bag')
    p_re = sub.add_parser('reindex', help='rebuild metadata.yaml from the .mcap files')
    p_re.add_argument('bag')
    p_re.add_argument('--force', action='store_true', help='replace an existing metadata.yaml')
    args = parser.parse_args(argv)
    if args.command == 'reindex':
        problems, reason = reindex(args.bag, overwrite=args.force)
        for p in problems:
            print(f'warning: {p}')
        if reason:
            print(f'error: {reason}')
            return 2
        print(f'wrote {Path(args.bag) / METADATA_FILE}')
        return 0
    reader, reason = open_bag(args.bag)
    if reader is None:
        print(f'error: {reason}')
        return 2
    counts: Dict[str, int] = {}
    first = last = None
    for m in reader.messages():
        counts[m.topic] = counts.get(m.topic, 0) + 1
        first = m.log_time_ns if first is None else min(first, m.log_time_ns)
        last = m.log_time_ns if last is None else max(last, m.log_time_ns)
    info = reader.info()
    print(f'files:    {", ".join(str(f) for f in reader.files)}')
    print(f'messages: {sum(counts.values())}'
          + (f' over {(last - first) / 1e9:.3f} s' if first is not None else ''))
    for name, t in sorted(info.topics.items()):
        print(f'  {name}  {t.type}  {counts.get(name, 0)} messages')
    for p in reader.problems:
        print(f'damaged:  {p}')
    return 1 if reader.problems else 0
