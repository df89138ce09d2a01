"""Loading and merging configuration files: one convention for the env, the NMPC and training.

Owns: safe, bounded YAML/JSON loading (errors name the file), the one strict deep merge (an
unknown key raises naming its dotted path), and ``extends:`` (a file states only its differences
from its base). Imports nothing from the rest of the package.
"""

from __future__ import annotations

import copy
import json
from pathlib import Path
from typing import Any, Callable, Mapping

import yaml

__all__ = ["load_file", "deep_merge", "load_layered", "packaged_config", "resolve_config_file",
           "MAX_YAML_NODES", "MAX_FILE_BYTES"]

# A configuration or scenario file is small; these bounds stop a YAML alias bomb (a few lines
# that expand to billions of nodes) or a stray binary from hanging or exhausting memory.
MAX_FILE_BYTES = 4 * 1024 * 1024
MAX_YAML_NODES = 200_000


def _expanded_size(node: yaml.Node, memo: dict[int, int]) -> int:
    """Nodes the document holds once every alias is expanded (memoised per node, so an alias
    chain is measured without being expanded)."""
    key = id(node)
    if key not in memo:
        memo[key] = MAX_YAML_NODES + 1          # a node being measured: recursion guard
        if isinstance(node, yaml.SequenceNode):
            n = 1 + sum(_expanded_size(c, memo) for c in node.value)
        elif isinstance(node, yaml.MappingNode):
            n = 1 + sum(_expanded_size(k, memo) + _expanded_size(v, memo) for k, v in node.value)
        else:
            n = 1
        memo[key] = min(n, MAX_YAML_NODES + 1)
    return memo[key]


def _no_duplicate_keys(node: yaml.Node, seen: set[int]) -> None:
    """``yaml.YAMLError`` at a mapping that states a key twice (YAML would keep the last one
    silently, hiding the first)."""
    if id(node) in seen:
        return
    seen.add(id(node))
    if isinstance(node, yaml.MappingNode):
        keys: dict[Any, int] = {}
        for k, _ in node.value:
            if isinstance(k, yaml.ScalarNode) and k.tag != "tag:yaml.org,2002:merge":
                if k.value in keys:
                    raise yaml.YAMLError(f"line {k.start_mark.line + 1}: duplicate key "
                                         f"{k.value!r} (first on line {keys[k.value]})")
                keys[k.value] = k.start_mark.line + 1
    if isinstance(node, (yaml.MappingNode, yaml.SequenceNode)):
        for item in node.value:
            for child in (item if isinstance(item, tuple) else (item,)):
                _no_duplicate_keys(child, seen)


def _safe_yaml(text: str) -> Any:
    loader = yaml.SafeLoader(text)
    try:
        node = loader.get_single_node()
        if node is None:
            return None
        if _expanded_size(node, {}) > MAX_YAML_NODES:
            raise yaml.YAMLError(f"more than {MAX_YAML_NODES} nodes once aliases are expanded "
                                 "(an alias bomb?)")
        _no_duplicate_keys(node, set())
        return loader.construct_document(node)
    finally:
        loader.dispose()


def _json_object(pairs: list[tuple[str, Any]]) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for k, v in pairs:
        if k in out:
            raise json.JSONDecodeError(f"duplicate key {k!r}", "", 0)
        out[k] = v
    return out


def load_file(path: str | Path, what: str = "config") -> Any:
    """The content of a YAML or JSON file (``.json`` is parsed as JSON, anything else as YAML).

    Every failure is a ``ValueError`` that names ``what`` and the path: a missing file, a binary
    or non-UTF-8 file, a file over ``MAX_FILE_BYTES``, a parse error, an alias bomb, a key stated
    twice in one mapping.
    """
    p = Path(path)
    if not p.is_file():
        raise ValueError(f"{what}: no such file {p}")
    size = p.stat().st_size
    if size > MAX_FILE_BYTES:
        raise ValueError(f"{what}: {p} is {size} bytes (more than {MAX_FILE_BYTES}); not a config")
    try:
        text = p.read_text(encoding="utf-8")
    except UnicodeDecodeError as e:
        raise ValueError(f"{what}: {p} is not UTF-8 text ({e.reason} at byte {e.start})") from None
    if "\x00" in text:
        raise ValueError(f"{what}: {p} is a binary file, not YAML/JSON")
    try:
        if p.suffix.lower() == ".json":
            return json.loads(text, object_pairs_hook=_json_object)
        return _safe_yaml(text)
    except (yaml.YAMLError, json.JSONDecodeError, RecursionError) as e:
        raise ValueError(f"{what}: cannot parse {p}: {e}") from None


