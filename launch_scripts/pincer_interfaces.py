"""Interface definitions (.msg, .srv, .action) from the ament index, for `launch_scripts/ros2 interface`.

The index is the one the interface packages installed: `share/ament_index/resource_index/rosidl_interfaces/PKG`
under each prefix of AMENT_PREFIX_PATH, or under the venv (sys.prefix) when that is unset, as the ROS 2 Kilted
wheels and colcon's build of msgs/ install them. `show` prints a definition as ros2cli does: the file's text,
each field of a message type followed by that type's definition, tab-indented, without its comments.
"""
from __future__ import annotations

import os
import re
import sys

KINDS = ("msg", "srv", "action")
PRIMITIVES = {"bool", "byte", "char", "float32", "float64", "int8", "uint8", "int16", "uint16", "int32", "uint32",
              "int64", "uint64", "string", "wstring"}
INDEX = os.path.join("share", "ament_index", "resource_index", "rosidl_interfaces")


class InterfaceError(Exception):
    pass


def prefixes() -> list[str]:
    env = os.environ.get("AMENT_PREFIX_PATH", "")
    return [p for p in env.split(os.pathsep) if p] or [sys.prefix]


def packages() -> dict[str, str]:
    """Every interface package in the index: name -> its install prefix (the first prefix that has it)."""
    found: dict[str, str] = {}
    for pre in prefixes():
        d = os.path.join(pre, INDEX)
        if os.path.isdir(d):
            for name in sorted(os.listdir(d)):
                found.setdefault(name, pre)
    return found


def interfaces(pkg: str) -> list[str]:
    """The package's interfaces as `pkg/kind/Name`, sorted."""
    pre = packages().get(pkg)
    if pre is None:
        raise InterfaceError(f"Unknown package '{pkg}'")
    with open(os.path.join(pre, INDEX, pkg)) as f:
        entries = f.read().split()
    out = set()
    for e in entries:
        kind, _, file = e.partition("/")
        name, _, ext = file.rpartition(".")
        if kind in KINDS and ext == kind:
            out.add(f"{pkg}/{kind}/{name}")
    return sorted(out)


def resolve(type_name: str) -> tuple[str, str, str]:
    """(package, kind, Name) of `pkg/kind/Name`, or of `pkg/Name` (a message, else a service, else an action)."""
    parts = type_name.strip("/").split("/")
    if len(parts) == 3 and parts[1] in KINDS and all(parts):
        pkg, kind, name = parts
        if f"{pkg}/{kind}/{name}" not in interfaces(pkg):
            raise InterfaceError(f"Unknown interface '{type_name}'")
        return pkg, kind, name
    if len(parts) == 2 and all(parts):
        have = interfaces(parts[0])
        for kind in KINDS:
            if f"{parts[0]}/{kind}/{parts[1]}" in have:
                return parts[0], kind, parts[1]
        raise InterfaceError(f"Unknown interface '{type_name}'")
    raise InterfaceError(f"'{type_name}' is not an interface name like pkg/msg/Name")


def source(pkg: str, kind: str, name: str) -> str:
    path = os.path.join(packages()[pkg], "share", pkg, kind, f"{name}.{kind}")
    try:
        with open(path) as f:
            return f.read()
    except OSError as e:
        raise InterfaceError(f"the definition of {pkg}/{kind}/{name} is not readable: {e}")


def _code(line: str) -> str:
    """The line without its comment (a '#' outside quotes) and trailing blanks."""
    quote = None
    for i, ch in enumerate(line):
        if quote:
            quote = None if ch == quote else quote
        elif ch in "'\"":
            quote = ch
        elif ch == "#":
            return line[:i].rstrip()
    return line.rstrip()


def _field_type(code: str, pkg: str):
    """The message type (package, Name) a field line uses, or None for a primitive, a constant or no field."""
    tokens = code.split()
    if len(tokens) < 2 or "=" in tokens[1]:
        return None
    base = re.sub(r"\[.*\]$", "", tokens[0])
    base = re.sub(r"<=\d+$", "", base)
    if base in PRIMITIVES:
        return None
    if "/" in base:
        p, _, n = base.rpartition("/")
        return p.split("/")[0], n
    return pkg, base


def _expand(text: str, pkg: str, depth: int, comments: bool, seen: tuple) -> list[str]:
    out = []
    for line in text.splitlines():
        code = _code(line)
        if comments and depth == 0:
            out.append(line.rstrip())
        elif code.strip():
            out.append("\t" * depth + code.strip())
        ref = _field_type(code, pkg)
        if ref and code.strip() != "---":
            if ref in seen:
                raise InterfaceError(f"{ref[0]}/msg/{ref[1]} contains itself")
            out += _expand(source(ref[0], "msg", ref[1]), ref[0], depth + 1, comments, seen + (ref,))
    return out


def show(type_name: str, comments: bool = True) -> str:
    pkg, kind, name = resolve(type_name)
    return "\n".join(_expand(source(pkg, kind, name), pkg, 0, comments, ((pkg, name),)))


def verb(a) -> int:
    if a.verb == "packages":
        print("\n".join(packages()))
    elif a.verb == "package":
        print("\n".join(interfaces(a.package)))
    elif a.verb == "list":
        every = [i for p in packages() for i in interfaces(p)]
        for kind, title, only in (("msg", "Messages", a.only_msgs), ("srv", "Services", a.only_srvs),
                                  ("action", "Actions", a.only_actions)):
            if a.only_msgs or a.only_srvs or a.only_actions:
                if not only:
                    continue
            print(f"{title}:")
            for i in every:
                if i.split("/")[1] == kind:
                    print(f"    {i}")
    else:
        print(show(a.type, comments=not a.no_comments))
    return 0
