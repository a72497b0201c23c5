"""Building blocks of the vector files' JSON Schemas (draft 2020-12, closed objects).

Each vector kind declares its group and test properties with these helpers;
:func:`file_schema` wraps them in the envelope every file shares. Every object schema produced
here (apart from the ``if`` conditions that pick a group's schema by its ``type``) has
``additionalProperties: false`` and lists every property as required unless named in
``optional``.
"""

from __future__ import annotations

from typing import Any

DRAFT = "https://json-schema.org/draft/2020-12/schema"

HEX = {"type": "string", "pattern": "^([0-9a-f]{2})*$"}
U32_HEX = {"type": "string", "pattern": "^[0-9a-f]{8}$"}
F64_BITS = {"type": "string", "pattern": "^[0-9a-f]{16}$"}
F64_JSON = {"oneOf": [{"type": "number"}, {"enum": ["nan", "inf", "-inf"]}]}
INT = {"type": "integer"}
STR = {"type": "string"}
BOOL = {"type": "boolean"}


def int_range(lo: int, hi: int) -> dict[str, Any]:
    return {"type": "integer", "minimum": lo, "maximum": hi}


def enum(*values: Any) -> dict[str, Any]:
    return {"enum": list(values)}


def array(items: dict[str, Any], min_items: int = 0, max_items: int | None = None) -> dict[str, Any]:
    d: dict[str, Any] = {"type": "array", "items": items, "minItems": min_items}
    if max_items is not None:
        d["maxItems"] = max_items
    return d


def obj(properties: dict[str, Any], optional: tuple[str, ...] = ()) -> dict[str, Any]:
    """A closed object: every property required unless listed in ``optional``."""
    return {"type": "object", "additionalProperties": False, "properties": properties,
            "required": [k for k in properties if k not in optional]}


def test_schema(properties: dict[str, Any], results: tuple[str, ...] = ("valid", "invalid", "acceptable"),
                optional: tuple[str, ...] = ()) -> dict[str, Any]:
    """A test object: tcId, comment, flags, the kind's own properties, result."""
    props = {"tcId": {"type": "integer", "minimum": 1}, "comment": STR,
             "flags": {"type": "array", "items": {"type": "string", "pattern": "^[A-Za-z0-9]+$"},
                       "uniqueItems": True},
             **properties, "result": enum(*results)}
    return obj(props, optional)


def group_schema(group_type: str, params: dict[str, Any], test: dict[str, Any]) -> dict[str, Any]:
    return obj({"type": {"const": group_type}, **params, "tests": array(test, 1)})


def _by_type(groups: list[dict[str, Any]]) -> dict[str, Any]:
    # if/then on the group's "type" rather than oneOf, so a validator names the exact bad property.
    types = [g["properties"]["type"]["const"] for g in groups]
    return {"type": "object", "required": ["type"], "allOf": [
        {"if": {"properties": {"type": {"const": t}}}, "then": g} for t, g in zip(types, groups)] + [
        {"if": {"properties": {"type": {"not": {"enum": types}}}}, "then": False}]}


def file_schema(title: str, algorithm: str, groups: list[dict[str, Any]],
                profile: dict[str, Any] | None = None) -> dict[str, Any]:
    """The whole file: the envelope plus ``testGroups`` whose items are one of ``groups``; with
    ``profile`` (the schema of the profile block), a profile-dependent file that must carry it."""
    note = obj({"bugType": STR, "description": STR, "effect": STR}, optional=("effect",))
    erratum = obj({"tcIds": array({"type": "integer", "minimum": 1}, 1), "kind": enum("changed", "retired"),
                   "since": STR, "reason": STR})
    return {
        "$schema": DRAFT,
        "title": title,
        **obj({
            "algorithm": {"const": algorithm},
            "schema": STR,
            "numberOfTests": {"type": "integer", "minimum": 1},
            "header": array(STR, 1),
            **({"profile": profile} if profile is not None else {}),
            "notes": {"type": "object", "propertyNames": {"pattern": "^[A-Za-z0-9]+$"},
                      "additionalProperties": note},
            "errata": array(erratum),
            "testGroups": array(_by_type(groups), 1),
        }),
    }
