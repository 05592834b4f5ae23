"""ROS 2 message definitions as MCAP ``ros2msg`` schema text.

The text is laid out the way rosbag2's MCAP storage does it: the type's own ``.msg`` file,
then for every type it depends on (recursively, each once, dependencies of one file in
sorted order) a line of 80 ``=``, a line ``MSG: pkg/Type`` and that type's ``.msg`` file.
The ``.msg`` files are read from the installed interface packages found via ament_index.

A service event type ``pkg/srv/Name_Event`` (the type of ``<service>/_service_event``) is
laid out as rosbag2 Jazzy writes it (its test bag ``bag_with_topics_and_service_events``):
the service's ``.srv`` file exactly as installed, then its message dependencies as above.
That text describes the service, not the event message; readers that build a decoder from
the schema alone (rosbags, mcap_ros2) cannot use it, as with rosbag2's own bags.
"""

import functools
import json
import re
from pathlib import Path

from .errors import UnknownMessageTypeError

SEPARATOR = "=" * 80

PRIMITIVE_TYPES = frozenset(
    {
        "bool",
        "byte",
        "char",
        "float32",
        "float64",
        "int8",
        "uint8",
        "int16",
        "uint16",
        "int32",
        "uint32",
        "int64",
        "uint64",
        "string",
        "wstring",
    }
)

# "pkg/Type" or "pkg/msg/Type" as used in a topic type or a field type.
_TYPE_NAME = re.compile(r"^([A-Za-z][A-Za-z0-9_]*)/(?:msg/)?([A-Za-z][A-Za-z0-9_]*)$")
# A field's type token without array suffix or string bound: "Pose", "geometry_msgs/Pose".
_FIELD_TYPE = re.compile(r"^[A-Za-z][A-Za-z0-9_]*(?:/(?:msg/)?[A-Za-z][A-Za-z0-9_]*)?$")
# The part after the type token of a constant line: "NAME=VALUE" or "NAME = VALUE".
_CONSTANT = re.compile(r"^[A-Za-z][A-Za-z0-9_]*\s*=")
_MAX_DEPTH = 50


# "pkg/srv/Name_Event": the message type of a service's introspection (event) topic.
_SERVICE_EVENT = re.compile(r"^([A-Za-z][A-Za-z0-9_]*)/srv/([A-Za-z][A-Za-z0-9_]*)_Event$")
SERVICE_SEPARATOR = "---"


def service_event_parts(type_name: str) -> tuple[str, str] | None:
    """``'rcl_interfaces/srv/GetParameters_Event'`` -> ``('rcl_interfaces', 'GetParameters')``;
    None for any other type name."""
    match = _SERVICE_EVENT.match(type_name.strip())
    return (match.group(1), match.group(2)) if match else None


def python_class_path(type_name: str) -> tuple[str, str]:
    """(module, class) of a type's generated Python class: ``('nav_msgs.msg', 'Odometry')``
    or, for a service event, ``('rcl_interfaces.srv', 'GetParameters_Event')``."""
    event = service_event_parts(type_name)
    if event is not None:
        return f"{event[0]}.srv", f"{event[1]}_Event"
    package, type_base = split_type_name(type_name)
    return f"{package}.msg", type_base


def split_type_name(type_name: str) -> tuple[str, str]:
    """``'nav_msgs/msg/Odometry'`` or ``'nav_msgs/Odometry'`` -> ``('nav_msgs', 'Odometry')``."""
    match = _TYPE_NAME.match(type_name.strip())
    if match is None:
        raise UnknownMessageTypeError(
            f"message type {type_name!r} is not of the form 'package/msg/Type'"
        )
    return match.group(1), match.group(2)


def _share_directory(package: str) -> Path:
    from ament_index_python.packages import (
        PackageNotFoundError,
        get_package_share_directory,
    )

    try:
        return Path(get_package_share_directory(package))
    except PackageNotFoundError:
        raise UnknownMessageTypeError(
            f"interface package {package!r} not found on AMENT_PREFIX_PATH"
        ) from None
    except (ValueError, LookupError) as exc:  # AMENT_PREFIX_PATH unset
        raise UnknownMessageTypeError(f"cannot look up package {package!r}: {exc}") from None


@functools.cache
def message_file_text(package: str, type_base: str) -> str:
    """The text of ``<share>/<package>/msg/<type_base>.msg``, exactly as installed."""
    path = _share_directory(package) / "msg" / f"{type_base}.msg"
    try:
        return path.read_text(encoding="utf-8")
    except OSError:
        raise UnknownMessageTypeError(
            f"message type '{package}/msg/{type_base}' not found: no {path}"
        ) from None


@functools.cache
def service_file_text(package: str, service: str) -> str:
    """The text of ``<share>/<package>/srv/<service>.srv``, exactly as installed."""
    path = _share_directory(package) / "srv" / f"{service}.srv"
    try:
        return path.read_text(encoding="utf-8")
    except OSError:
        raise UnknownMessageTypeError(
            f"service type '{package}/srv/{service}' not found: no {path}"
        ) from None


