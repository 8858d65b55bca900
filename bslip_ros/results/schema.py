"""The one codec of every result record: JSON, a flat row (CSV, array labels), and back.

A record is a frozen dataclass deriving from :class:`Record` whose fields are declared with
:func:`value` (a description, a unit and a *kind*). The kind alone decides every form:

==========  ===========================================  ====================================
kind        JSON                                         flat (CSV column / array label)
==========  ===========================================  ====================================
float       number; ``null`` for NaN and ±inf (the       ``name`` (repr, ``nan``/``inf``
            field's ``none`` value when read back)        spelled out in a CSV)
int, bool,  number, ``true``/``false``, string            ``name`` (bool 0/1 in a CSV)
str
xc          ``{"z", "zdot", "v", "l1", "zeta"}``          ``z zdot v l1 zeta``
complex     ``[[re, im], ...]``                           ``eig1_re eig1_im ... eigN_im``
vector      ``[x, y, ...]``                               ``name_<component>``
floats      ``[...]`` (``null`` for non-finite)           (JSON only)
list        ``[...]`` of strings or numbers (copied)      (JSON only)
mapping     an object (copied; ``null`` allowed)          (JSON only)
record      the nested record's object (``null``          ``name_<its flat name>``
            allowed: none)
==========  ===========================================  ====================================

Every JSON document (a record at top level) starts with ``"schema_version"``
(:data:`SCHEMA_VERSION`); a reader refuses another version. A flat row holds only the
numbers, flags and strings (no lists, no mappings); an array (``Float64MultiArray``) only the
numbers and flags (a flag as 1.0/0.0). docs/results.md is generated from these declarations
(:mod:`bslip_ros.results.docs`).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping, Sequence
from typing import Any, ClassVar, TypeVar

import numpy as np

#: Version of every JSON document of bslip_ros (docs/results.md, "changed in schema 1").
SCHEMA_VERSION = 1

#: x_c component names, in order (docs/model.md: [z, ż, |v|, l1, ζ]).
XC_FIELDS = ("z", "zdot", "v", "l1", "zeta")
#: x_c component units, in order.
XC_UNITS = ("m", "m/s", "m/s", "m", "rad")

KINDS = ("float", "int", "bool", "str", "xc", "complex", "vector", "floats", "list",
         "mapping", "record")
#: kinds without a flat form (JSON only)
JSON_ONLY = ("floats", "list", "mapping")

R = TypeVar("R", bound="Record")


class SchemaError(ValueError):
    """A document or row that is not a record of this schema (wrong version, bad value)."""


def value(doc: str, unit: str = "", kind: str = "float", default: Any = dataclasses.MISSING,
          none: float = math.nan, components: Sequence[str] = (), size: int = 0,
          record: type | None = None, prefix: str = "eig") -> Any:
    """A record field: ``doc`` (what it is, frame, sign), ``unit``, ``kind`` (module table).

    ``default``: the value when absent (floats default to NaN, strings to "", flags to
    False, counts to 0, sequences to empty); ``none``: the float a JSON ``null`` reads back
    as (NaN; ``math.inf`` for a radius, where null means straight); ``components`` of a
    vector (flat names ``name_<component>``); ``size`` of a complex list in flat form and
    its ``prefix`` (flat names ``<prefix><i>_re``, ``<prefix><i>_im``, i from 1);
    ``record``: the class of a nested record."""
    if kind not in KINDS:
        raise ValueError(f"kind {kind!r}: must be one of {', '.join(KINDS)}")
    meta = {"doc": doc, "unit": unit, "kind": kind, "none": none,
            "components": tuple(components), "size": size, "record": record,
            "prefix": prefix}
    if default is not dataclasses.MISSING:
        if isinstance(default, (list, dict, np.ndarray)):
            raise TypeError("a mutable default: give a tuple, a Mapping factory or None")
        return dataclasses.field(default=default, metadata=meta)
    factory = _DEFAULTS.get(kind)
    if kind == "record":
        return dataclasses.field(default_factory=record, metadata=meta)
    if kind == "xc":
        return dataclasses.field(default_factory=lambda: np.full(5, np.nan), metadata=meta)
    if kind == "vector":
        n = len(components)
        return dataclasses.field(default_factory=lambda: np.full(n, np.nan), metadata=meta)
    if factory is None:
        return dataclasses.field(metadata=meta)
    return dataclasses.field(default_factory=factory, metadata=meta)


_DEFAULTS = {"float": lambda: math.nan, "int": lambda: 0, "bool": lambda: False,
             "str": lambda: "", "complex": tuple, "floats": tuple, "list": tuple,
             "mapping": dict}


def _num(x: Any) -> float | None:
    """A JSON number: None for None, NaN and ±inf."""
    if x is None:
        return None
    x = float(x)
    return x if math.isfinite(x) else None


def _read_num(x: Any, none: float) -> float:
    return none if x is None else float(x)


class Record:
    """Base of every result record: the one serialiser (module docstring).

    Subclasses are frozen dataclasses with :func:`value` fields and a ``KIND`` (the
    record's name in docs/results.md)."""

    KIND: ClassVar[str] = ""
    #: one sentence for docs/results.md
    ABOUT: ClassVar[str] = ""

    # --- JSON -----------------------------------------------------------------------------
    def to_json(self, top: bool = True) -> dict[str, Any]:
        """The JSON object (strict: no NaN, no infinity); ``top`` adds ``schema_version``."""
        out: dict[str, Any] = {"schema_version": SCHEMA_VERSION} if top else {}
        for f in _declared(self):
            out[f.name] = _to_json(f.metadata, getattr(self, f.name))
        return out

    @classmethod
    def from_json(cls: type[R], doc: Mapping[str, Any]) -> R:
        """The record of a JSON object (absent keys take their defaults). Raises
        :class:`SchemaError` for another ``schema_version`` or an unreadable value."""
        if not isinstance(doc, Mapping):
            raise SchemaError(f"{cls.KIND}: expected a JSON object, got {type(doc).__name__}")
        version = doc.get("schema_version", SCHEMA_VERSION)
        if version != SCHEMA_VERSION:
            raise SchemaError(f"{cls.KIND}: schema_version {version!r} is not "
                              f"{SCHEMA_VERSION} (docs/results.md)")
        kwargs = {}
        for f in _declared(cls):
            if f.name in doc:
                try:
                    kwargs[f.name] = _from_json(f.metadata, doc[f.name])
                except (TypeError, ValueError, KeyError, IndexError) as exc:
                    raise SchemaError(f"{cls.KIND}: {f.name}: cannot read {doc[f.name]!r}: "
                                      f"{exc}") from None
        return cls(**kwargs)

    # --- flat row ---------------------------------------------------------------------------
    @classmethod
    def columns(cls) -> list[tuple[str, type]]:
        """The flat columns ``(name, type)`` (the :class:`~bslip_ros.sweep.store.ResultsFile`
        spec), in field order."""
        out: list[tuple[str, type]] = []
        for f in _declared(cls):
            out += _columns(f.name, f.metadata)
        return out

    def to_row(self, columns: Sequence[str] | None = None) -> dict[str, Any]:
        """The flat row (module docstring); ``columns``: only these, in this order."""
        if columns is not None:
            return _row_plan(type(self), tuple(columns))(self)
        row: dict[str, Any] = {}
        for f in _declared(self):
            row.update(_to_flat(f.name, f.metadata, getattr(self, f.name)))
        return row

    @classmethod
    def from_row(cls: type[R], row: Mapping[str, Any]) -> R:
        """The record of a flat row (absent columns take their defaults; an empty field or
        None reads as the field's ``none``)."""
        kwargs = {}
        for f in _declared(cls):
            if f.metadata["kind"] in JSON_ONLY:
                continue
            found, v = _from_flat(f.name, f.metadata, row)
            if found:
                kwargs[f.name] = v
        return cls(**kwargs)

    # --- array (std_msgs/Float64MultiArray: labels + data) ------------------------------------
    @classmethod
    def array_labels(cls) -> tuple[str, ...]:
        """The labels of :meth:`to_array`: the numeric flat columns, in order."""
        return tuple(name for name, kind in cls.columns() if kind is not str)

    def to_array(self) -> tuple[tuple[str, ...], list[float]]:
        """(labels, values): the numbers and flags of the flat row (a flag as 1.0/0.0)."""
        row = self.to_row()
        labels = self.array_labels()
        return labels, [float(row[name]) for name in labels]

    @classmethod
    def from_array(cls: type[R], labels: Sequence[str], data: Sequence[float]) -> R:
        """The record of (labels, values) as :meth:`to_array` writes them (labels it does
        not know are ignored)."""
        if len(labels) != len(data):
            raise SchemaError(f"{cls.KIND}: {len(labels)} labels for {len(data)} values")
        kinds = dict(cls.columns())
        row: dict[str, Any] = {}
        for name, v in zip(labels, data, strict=True):
            kind = kinds.get(name)
            if kind is bool:
                row[name] = bool(v)
            elif kind is int:
                row[name] = int(v)
            elif kind is float:
                row[name] = float(v)
        return cls.from_row(row)


# --- per kind ---------------------------------------------------------------------------------

_SCALARS: dict[str, type] = {"int": int, "bool": bool, "str": str}


def _to_json(meta: Mapping[str, Any], v: Any) -> Any:
    kind = meta["kind"]
    if kind == "float":
        return _num(v)
    if kind in _SCALARS:
        return _SCALARS[kind](v)
    if kind == "xc":
        return {name: _num(x) for name, x in zip(XC_FIELDS, v, strict=True)}
    if kind == "complex":
        return [[float(complex(e).real), float(complex(e).imag)] for e in v]
    if kind in ("vector", "floats"):
        return [_num(x) for x in v]
    if kind == "list":
        return list(v)
    if v is None:  # an absent mapping or record
        return None
    if kind == "mapping":
        return {str(k): (_num(x) if isinstance(x, float) else x) for k, x in v.items()}
    return v.to_json(top=False)  # record


def _from_json(meta: Mapping[str, Any], v: Any) -> Any:
    kind, none = meta["kind"], meta["none"]
    if kind == "float":
        return _read_num(v, none)
    if kind in _SCALARS:
        return _SCALARS[kind](v)
    if kind == "xc":
        return np.array([_read_num(v[name], math.nan) for name in XC_FIELDS])
    if kind == "complex":
        return tuple(complex(float(re), float(im)) for re, im in v)
    if kind == "vector":
        return np.array([_read_num(x, none) for x in v], dtype=float)
    if kind == "floats":
        return tuple(_read_num(x, none) for x in v)
    if kind == "list":
        return tuple(v)
    if v is None:
        return None
    if kind == "mapping":
        return dict(v)
    return meta["record"].from_json(v)


def _flat_names(name: str, meta: Mapping[str, Any]) -> list[str]:
    kind = meta["kind"]
    if kind == "xc":
        return list(XC_FIELDS)
    if kind == "complex":
        return [f"{meta['prefix']}{i}_{part}" for i in range(1, meta["size"] + 1)
                for part in ("re", "im")]
    if kind == "vector":
        return [f"{name}_{c}" for c in meta["components"]]
    return [name]


def _columns(name: str, meta: Mapping[str, Any]) -> list[tuple[str, type]]:
    kind = meta["kind"]
    if kind in JSON_ONLY:
        return []
    if kind == "record":
        return [(f"{name}_{sub}", t) for sub, t in meta["record"].columns()]
    scalar = {"int": int, "bool": bool, "str": str}.get(kind, float)
    return [(n, scalar) for n in _flat_names(name, meta)]


def _to_flat(name: str, meta: Mapping[str, Any], v: Any) -> dict[str, Any]:
    kind = meta["kind"]
    if kind in JSON_ONLY:
        return {}
    if kind == "record":
        v = meta["record"]() if v is None else v
        return {f"{name}_{sub}": x for sub, x in v.to_row().items()}
    if kind in ("xc", "vector"):
        return {n: float(x) for n, x in zip(_flat_names(name, meta), v, strict=True)}
    if kind == "complex":
        vals = [complex(e) for e in v][:meta["size"]]
        vals += [complex(math.nan, math.nan)] * (meta["size"] - len(vals))
        parts = [p for e in vals for p in (e.real, e.imag)]
        return dict(zip(_flat_names(name, meta), map(float, parts), strict=True))
    if kind == "float":
        return {name: float(v)}
    if kind == "int":
        return {name: int(v)}
    if kind == "bool":
        return {name: bool(v)}
    return {name: str(v)}


def _flat_float(x: Any, none: float) -> float:
    if x is None or (isinstance(x, str) and not x.strip()):
        return none
    return float(x)


def _from_flat(name: str, meta: Mapping[str, Any], row: Mapping[str, Any]) -> tuple[bool, Any]:
    kind, none = meta["kind"], meta["none"]
    if kind == "record":
        prefix = f"{name}_"
        sub = {k[len(prefix):]: v for k, v in row.items() if k.startswith(prefix)}
        return bool(sub), meta["record"].from_row(sub)
    names = _flat_names(name, meta)
    if not all(n in row for n in names):
        return False, None
    if kind in ("xc", "vector"):
        return True, np.array([_flat_float(row[n], math.nan if kind == "xc" else none)
                               for n in names])
    if kind == "complex":
        parts = [_flat_float(row[n], math.nan) for n in names]
        vals = [complex(re, im) for re, im in zip(parts[::2], parts[1::2], strict=True)]
        return True, tuple(e for e in vals if not (math.isnan(e.real) and math.isnan(e.imag)))
    v = row[name]
    if kind == "float":
        return True, _flat_float(v, none)
    if kind == "int":
        return True, int(v)
    if kind == "bool":
        return True, v if isinstance(v, bool) else str(v).strip() in ("1", "True", "true")
    return True, "" if v is None else str(v)


_DECLARED: dict[type, tuple[dataclasses.Field, ...]] = {}


_PLANS: dict[tuple[type, tuple[str, ...]], Any] = {}


def _row_plan(cls: type, columns: tuple[str, ...]) -> Any:
    """A function record -> {column: value} for these columns (cached): the flat value of a
    scalar field, or of one element of an x_c / vector field, read directly; any other
    column from the full row. The same values as ``to_row()`` (tested), at a map point's
    cost."""
    plan = _PLANS.get((cls, columns))
    if plan is not None:
        return plan
    steps = []
    for name in columns:
        step = None
        for f in _declared(cls):
            kind = f.metadata["kind"]
            if kind in ("float", "int", "bool", "str") and f.name == name:
                step = (name, f.name, None, float if kind == "float" else _SCALARS[kind])
            elif kind in ("xc", "vector") and name in _flat_names(f.name, f.metadata):
                step = (name, f.name, _flat_names(f.name, f.metadata).index(name), float)
            if step is not None:
                break
        if step is None:
            if name not in {c for c, _ in cls.columns()}:
                raise KeyError(f"{cls.KIND} has no column {name!r}")
            step = (name, None, None, None)
        steps.append(step)

    def plan(record: Any) -> dict[str, Any]:
        out: dict[str, Any] = {}
        full = None
        for name, attr, index, conv in steps:
            if attr is None:
                full = record.to_row() if full is None else full
                out[name] = full[name]
            elif index is None:
                out[name] = conv(getattr(record, attr))
            else:
                out[name] = conv(getattr(record, attr)[index])
        return out

    _PLANS[(cls, columns)] = plan
    return plan


def _declared(obj: Any) -> tuple[dataclasses.Field, ...]:
    """The fields declared with :func:`value` (others are in-memory only); cached per class
    (a map row per solved point must stay cheap next to its solve)."""
    cls = obj if isinstance(obj, type) else type(obj)
    out = _DECLARED.get(cls)
    if out is None:
        out = _DECLARED[cls] = tuple(f for f in dataclasses.fields(cls) if "kind" in f.metadata)
    return out


def fields_of(cls: type[Record]) -> list[dataclasses.Field]:
    """The declared fields of a record class (docs generator)."""
    return list(_declared(cls))


def document(payload: Any) -> Any:
    """A top-level JSON document: a record's :meth:`Record.to_json`, or a dict with
    ``schema_version`` first (other values unchanged). Every ``--json`` output passes here."""
    if isinstance(payload, Record):
        return payload.to_json()
    if isinstance(payload, Mapping):
        return {"schema_version": SCHEMA_VERSION,
                **{k: v for k, v in payload.items() if k != "schema_version"}}
    return payload
