"""A ``ctypes.Structure``'s ``_fields_`` read from the C source that defines the struct.

The package's C entry points take their arguments as one struct by pointer (ctypes converts
each argument of a call, ~0.1 µs apiece: twenty cost 2.2 µs, one struct 0.5). The Python side
must lay that struct out field for field as C does, and a list kept by hand beside the C
typedef goes wrong silently: a field added to one and not the other moves every field after
it. So the fields are read from the typedef itself, ``typedef struct { … } name;``, which
holds only what ctypes can mirror: ``int``, ``double``, ``long long`` and pointers (to data,
or of the file's function-pointer typedefs), several declarators to a declaration.
"""

from __future__ import annotations

import ctypes
import re
from pathlib import Path

_SCALARS: dict[str, type] = {
    "int": ctypes.c_int,
    "double": ctypes.c_double,
    "long long": ctypes.c_longlong,
}
_COMMENTS = re.compile(r"/\*.*?\*/|//[^\n]*", re.S)
_NAME = re.compile(r"[A-Za-z_]\w*")
#: ``typedef int (*name)(…);``: a function-pointer type, a pointer in a struct
_FUNCTION_TYPE = re.compile(r"typedef[^;{}()]*\(\s*\*\s*([A-Za-z_]\w*)\s*\)\s*\([^;]*\)\s*;")


def struct_fields(source: Path, name: str) -> list[tuple[str, type]]:
    """The fields of ``typedef struct { … } name;`` in the C file ``source``, in order, as
    ctypes types: ``int`` → ``c_int``, ``double`` → ``c_double``, ``long long`` →
    ``c_longlong``, anything declared with ``*`` or of a function-pointer type the file
    typedefs → ``c_void_p``.

    Raises:
        ValueError: no such typedef in ``source``, or a field ctypes cannot mirror here (an
            array, a nested struct, a scalar of another type).
    """
    return list(_fields(source.read_text(), name, str(source)))


def _fields(text: str, name: str, where: str) -> tuple[tuple[str, type], ...]:
    text = _COMMENTS.sub(" ", text)
    found = re.search(r"typedef\s+struct\s*\w*\s*\{([^{}]*)\}\s*" + re.escape(name) + r"\s*;", text)
    if found is None:
        raise ValueError(f"no 'typedef struct {{ … }} {name};' in {where}")
    functions = frozenset(_FUNCTION_TYPE.findall(text))
    fields: list[tuple[str, type]] = []
    for declaration in found.group(1).split(";"):
        declaration = " ".join(declaration.split())
        if declaration:
            fields.extend(_declaration(declaration, functions, name, where))
    return tuple(fields)


def _declaration(
    declaration: str, functions: frozenset[str], name: str, where: str
) -> list[tuple[str, type]]:
    """``type a, *b, c`` as ctypes fields (``functions``: the function-pointer types)."""
    if "[" in declaration or "(" in declaration or "struct" in declaration.split():
        raise ValueError(f"{name} in {where}: cannot mirror {declaration!r} in ctypes")
    head, *rest = declaration.split(",")
    match = re.fullmatch(r"(.*?)([\s*]*)([A-Za-z_]\w*)", head.strip())
    if match is None:
        raise ValueError(f"{name} in {where}: cannot read {declaration!r}")
    words = [w for w in match.group(1).split() if w not in ("const", "volatile")]
    base = " ".join(words)
    declarators = [match.group(2) + match.group(3), *(d.strip() for d in rest)]
    out: list[tuple[str, type]] = []
    for d in declarators:
        field = _NAME.search(d)
        if field is None:
            raise ValueError(f"{name} in {where}: cannot read {declaration!r}")
        if "*" in d or base in functions:
            out.append((field.group(), ctypes.c_void_p))
        elif base in _SCALARS:
            out.append((field.group(), _SCALARS[base]))
        else:
            raise ValueError(f"{name} in {where}: cannot mirror {declaration!r} in ctypes")
    return out