def _field_lines(text: str):
    """(type_token, rest_of_line) for every field or constant line of a .msg or .srv text."""
    for raw_line in text.splitlines():
        line = raw_line.strip()
        if not line or line.startswith("#") or line == SERVICE_SEPARATOR:
            continue
        parts = line.split(None, 1)
        yield parts[0], parts[1] if len(parts) > 1 else ""


def _base_type(type_token: str) -> str:
    """``'float64[36]'`` -> ``'float64'``; ``'string<=8[<=3]'`` -> ``'string'``."""
    return type_token.split("[", 1)[0].split("<=", 1)[0]


def _resolve(base: str, package: str) -> tuple[str, str] | None:
    """The (package, Type) a field's base type refers to; None for a primitive type."""
    if base in PRIMITIVE_TYPES:
        return None
    if not _FIELD_TYPE.match(base):
        raise UnknownMessageTypeError(f"cannot understand field type {base!r} in {package}")
    if "/" in base:
        return split_type_name(base)
    if base == "Header" and package != "std_msgs":
        # ROS 1 style short reference; rosidl resolves it to std_msgs/Header.
        return "std_msgs", "Header"
    return package, base


def _text_dependencies(text: str, package: str) -> list[tuple[str, str]]:
    deps: set[tuple[str, str]] = set()
    for type_token, _ in _field_lines(text):
        resolved = _resolve(_base_type(type_token), package)
        if resolved is not None:
            deps.add(resolved)
    return sorted(deps, key=lambda dep: f"{dep[0]}/{dep[1]}")


def dependencies(package: str, type_base: str) -> list[tuple[str, str]]:
    """Direct non-primitive dependencies of one message type, sorted by 'pkg/Type'."""
    return _text_dependencies(message_file_text(package, type_base), package)


@functools.cache
def build_schema_text(type_name: str) -> str:
    """The full ``ros2msg`` schema text for a type such as ``'nav_msgs/msg/Odometry'`` or a
    service event type such as ``'rcl_interfaces/srv/GetParameters_Event'`` (see module doc).

    Raises UnknownMessageTypeError when the type or one of its dependencies is not installed.
    """
    event = service_event_parts(type_name)
    if event is not None:
        package, root_text = event[0], service_file_text(*event)
    else:
        package, type_base = split_type_name(type_name)
        root_text = message_file_text(package, type_base)
    seen: set[tuple[str, str]] = set()

    def append_recursive(text: str, package: str, depth: int) -> str:
        if depth <= 0:
            raise UnknownMessageTypeError(f"definition of {type_name} nests too deeply")
        for dep in _text_dependencies(text, package):
            if dep not in seen:
                seen.add(dep)
                text += f"\n{SEPARATOR}\nMSG: {dep[0]}/{dep[1]}\n"
                text += append_recursive(message_file_text(*dep), dep[0], depth - 1)
        return text

    return append_recursive(root_text, package, _MAX_DEPTH)


@functools.cache
def starts_with_header(type_name: str) -> bool:
    """True when the first field of the type is ``std_msgs/Header header``.

    For such types the CDR payload begins with the header stamp (``wire.cdr.read_stamp``).
    A service event starts with ``service_msgs/ServiceEventInfo``, so it is False for those.
    """
    if service_event_parts(type_name) is not None:
        return False
    package, type_base = split_type_name(type_name)
    for type_token, rest in _field_lines(message_file_text(package, type_base)):
        if _CONSTANT.match(rest):
            continue  # "TYPE NAME=VALUE" is a constant, not a field
        return _resolve(_base_type(type_token), package) == ("std_msgs", "Header") and (
            "[" not in type_token
        )
    return False


@functools.cache
def type_description_hash(type_name: str) -> str:
    """The RIHS01 type hash from the installed ``<Type>.json`` (``<Service>.json`` for a
    service event), or '' if there is none."""
    event = service_event_parts(type_name)
    if event is not None:
        package, folder, file_base = event[0], "srv", event[1]
        wanted = f"{package}/srv/{event[1]}_Event"
    else:
        package, file_base = split_type_name(type_name)
        folder, wanted = "msg", f"{package}/msg/{file_base}"
    try:
        path = _share_directory(package) / folder / f"{file_base}.json"
        hashes = json.loads(path.read_text(encoding="utf-8")).get("type_hashes", [])
    except (UnknownMessageTypeError, OSError, ValueError):
        return ""
    for entry in hashes:
        if isinstance(entry, dict) and entry.get("type_name") == wanted:
            return str(entry.get("hash_string", ""))
    return ""


def clear_caches() -> None:
    """Forget cached definitions (after the installed interface packages changed)."""
    for cached in (
        message_file_text,
        service_file_text,
        build_schema_text,
        starts_with_header,
        type_description_hash,
    ):
        cached.cache_clear()
