"""Dataclasses of arrays, numbers and strings to and from one NumPy ``.npz`` file, and back.

The file holds one array per leaf of the value, named by its path (``x``, ``simulation/x_fine``,
``history/merit``), so any NumPy reads it without seqcvx (``np.load(path)``), and one more entry,
``__manifest__``: a JSON text giving each node's kind, and the class of each dataclass and enum by
name.  Numbers are kept as 0-d arrays: exact, NaN and infinities included.  A list of dataclasses of
one class whose fields are all numbers or strings (the iteration history) is stored column by column.
Nothing is pickled: reading a file runs no code from it, and only the classes the reader names can
come out of it.

The walk is generic over :func:`dataclasses.fields`: a field added to a dataclass is saved and loaded
with no change here (a file without it loads when the field has a default).
"""

from __future__ import annotations

import dataclasses
import enum
import json
import os
from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import Any

import numpy as np

__all__ = ["ARCHIVE_FORMAT", "write_archive", "read_archive", "is_data"]

#: The format name and version written into every file's manifest.
ARCHIVE_FORMAT = "seqcvx-archive/1"
_MANIFEST = "__manifest__"
_SCALARS = {"bool": bool, "int": int, "float": float, "complex": complex, "str": str}


def _scalar_kind(value: Any) -> str | None:
    """The kind of a number or string (``"bool"``, ``"int"``, ``"float"``, ``"complex"``, ``"str"``), else None."""
    if isinstance(value, (bool, np.bool_)):
        return "bool"
    if isinstance(value, (int, np.integer)):
        return "int"
    if isinstance(value, (float, np.floating)):
        return "float"
    if isinstance(value, (complex, np.complexfloating)):
        return "complex"
    if isinstance(value, str):
        return "str"
    return None


def _column_kind(values: Iterable[Any]) -> str | None:
    """The one scalar kind shared by all of ``values`` (non-empty; integers among floats count as floats),
    else None."""
    kinds = {_scalar_kind(value) for value in values}
    if kinds == {"int", "float"}:
        return "float"
    return kinds.pop() if len(kinds) == 1 and None not in kinds else None


def _records_class(items: list | tuple) -> type | None:
    """The dataclass of ``items`` if all are instances of one whose fields are all scalars, else None."""
    if not items or not dataclasses.is_dataclass(items[0]) or isinstance(items[0], type):
        return None
    cls = type(items[0])
    if not all(type(item) is cls for item in items):
        return None
    names = [f.name for f in dataclasses.fields(cls) if f.init]
    if all(_column_kind(getattr(item, name) for item in items) for name in names):
        return cls
    return None


def _encode(value: Any, key: str, arrays: dict[str, np.ndarray]) -> dict[str, Any]:
    """The manifest node of ``value``, its leaves stored into ``arrays`` under names starting with ``key``."""
    where = key or "the value"
    leaf = key or "value"
    if value is None:
        return {"kind": "none"}
    if isinstance(value, enum.Enum):
        arrays[leaf] = np.array(value.name)
        return {"kind": "enum", "type": type(value).__name__, "key": leaf}
    if (kind := _scalar_kind(value)) is not None:
        arrays[leaf] = np.array(value)
        return {"kind": kind, "key": leaf}
    if isinstance(value, np.ndarray):
        if value.dtype.hasobject:
            raise TypeError(f"cannot save {where}: an array of Python objects (dtype {value.dtype}).")
        arrays[leaf] = value
        return {"kind": "array", "key": leaf}
    prefix = f"{key}/" if key else ""
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        fields = [f.name for f in dataclasses.fields(value) if f.init]
        return {"kind": "dataclass", "type": type(value).__name__,
                "fields": {name: _encode(getattr(value, name), prefix + name, arrays) for name in fields}}
    if isinstance(value, (list, tuple)):
        container = "tuple" if isinstance(value, tuple) else "list"
        if value and (kind := _column_kind(value)) is not None:
            arrays[leaf] = np.array(value)
            return {"kind": "scalars", "container": container, "type": kind, "key": leaf}
        if (cls := _records_class(value)) is not None:
            names = [f.name for f in dataclasses.fields(cls) if f.init]
            for name in names:
                arrays[prefix + name] = np.array([getattr(item, name) for item in value])
            return {"kind": "records", "container": container, "type": cls.__name__,
                    "columns": {name: {"kind": _column_kind(getattr(item, name) for item in value),
                                       "key": prefix + name} for name in names}}
        return {"kind": container, "items": [_encode(item, f"{prefix}{k}", arrays) for k, item in enumerate(value)]}
    if isinstance(value, Mapping):
        if not all(isinstance(name, str) for name in value):
            raise TypeError(f"cannot save {where}: a dict whose keys are not all strings.")
        return {"kind": "dict", "items": {name: _encode(item, prefix + name, arrays) for name, item in value.items()}}
    raise TypeError(f"cannot save {where}: a {type(value).__name__} is not data (arrays, numbers, strings, None, "
                    f"enums, dataclasses, lists, tuples and dicts of them).")


