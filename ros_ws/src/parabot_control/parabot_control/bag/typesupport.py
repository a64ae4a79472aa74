"""
Message types of a bag: names, installed classes, ros2msg definitions, RIHS01 hashes.

What rosbag2_cpp's typesupport helpers and local message definition source do: a type name
`pkg/msg/Type` is checked, its Python class imported (only message types: a service or action
type is refused by name), its schema text assembled from the installed .msg files, its type
hash read from the installed type description.
"""

import importlib
import json
from pathlib import Path
import re

SCHEMA_ENCODING = 'ros2msg'
MESSAGE_ENCODING = 'cdr'
SEPARATOR = '=' * 80
PRIMITIVE_TYPES = frozenset((
    'bool', 'byte', 'char', 'float32', 'float64', 'int8', 'uint8', 'int16', 'uint16',
    'int32', 'uint32', 'int64', 'uint64', 'string', 'wstring'))
_TYPE_RE = re.compile(r'^([A-Za-z][A-Za-z0-9_]*)/(?:(msg|srv|action)/)?([A-Za-z][A-Za-z0-9_]*)$')


def split_type_name(type_name: str):
    """Split 'pkg/msg/Type' or 'pkg/Type' into (pkg, 'msg', Type); None if not a type name."""
    m = _TYPE_RE.match(type_name or '')
    if not m:
        return None
    return m.group(1), m.group(2) or 'msg', m.group(3)


def full_type_name(type_name: str) -> str:
    """Return 'pkg/msg/Type' for 'pkg/Type' (other names unchanged)."""
    parts = split_type_name(type_name)
    return f'{parts[0]}/{parts[1]}/{parts[2]}' if parts else type_name


def _is_message_class(cls) -> bool:
    """Return True for a rosidl message class (not a service or action class, not a module)."""
    if not isinstance(cls, type) or not hasattr(cls, 'get_fields_and_field_types'):
        return False
    # A service class carries Request/Response, an action class Goal/Result/Feedback.
    return not any(hasattr(cls, a) for a in ('Request', 'Response', 'Goal', 'Result'))


def message_class(type_name: str):
    """
    Return (class, '') for an installed message type 'pkg/msg/Type', else (None, reason).

    A service or action type (`pkg/srv/SolveIK`, `pkg/action/Move`) is not a message: it is
    refused by name. A message that lives in srv/ (`pkg/srv/SolveIK_Event`, what rosbag2
    records of a service) is a message and accepted.
    """
    parts = split_type_name(type_name)
    if parts is None:
        return None, f'{type_name!r} is not a message type name (pkg/msg/Type)'
    pkg, kind, name = parts
    try:
        module = importlib.import_module(f'{pkg}.{kind}')
    except ImportError as exc:
        return None, f'message package {pkg!r} is not installed ({exc})'
    cls = getattr(module, name, None)
    if cls is None:
        return None, f'package {pkg!r} has no message type {name!r}'
    if not _is_message_class(cls):
        what = {'srv': 'a service type', 'action': 'an action type'}.get(kind, 'not a class')
        return None, f'{type_name!r} is {what}, not a message type'
    return cls, ''


def _share_dir(pkg: str) -> Path:
    from ament_index_python.packages import get_package_share_directory
    return Path(get_package_share_directory(pkg))


def _msg_dependencies(text: str, pkg: str):
    """Non-primitive field types of a .msg text, as 'pkg/Type' (sorted, unique)."""
    deps = set()
    for line in text.splitlines():
        line = line.split('#', 1)[0].strip()
        if not line:
            continue
        tokens = line.split()
        if len(tokens) < 2:
            continue
        ftype = re.sub(r'\[[^\]]*\]$', '', tokens[0])    # arrays: T[], T[3], T[<=3]
        ftype = re.sub(r'<=\d+$', '', ftype)              # bounded strings
        if ftype in PRIMITIVE_TYPES:
            continue
        if '/' not in ftype:
            ftype = f'{pkg}/{ftype}'
        parts = split_type_name(ftype)
        if parts is None:
            continue
        deps.add(f'{parts[0]}/{parts[2]}')
    return sorted(deps)


def message_definition(type_name: str) -> str:
    """
    Return the ros2msg schema text of an installed type.

    Its .msg file, then each dependency (depth first, sorted, once) after a line of 80 '='
    and 'MSG: pkg/Type'. Raises LookupError (naming the type) if a definition is not
    installed.
    """
    seen = set()

    def text_of(pkg, name):
        path = _share_dir(pkg) / 'msg' / f'{name}.msg'
        if not path.is_file():
            raise LookupError(f'no installed definition {path} for {pkg}/msg/{name}')
        return path.read_text()

    def expand(pkg, name, depth):
        if depth > 50:
            raise LookupError(f'definition of {type_name} nests deeper than 50 levels')
        text = text_of(pkg, name)
        out = text
        for dep in _msg_dependencies(text, pkg):
            if dep in seen:
                continue
            seen.add(dep)
            dpkg, dname = dep.split('/')
            out += f'\n{SEPARATOR}\nMSG: {dep}\n' + expand(dpkg, dname, depth + 1)
        return out

    parts = split_type_name(type_name)
    if parts is None:
        raise LookupError(f'{type_name!r} is not a message type name')
    try:
        return expand(parts[0], parts[2], 0)
    except Exception as exc:  # PackageNotFoundError, OSError
        if isinstance(exc, LookupError):
            raise
        raise LookupError(f'definition of {type_name}: {exc}') from exc


def type_hash(type_name: str) -> str:
    """
    Return the RIHS01 type hash of an installed type ('' if absent).

    Read from share/<pkg>/msg/<Type>.json, the type description rosidl_generator_type_description
    writes at build time.
    """
    parts = split_type_name(type_name)
    if parts is None:
        return ''
    pkg, kind, name = parts
    try:
        path = _share_dir(pkg) / kind / f'{name}.json'
        doc = json.loads(path.read_text())
    except Exception:
        return ''
    wanted = f'{pkg}/{kind}/{name}'
    for entry in doc.get('type_hashes', []):
        if entry.get('type_name') == wanted:
            return entry.get('hash_string', '')
    return ''


def header_stamp_getter(cls):
    """
    Return a function raw CDR -> header stamp (ns), or None.

    Only for a `cls` whose first field is a std_msgs/Header named header. The stamp is read
    by rclpy's deserializer (no CDR by hand).
    """
    fields = list(cls.get_fields_and_field_types().items())
    if not fields or fields[0] != ('header', 'std_msgs/Header'):
        return None
    from rclpy.serialization import deserialize_message

    def stamp_ns(data: bytes) -> int:
        stamp = deserialize_message(data, cls).header.stamp
        return int(stamp.sec) * 1_000_000_000 + int(stamp.nanosec)
    return stamp_ns
