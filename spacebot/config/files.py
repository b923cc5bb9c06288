"""Where spacebot's files are and how they load: the ``package://spacebot/``
URLs of the shipped models, and typed YAML loading with errors that name the
file, line and key (Drake's ``yaml_load_typed``; unknown keys are errors)."""

from __future__ import annotations

import dataclasses
import importlib.resources
import os
from pathlib import Path
from typing import Optional

import numpy as np
from pydrake.common.yaml import yaml_load_typed

from spacebot.core.errors import ConfigError

MODELS_DIR = Path(importlib.resources.files("spacebot.models"))
"""The ``models/`` folder (installed as ``spacebot.models``), the Drake package
``spacebot``: a real directory, as Drake's package map needs one."""

PACKAGE_XML = MODELS_DIR / "package.xml"
DEFAULT_SYSTEM_URL = "package://spacebot/paper_system.yaml"
REFERENCE_TASK_URL = "package://spacebot/tasks/reference.yaml"

def resolve_url(url: str, relative_to: Optional[Path] = None) -> Path:
    """Returns the file behind a ``package://spacebot/...`` URL or a path.

    Relative paths are taken relative to ``relative_to`` (a folder).
    """
    if url.startswith("package://"):
        from pydrake.multibody.parsing import PackageMap

        package_map = PackageMap.MakeEmpty()
        package_map.AddPackageXml(str(PACKAGE_XML))
        try:
            return Path(package_map.ResolveUrl(url))
        except RuntimeError as e:
            raise ConfigError(f"cannot resolve {url!r}: {e}") from None
    path = Path(url)
    if not path.is_absolute() and relative_to is not None:
        path = relative_to / path
    return path


def _compose(filename: Path):
    """The YAML node tree of filename (ConfigError for unreadable or malformed
    YAML, an empty file, a root that is not a mapping, a key given twice)."""
    import yaml

    try:
        root = yaml.compose(filename.read_text(encoding="utf-8"), Loader=yaml.SafeLoader)
    except UnicodeDecodeError as e:
        raise ConfigError(f"{filename}: not a text file ({e.reason})") from None
    except yaml.YAMLError as e:
        message = " ".join(str(e).split())
        raise ConfigError(f"{filename}: malformed YAML: {message}") from None
    if root is None:
        raise ConfigError(f"{filename}: the file is empty")
    if not isinstance(root, yaml.MappingNode):
        kind = "a list" if isinstance(root, yaml.SequenceNode) else f"{root.value!r}"
        raise ConfigError(f"{filename}: must be a mapping of keys (key: value), got {kind}")
    stack = [root]
    while stack:
        node = stack.pop()
        if isinstance(node, yaml.MappingNode):
            seen = set()
            for key, value in node.value:
                name = getattr(key, "value", None)
                if isinstance(name, str) and name in seen:
                    raise ConfigError(
                        f"{filename}: line {key.start_mark.line + 1}: key {name!r} "
                        "is given twice"
                    )
                seen.add(name)
                stack.append(value)
        elif isinstance(node, yaml.SequenceNode):
            stack.extend(node.value)
    return root


def _type_problem(schema, node, where: str = "") -> Optional[str]:
    """The first key unknown to schema, or value whose type does not fit it, in
    the YAML node tree, as "key: expected ..., got ..." (None when all fit).
    Used to name the key when Drake's reader refuses without saying where."""
    import typing

    import yaml

    origin = typing.get_origin(schema)
    args = typing.get_args(schema)
    if origin is typing.Union:  # Optional[X]
        if isinstance(node, yaml.ScalarNode) and node.tag.endswith(":null"):
            return None
        return _type_problem([a for a in args if a is not type(None)][0], node, where)
    if dataclasses.is_dataclass(schema):
        if not isinstance(node, yaml.MappingNode):
            return f"{where or 'the file'}: expected a mapping of keys, got {node.value!r}"
        hints = typing.get_type_hints(schema)
        for key, value in node.value:
            if key.value not in hints:
                return (
                    f"{where or 'top level'}: unknown key {key.value!r} (known: "
                    f"{', '.join(hints)})"
                )
            name = f"{where}.{key.value}" if where else key.value
            problem = _type_problem(hints[key.value], value, name)
            if problem:
                return problem
        return None
    if origin is list:
        if not isinstance(node, yaml.SequenceNode):
            return f"{where}: expected a list, got {node.value!r}"
        for i, item in enumerate(node.value):
            problem = _type_problem(args[0], item, f"{where}[{i}]")
            if problem:
                return problem
        return None
    if not isinstance(node, yaml.ScalarNode):
        return f"{where}: expected a single value, got a {node.id}"
    if schema is float and not node.tag.endswith((":float", ":int")):
        return f"{where}: expected a number, got {node.value!r}"
    if schema is int and not node.tag.endswith(":int"):
        return f"{where}: expected an integer, got {node.value!r}"
    return None


def LoadTyped(schema, filename: Path, prepare=None):
    """filename read as schema (a dataclass), ConfigError naming the key on
    any problem.  prepare: a function (root, filename) -> root that rewrites
    the YAML node tree before Drake's reader sees it (for a key that takes
    two forms, which Drake's reader cannot tell apart), or None."""
    filename = Path(filename)
    if filename.is_dir():
        raise ConfigError(f"{filename}: is a folder, not a file")
    if not filename.is_file():
        raise ConfigError(f"{filename}: no such file")
    root = _compose(filename)
    if prepare is not None:
        root = prepare(root, filename)
    try:
        if prepare is not None:
            import yaml

            return yaml_load_typed(schema=schema, data=yaml.serialize(root))
        return yaml_load_typed(schema=schema, filename=os.fspath(filename))
    except (RuntimeError, ValueError, TypeError) as e:
        message = _type_problem(schema, root) or " ".join(str(e).split())
        raise ConfigError(f"{filename}: {message}") from None
    except Exception as e:  # yaml.YAMLError and friends from the YAML reader.
        message = " ".join(str(e).split())
        raise ConfigError(f"{filename}: malformed YAML: {message}") from None


def Vector3(filename, key, value, size=3) -> np.ndarray:
    array = np.asarray(value, dtype=float)
    if array.shape != (size,):
        raise ConfigError(
            f"{filename}: {key} must have {size} numbers, got {list(value)!r}"
        )
    if not np.all(np.isfinite(array)):
        raise ConfigError(f"{filename}: {key} must be finite, got {list(value)!r}")
    return array


def RequireKey(filename, key, value):
    if value in ("", None) or (isinstance(value, list) and not value):
        raise ConfigError(f"{filename}: required key {key!r} is missing")