def is_data(value: Any) -> bool:
    """Whether :func:`write_archive` can store ``value`` (functions, for one, it cannot).

    Parameters
    ----------
    value : object
        Anything.

    Returns
    -------
    bool
    """
    try:
        _encode(value, "value", {})
    except TypeError:
        return False
    return True


def write_archive(path: str | os.PathLike, value: Any) -> Path:
    """Write ``value`` (a dataclass, or any nesting of the kinds below) to the ``.npz`` file ``path``.

    Parameters
    ----------
    path : str or path-like
        The file to write, ending in ``.npz``; it is replaced if it exists.
    value : object
        Arrays (not of Python objects), numbers, strings, None, enum members, dataclasses (their
        ``init`` fields) and lists, tuples and string-keyed dicts of these.

    Returns
    -------
    pathlib.Path
        ``path``.

    Raises
    ------
    ValueError
        If ``path`` does not end in ``.npz``.
    TypeError
        If part of ``value`` is none of the kinds above (the message gives its path in the value).
    """
    path = Path(path)
    if path.suffix != ".npz":
        raise ValueError(f"'path' must end in .npz (the file is a NumPy .npz archive), got {str(path)!r}.")
    arrays: dict[str, np.ndarray] = {}
    root = _encode(value, "", arrays)
    arrays[_MANIFEST] = np.array(json.dumps({"format": ARCHIVE_FORMAT, "root": root}))
    with path.open("wb") as file:
        np.savez_compressed(file, **arrays)
    return path


def _decode(node: dict[str, Any], arrays: Mapping[str, np.ndarray], types: Mapping[str, type]) -> Any:
    """The value of a manifest node (the inverse of :func:`_encode`)."""
    kind = node["kind"]
    if kind == "none":
        return None
    if kind in _SCALARS:
        return _SCALARS[kind](arrays[node["key"]][()])
    if kind == "array":
        return arrays[node["key"]]
    if kind == "scalars":
        values = [_SCALARS[node["type"]](item) for item in arrays[node["key"]].tolist()]
        return tuple(values) if node["container"] == "tuple" else values
    if kind in ("list", "tuple"):
        items = [_decode(item, arrays, types) for item in node["items"]]
        return tuple(items) if kind == "tuple" else items
    if kind == "dict":
        return {name: _decode(item, arrays, types) for name, item in node["items"].items()}
    cls = types.get(node.get("type"))
    if cls is None:
        raise ValueError(f"the file holds a {node.get('type')!r}, which is not one of {sorted(types)}.")
    if kind == "enum":
        return cls[str(arrays[node["key"]][()])]
    if kind == "dataclass":
        return _construct(cls, {name: _decode(item, arrays, types) for name, item in node["fields"].items()})
    if kind == "records":
        columns = {name: [_SCALARS[column["kind"]](item) for item in arrays[column["key"]].tolist()]
                   for name, column in node["columns"].items()}
        length = len(next(iter(columns.values()), []))
        items = [_construct(cls, {name: values[k] for name, values in columns.items()}) for k in range(length)]
        return tuple(items) if node["container"] == "tuple" else items
    raise ValueError(f"the file holds a node of unknown kind {kind!r}.")


def _construct(cls: type, values: dict[str, Any]) -> Any:
    """``cls(**values)`` for the fields ``cls`` has; a field the file lacks takes its default, if it has one."""
    fields = [f for f in dataclasses.fields(cls) if f.init]
    missing = [f.name for f in fields if f.name not in values
               and f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING]
    if missing:
        raise ValueError(f"the file's {cls.__name__} has no field {', '.join(missing)} (written by an older seqcvx?).")
    return cls(**{f.name: values[f.name] for f in fields if f.name in values})


def read_archive(path: str | os.PathLike, types: Iterable[type]) -> Any:
    """Read a value written by :func:`write_archive`.

    Parameters
    ----------
    path : str or path-like
        The ``.npz`` file.
    types : iterable of type
        The dataclasses and enums the file may hold, found by their class names.

    Returns
    -------
    object
        The value, with arrays as read (not memory-mapped: the file is closed on return).

    Raises
    ------
    ValueError
        If the file has no seqcvx manifest, another format, or a class not in ``types``.
    """
    registry = {cls.__name__: cls for cls in types}
    with np.load(Path(path), allow_pickle=False) as archive:
        if _MANIFEST not in archive.files:
            raise ValueError(f"{str(path)!r} is not a seqcvx archive: it has no {_MANIFEST!r} entry.")
        manifest = json.loads(str(archive[_MANIFEST][()]))
        if manifest.get("format") != ARCHIVE_FORMAT:
            raise ValueError(f"{str(path)!r} is in the format {manifest.get('format')!r}, not {ARCHIVE_FORMAT!r}.")
        arrays = {name: archive[name] for name in archive.files if name != _MANIFEST}
    return _decode(manifest["root"], arrays, registry)
