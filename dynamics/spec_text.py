"""Spec files as text: YAML, JSON and TOML read exactly (numbers as written, no duplicate
keys, no tags), into the nested mapping the spec's schema is checked on."""

from __future__ import annotations

import json
import tomllib
from decimal import Decimal, InvalidOperation
from pathlib import Path
from typing import Any

import yaml

from dynamics.errors import SpecError

__all__ = ["FORMATS", "MAX_SPEC_BYTES", "read_file", "read_mapping", "read_text"]

#: Spec formats by file extension.
FORMATS = {".yaml": "yaml", ".yml": "yaml", ".json": "json", ".toml": "toml"}
#: Largest spec file read, in bytes.
MAX_SPEC_BYTES = 64 * 1024 * 1024


class _ExactYamlLoader(yaml.SafeLoader):
    """SafeLoader that keeps float literals exact (Decimal) and rejects duplicate keys."""


def _yaml_float(loader: yaml.SafeLoader, node: yaml.ScalarNode) -> object:
    text = str(node.value).replace("_", "")
    if ":" in text:  # YAML 1.1 sexagesimal; no exact reading is worth supporting
        return loader.construct_yaml_float(node)
    try:
        return Decimal(text.lower().replace(".inf", "Infinity").replace(".nan", "NaN"))
    except InvalidOperation:
        return loader.construct_yaml_float(node)


def _yaml_mapping(loader: yaml.SafeLoader, node: yaml.MappingNode) -> dict[Any, Any]:
    loader.flatten_mapping(node)
    result: dict[Any, Any] = {}
    for key_node, value_node in node.value:
        key = loader.construct_object(key_node, deep=True)
        if key in result:
            mark = key_node.start_mark
            raise yaml.constructor.ConstructorError(
                None, None, f"duplicate key {key!r} at line {mark.line + 1}", mark
            )
        result[key] = loader.construct_object(value_node, deep=True)
    return result


_ExactYamlLoader.add_constructor("tag:yaml.org,2002:float", _yaml_float)
_ExactYamlLoader.add_constructor(yaml.resolver.BaseResolver.DEFAULT_MAPPING_TAG, _yaml_mapping)


def _json_pairs(pairs: list[tuple[str, Any]]) -> dict[str, Any]:
    result: dict[str, Any] = {}
    for key, value in pairs:
        if key in result:
            raise ValueError(f"duplicate key {key!r}")
        result[key] = value
    return result


def read_text(text: str, fmt: str, source: str) -> object:
    try:
        if fmt == "yaml":
            return yaml.load(text, Loader=_ExactYamlLoader)  # noqa: S506 - a SafeLoader subclass
        if fmt == "json":
            return json.loads(
                text, parse_float=Decimal, parse_constant=float, object_pairs_hook=_json_pairs
            )
        if fmt == "toml":
            return tomllib.loads(text, parse_float=Decimal)
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f" at line {mark.line + 1}, column {mark.column + 1}" if mark else ""
        problem = getattr(exc, "problem", None) or str(exc).splitlines()[0]
        raise SpecError(source, "", f"malformed YAML{where}: {problem}.") from None
    except json.JSONDecodeError as exc:
        raise SpecError(
            source, "", f"malformed JSON at line {exc.lineno}, column {exc.colno}: {exc.msg}."
        ) from None
    except tomllib.TOMLDecodeError as exc:
        raise SpecError(source, "", f"malformed TOML: {exc}.") from None
    except (ValueError, RecursionError) as exc:
        raise SpecError(source, "", f"malformed {fmt.upper()}: {exc}.") from None
    raise SpecError(source, "", f"unknown spec format {fmt!r}; use yaml, json or toml.")


def read_file(path: Path) -> tuple[str, str]:
    """The text and format of a spec-like file, or a SpecError naming the file."""
    fmt = FORMATS.get(path.suffix.lower())
    if fmt is None:
        raise SpecError(
            str(path),
            "",
            f"unknown file extension {path.suffix!r}; use .yaml, .yml, .json or .toml.",
        )
    try:
        if path.stat().st_size > MAX_SPEC_BYTES:
            raise SpecError(str(path), "", f"the file is larger than {MAX_SPEC_BYTES} bytes.")
        text = path.read_text("utf-8")
    except FileNotFoundError:
        raise SpecError(str(path), "", "no such file.") from None
    except IsADirectoryError:
        raise SpecError(str(path), "", "is a directory, not a spec file.") from None
    except UnicodeDecodeError:
        raise SpecError(str(path), "", "the file is not UTF-8 text.") from None
    except OSError as exc:
        raise SpecError(str(path), "", f"cannot read the file ({exc.strerror}).") from None
    return text, fmt


def read_mapping(path: str | Path) -> object:
    """Read a YAML, JSON or TOML file with the spec files' exact reading of numbers."""
    text, fmt = read_file(Path(path))
    return read_text(text, fmt, str(path))
