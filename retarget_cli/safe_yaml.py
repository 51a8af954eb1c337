"""Bounded YAML reading for every YAML file the tool reads (model files, robot configs, side files).

``load_yaml(path, what, limits)`` returns plain Python data (dict, list, str, int, float, bool,
None, and the other YAML 1.1 scalars PyYAML's safe loader knows) or raises one ``RetargetError``
line naming the file and, where the parser knows it, the line. Bounds, checked before anything is
built from the file:

- size of the document (``max_bytes``), read once; a file that cannot be opened (missing, a
  folder, a name too long for the file system) is a one-line error, not an ``OSError``;
- text must be UTF-8 (the line of the first bad byte is named);
- anchors and aliases are refused: the project's files are written without them, and an alias
  is how a small file expands into billions of values ("billion laughs");
- a key given twice in one mapping is refused, naming the key and both lines (PyYAML keeps the
  last one in silence; keys that compare equal, ``1`` and ``1.0``, count as the same key);
- nesting depth (``max_depth``; libyaml's own limit is 1000, deep enough to overflow Python's
  recursion in later code), entries per sequence or mapping (``max_items``) and characters per
  scalar (``max_string``);
- integers must fit in 64 bits (a 400-digit number is refused where it is read, with its line,
  instead of overflowing later in a float or int64 conversion).

Parsing uses libyaml (``yaml.CSafeLoader``) where PyYAML was built with it, else the pure-Python
``SafeLoader`` (whose recursion errors are caught). The composed node tree is then walked once,
without recursion, checking the bounds and building the values; numeric scalars take a fast path
(``float(text)``), everything else PyYAML's ``SafeConstructor``, so the values are those of
``yaml.safe_load`` for every file within the bounds.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import yaml
from yaml.constructor import SafeConstructor
from yaml.nodes import MappingNode, Node, ScalarNode, SequenceNode

from .errors import RetargetError, clipped, short_repr

_LOADER = getattr(yaml, "CSafeLoader", None) or yaml.SafeLoader
#: True when libyaml does the parsing (the fast path; pure Python is about 7x slower).
USES_LIBYAML = _LOADER is not yaml.SafeLoader

_INT64 = (1 << 63) - 1
_FLOAT_TAG = "tag:yaml.org,2002:float"
_INT_TAG = "tag:yaml.org,2002:int"
_STR_TAG = "tag:yaml.org,2002:str"
_NULL_TAG = "tag:yaml.org,2002:null"
_BOOL_TAG = "tag:yaml.org,2002:bool"
_SEQ_TAG = "tag:yaml.org,2002:seq"
_MAP_TAG = "tag:yaml.org,2002:map"


@dataclass(frozen=True)
class YamlLimits:
    """Bounds on one YAML document (see the module docstring)."""

    max_bytes: int
    max_depth: int = 32
    max_items: int = 100_000
    max_string: int = 65_536


#: Model files: a 200,000-term model is about 55 MB; its term tables are the longest sequences.
MODEL_LIMITS = YamlLimits(max_bytes=512 * 1024 * 1024, max_depth=32, max_items=2_000_000, max_string=65_536)
#: Robot configs and small side files written by hand.
CONFIG_LIMITS = YamlLimits(max_bytes=4 * 1024 * 1024, max_depth=32, max_items=10_000, max_string=65_536)


def load_yaml(path: str | os.PathLike[str], what: str = "YAML file", limits: YamlLimits = CONFIG_LIMITS,
              label: str | None = None) -> Any:
    """Read and parse ``path`` within ``limits``; one-line ``RetargetError`` naming ``what`` and the file
    (as ``label`` when given, e.g. ``--grid grid.yaml``)."""
    where = label if label is not None else path
    try:
        with open(path, "rb") as handle:
            data = handle.read(limits.max_bytes + 1)
    except (OSError, ValueError) as exc:  # ValueError: embedded NUL in the name
        reason = getattr(exc, "strerror", None) or str(exc)
        raise RetargetError(f"{_name(where)}: cannot read {what} ({reason})") from None
    return parse_yaml(data, where, what, limits)


def read_bounded(path: str | os.PathLike[str], what: str, max_bytes: int) -> bytes:
    """The bytes of ``path`` (at most ``max_bytes``); one-line errors for anything that stops reading."""
    try:
        with open(path, "rb") as handle:
            data = handle.read(max_bytes + 1)
    except (OSError, ValueError) as exc:  # ValueError: embedded NUL in the name
        reason = getattr(exc, "strerror", None) or str(exc)
        raise RetargetError(f"{_name(path)}: cannot read {what} ({reason})") from None
    if len(data) > max_bytes:
        raise RetargetError(f"{_name(path)}: {what} is larger than the {max_bytes} bytes this tool reads")
    return data


def parse_yaml(data: bytes, path: str | os.PathLike[str], what: str = "YAML file",
               limits: YamlLimits = CONFIG_LIMITS) -> Any:
    """Parse YAML ``data`` (bytes, UTF-8) read from ``path`` within ``limits``."""
    where = _name(path)
    if len(data) > limits.max_bytes:
        raise RetargetError(f"{where}: {what} is larger than the {limits.max_bytes} bytes this tool reads")
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as exc:
        line = data.count(b"\n", 0, exc.start) + 1
        raise RetargetError(f"{where}: not a YAML {what} file (not UTF-8 text: byte {exc.start}, line {line})") from None
    loader = _LOADER(text)
    try:
        root = loader.get_single_node()
    except yaml.YAMLError as exc:
        raise RetargetError(f"{where}: not a YAML {what} file ({_yaml_problem(exc)})") from None
    except RecursionError:  # the pure-Python composer recurses per nesting level
        raise RetargetError(f"{where}: {what} nests deeper than {limits.max_depth} levels") from None
    finally:
        loader.dispose()
    if root is None:
        return None
    return _Builder(where, what, limits).build(root)


def _name(path: str | os.PathLike[str]) -> str:
    text = os.fspath(path) if not isinstance(path, (str, Path)) else str(path)
    return clipped(text, 200)


def _yaml_problem(exc: yaml.YAMLError) -> str:
    mark = getattr(exc, "problem_mark", None)
    problem = getattr(exc, "problem", None) or str(exc)
    if mark is not None:
        return f"{problem} at line {mark.line + 1}, column {mark.column + 1}"
    return str(problem)


class _Builder:
    """Walks a composed node tree with an explicit stack: bounds first, then values."""

    def __init__(self, where: str, what: str, limits: YamlLimits) -> None:
        self.where, self.what, self.limits = where, what, limits
        self.constructor = SafeConstructor()

    def fail(self, node: Node, problem: str) -> RetargetError:
        return RetargetError(f"{self.where}: {self.what} {problem} at line {node.start_mark.line + 1}")

    def build(self, root: Node) -> Any:
        limits = self.limits
        seen: set[int] = set()
        result: list[Any] = [None]
        # Each entry: (node, depth, container, key) -- the value built from node goes to container[key].
        stack: list[tuple[Node, int, Any, Any]] = [(root, 1, result, 0)]
        pending_keys: list[tuple[dict, list[tuple[Any, Any]], Node]] = []
        while stack:
            node, depth, container, key = stack.pop()
            ident = id(node)
            if ident in seen:
                raise self.fail(node, "uses an alias (*name) of the anchored value; anchors and aliases are not accepted;"
                                      " the anchor is")
            seen.add(ident)
            kind = type(node)
            if kind is ScalarNode:
                container[key] = self.scalar(node)
                continue
            if depth > limits.max_depth:
                raise self.fail(node, f"nests deeper than {limits.max_depth} levels")
            values = node.value
            if len(values) > limits.max_items:
                raise self.fail(node, f"has a {'sequence' if kind is SequenceNode else 'mapping'} of "
                                      f"{len(values)} entries (at most {limits.max_items})")
            if kind is SequenceNode:
                if node.tag != _SEQ_TAG:
                    raise self.fail(node, f"has an unsupported tag {node.tag}")
                if values and all(type(child) is ScalarNode for child in values):
                    # Rows of numbers (the bulk of a model file): no stack traffic.
                    before = len(seen)
                    seen.update(map(id, values))
                    if len(seen) - before != len(values):
                        raise self.fail(node, "uses an alias (*name) of the anchored value; anchors and aliases are not accepted;"
                                      " the anchor is")
                    container[key] = [self.scalar(child) for child in values]
                    continue
                items: list[Any] = [None] * len(values)
                container[key] = items
                for index in range(len(values) - 1, -1, -1):
                    stack.append((values[index], depth + 1, items, index))
            elif kind is MappingNode:
                if node.tag != _MAP_TAG:
                    raise self.fail(node, f"has an unsupported tag {node.tag}")
                mapping: dict[Any, Any] = {}
                container[key] = mapping
                slots: list[Any] = [None] * (2 * len(values))
                for index in range(len(values) - 1, -1, -1):
                    key_node, value_node = values[index]
                    if type(key_node) is not ScalarNode:
                        raise self.fail(key_node, "has a mapping key that is not a plain value")
                    if key_node.tag == "tag:yaml.org,2002:merge":
                        raise self.fail(key_node, "uses a merge key (<<); it is not accepted")
                    stack.append((value_node, depth + 1, slots, 2 * index + 1))
                    stack.append((key_node, depth + 1, slots, 2 * index))
                pending_keys.append((mapping, slots, node))
            else:  # pragma: no cover - the composer makes only the three node kinds
                raise self.fail(node, f"has an unsupported node {kind.__name__}")
        # Mappings are filled once every key and value has been built (a value may be a container
        # that was still empty when its mapping was made; the objects are shared, so that is fine).
        for mapping, slots, node in pending_keys:
            for index in range(0, len(slots), 2):
                k = slots[index]
                try:
                    if k in mapping:
                        raise self.duplicate(node, slots, index)
                    mapping[k] = slots[index + 1]
                except TypeError:
                    raise self.fail(node, f"has a mapping key that cannot be used ({type(k).__name__})") from None
        return result[0]

    def duplicate(self, node: MappingNode, slots: list[Any], index: int) -> RetargetError:
        """A key given twice in one mapping (PyYAML keeps the last in silence): both lines named."""
        key = slots[index]
        first = next(i for i in range(0, index, 2) if slots[i] == key)
        line = node.value[index // 2][0].start_mark.line + 1
        first_line = node.value[first // 2][0].start_mark.line + 1
        return RetargetError(f"{self.where}: {self.what} has the key {short_repr(key)} twice, at lines {first_line} "
                             f"and {line}; give each key once")

    def scalar(self, node: ScalarNode) -> Any:
        value = node.value
        if len(value) > self.limits.max_string:
            raise self.fail(node, f"has a value of {len(value)} characters (at most {self.limits.max_string})")
        tag = node.tag
        if tag == _STR_TAG:
            return value
        if tag == _FLOAT_TAG:
            try:
                return float(value)
            except ValueError:  # .inf, .nan, 1:30.5 (sexagesimal)
                return self.constructor.construct_yaml_float(node)
        if tag == _INT_TAG:
            try:
                number = int(value)
            except ValueError:  # 0x1f, 0o17, 1_000, sexagesimal; or beyond Python's digit limit
                try:
                    number = self.constructor.construct_yaml_int(node)
                except ValueError:
                    raise self.fail(node, f"has an integer of {len(value)} digits, beyond the 64-bit range") from None
            if not -_INT64 - 1 <= number <= _INT64:
                raise self.fail(node, f"has an integer of {len(value.lstrip('+-'))} digits, beyond the 64-bit range")
            return number
        if tag == _NULL_TAG:
            return None
        if tag == _BOOL_TAG:
            return self.constructor.construct_yaml_bool(node)
        constructor = self.constructor.yaml_constructors.get(tag)
        if constructor is None or tag in ("tag:yaml.org,2002:omap", "tag:yaml.org,2002:pairs", "tag:yaml.org,2002:set"):
            raise self.fail(node, f"has an unsupported tag {tag}")
        try:
            return constructor(self.constructor, node)
        except (yaml.YAMLError, ValueError, TypeError, OverflowError) as exc:
            raise self.fail(node, f"has a value that cannot be read as {tag.rsplit(':', 1)[-1]} ({type(exc).__name__})") from None