def deep_merge(base: Mapping[str, Any], over: Mapping[str, Any] | None, where: str = "",
               open_keys: frozenset[str] = frozenset()) -> dict[str, Any]:
    """``over`` merged into a deep copy of ``base``: mappings merge key by key, anything else
    replaces. A key of ``over`` that ``base`` lacks raises ``ValueError`` naming its dotted path,
    except below a dotted path listed in ``open_keys`` (free-form sections); a mapping given where
    ``base`` holds a value (or the reverse) raises too."""
    if over is None:
        return copy.deepcopy(dict(base))
    if not isinstance(over, Mapping):
        raise ValueError(f"{where.rstrip('.') or 'config'}: expected a mapping, got "
                         f"{type(over).__name__} {over!r}"[:200])
    out = copy.deepcopy(dict(base))
    free = where.rstrip(".") in open_keys
    for k, v in over.items():
        key = f"{where}{k}"
        if not isinstance(k, str):
            raise ValueError(f"{key}: keys must be strings, got {type(k).__name__}")
        if k not in out:
            if not free:
                raise ValueError(f"{key}: unknown key (expected one of {sorted(out)})")
            out[k] = copy.deepcopy(v)
        elif isinstance(out[k], Mapping):
            if not isinstance(v, Mapping):
                raise ValueError(f"{key}: expected a mapping, got {v!r}"[:200])
            out[k] = deep_merge(out[k], v, key + ".", open_keys)
        elif isinstance(v, Mapping) and out[k] is not None:
            raise ValueError(f"{key}: expected a value, got a mapping")
        else:
            out[k] = copy.deepcopy(v)
    return out


def packaged_config(kind: str, name: str) -> Path:
    """Path of a packaged config, ``configs/<kind>/<name>.yaml`` (``name`` with or without the
    suffix)."""
    from importlib import resources

    stem = name[:-5] if name.endswith(".yaml") else name
    return Path(str(resources.files("morph_gym.configs").joinpath(kind, f"{stem}.yaml")))


def resolve_config_file(name: str | Path, kind: str, here: Path | None = None) -> Path:
    """A config file: a path (relative to ``here``, the including file's folder, for
    ``extends``), else a packaged ``configs/<kind>/`` name; ``ValueError`` when neither exists."""
    p = Path(name)
    if here is not None and not p.is_absolute() and (here / p).is_file():
        return here / p
    if p.is_file():
        return p
    if p.parent == Path(".") and p.suffix in ("", ".yaml"):
        packaged = packaged_config(kind, str(p))
        if packaged.is_file():
            return packaged
    raise ValueError(f"config: no such file {name} (nor a packaged {kind} config)")


def load_layered(path: str | Path, what: str = "config",
                 resolve: Callable[[str, Path], Path] | None = None,
                 open_keys: frozenset[str] = frozenset(), _seen: tuple[Path, ...] = ()
                 ) -> dict[str, Any]:
    """A mapping from ``path`` with its ``extends:`` chain applied (base first, then this file,
    strictly merged). ``extends`` names a file relative to this one, or whatever ``resolve(name,
    this_dir)`` turns it into (e.g. a packaged config name). Cycles raise ``ValueError``."""
    p = Path(path).resolve()
    if p in _seen:
        raise ValueError(f"{what}: extends cycle {' -> '.join(str(s) for s in (*_seen, p))}")
    data = load_file(p, what)
    if data is None:
        data = {}
    if not isinstance(data, Mapping):
        raise ValueError(f"{what}: {p} must hold a mapping, got {type(data).__name__}")
    data = dict(data)
    base_name = data.pop("extends", None)
    if base_name is None:
        return data
    if not isinstance(base_name, str):
        raise ValueError(f"{what}: {p}: extends must be a file name, got {base_name!r}")
    base_path = resolve(base_name, p.parent) if resolve else p.parent / base_name
    base = load_layered(base_path, what, resolve, open_keys, (*_seen, p))
    try:
        return deep_merge(base, data, open_keys=open_keys)
    except ValueError as e:
        raise ValueError(f"{what}: {p}: {e}") from None
