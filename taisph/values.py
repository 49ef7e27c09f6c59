"""One typed parser for every value that enters taisph: ``--set`` on the command line, TOML
files, the Python keywords of :class:`~taisph.Scene` and of the named scenes, checkpoint
metadata and the environment.

The same rules hold at every front door:

* a boolean is ``True``/``False`` (a Python or numpy bool; on the command line and in the
  environment the words ``true``/``false``); ``"false"``, ``"maybe"``, ``0`` or ``1`` are refused;
* a number is an int or float (never a bool, never a string) and finite where a range is given;
* a word is a string, one of its choices where there are choices;
* every refusal is a :class:`~taisph.TaisphError` naming the field, the value and what is
  allowed (:func:`taisph.errors.bad`).
"""
from __future__ import annotations

import ast
import math
from numbers import Integral, Real

import numpy as np

from .errors import TaisphError, bad


# ---------------------------------------------------------------------- text (command line)
def parse_text(text: str):
    """The value of a ``--set key=value`` text: ``true``/``false`` a bool, ``none``/``null`` None,
    a Python literal (number, tuple, list, quoted string) as such, ``nan``/``inf`` as floats,
    anything else the string itself (which the field's rule then judges)."""
    low = text.strip().lower()
    if low == "true":
        return True
    if low == "false":
        return False
    if low in ("none", "null"):
        return None
    try:
        return ast.literal_eval(text.strip())
    except (ValueError, SyntaxError, TypeError, MemoryError, RecursionError):
        pass
    try:
        return float(low)  # nan, inf, -inf, 1e-3 with spaces
    except ValueError:
        return text


def env_int(name: str, text: str | None, lo: int, hi: int | None = None) -> int | None:
    """An integer from the environment variable ``name`` (None when unset or empty)."""
    if text is None or text.strip() == "":
        return None
    allowed = f"an integer >= {lo}" if hi is None else f"an integer from {lo} to {hi}"
    try:
        v = int(text.strip())
    except ValueError:
        raise bad(name, text, allowed) from None
    if v < lo or (hi is not None and v > hi):
        raise bad(name, text, allowed)
    return v


# ---------------------------------------------------------------------- typed checks
def is_bool(value) -> bool:
    return isinstance(value, (bool, np.bool_))


def is_number(value) -> bool:
    return isinstance(value, (Real, np.floating, np.integer)) and not is_bool(value)


def boolean(field: str, value) -> bool:
    """A strict boolean (see the module docstring)."""
    if is_bool(value):
        return bool(value)
    raise bad(field, value, "true or false")


def number(field: str, value, *, lo=None, hi=None, lo_open=False, hi_open=False,
           integer=False, finite=True, optional=False):
    """A number in the range [lo, hi] (``lo_open``/``hi_open``: the end excluded); ``integer``:
    an integral value (returned as int); ``optional``: None passes."""
    if value is None and optional:
        return None
    kind = "an integer" if integer else "a number"
    parts = []
    if lo is not None:
        parts.append(f"{'>' if lo_open else '>='} {lo}")
    if hi is not None:
        parts.append(f"{'<' if hi_open else '<='} {hi}")
    allowed = kind + (" " + " and ".join(parts) if parts else "")
    if finite and not integer:
        allowed = allowed.replace("a number", "a finite number", 1)
    if optional:
        allowed += ", or none"
    if not is_number(value):
        raise bad(field, value, allowed)
    if integer:
        if isinstance(value, (Integral, np.integer)):
            v = int(value)
        elif math.isfinite(float(value)) and float(value) == int(value):
            v = int(value)
        else:
            raise bad(field, value, allowed)
    else:
        v = float(value)
        if (finite or lo is not None or hi is not None) and not math.isfinite(v):
            raise bad(field, value, allowed)
    if lo is not None and (v < lo or (lo_open and v == lo)):
        raise bad(field, value, allowed)
    if hi is not None and (v > hi or (hi_open and v == hi)):
        raise bad(field, value, allowed)
    return v if integer else value if isinstance(value, (int, float)) else v


def word(field: str, value, choices=None) -> str:
    """A string; one of ``choices`` when given."""
    if not isinstance(value, str) or (choices is not None and value not in choices):
        allowed = "a string" if choices is None else f"one of {list(choices)}"
        raise bad(field, value, allowed)
    return value


def vector(field: str, value, n: int, *, optional=False):
    """A sequence of ``n`` finite numbers (returned as a tuple), or None when ``optional``."""
    if value is None and optional:
        return None
    allowed = f"a sequence of {n} finite numbers" + (", or none" if optional else "")
    if isinstance(value, (str, bytes)) or not hasattr(value, "__len__"):
        raise bad(field, value, allowed)
    items = list(np.asarray(value, dtype=object).reshape(-1)) if not isinstance(value, (list, tuple)) \
        else list(value)
    if len(items) != n or not all(is_number(v) and math.isfinite(float(v)) for v in items):
        raise bad(field, value, allowed)
    return tuple(float(v) for v in items)


def booleans(field: str, value, n: int, *, optional=True):
    """One bool, or a sequence of one or ``n`` bools (one per axis)."""
    if value is None and optional:
        return None
    allowed = f"true or false, or {n} of them (one per axis)"
    if is_bool(value):
        return bool(value)
    if isinstance(value, (str, bytes)) or not hasattr(value, "__len__"):
        raise bad(field, value, allowed)
    items = list(value)
    if len(items) not in (1, n) or not all(is_bool(v) for v in items):
        raise bad(field, value, allowed)
    return tuple(bool(v) for v in items)


# ---------------------------------------------------------------------- the Scene's fields
EOS_NAMES = ("tait", "linear", "ideal_gas")
DENSITY_NAMES = ("summation", "continuity")
KERNEL_NAMES = ("cubic", "wendland")
AV_FORMS = ("monaghan1992", "signal")
H_PAIRING_NAMES = ("mean", "max", "kernel_average", "geometric", "harmonic")
PRESSURE_FORM_NAMES = ("symmetric", "difference", "grad_h")
# the artificial viscosity against wall particles (eqs. (69), (70)): all of v_ij, its part
# along the wall normal, or none (fluid pairs only)
AV_WALLS_NAMES = ("full", "normal", "none")
# the Scene fields that take one of a list of words
CHOICES = {"eos": EOS_NAMES, "density": DENSITY_NAMES, "kernel": KERNEL_NAMES, "av_form": AV_FORMS,
           "h_pairing": H_PAIRING_NAMES, "pressure_form": PRESSURE_FORM_NAMES,
           "av_walls": AV_WALLS_NAMES}


def scene_field(name: str, value, dim: int):
    """Check one :class:`~taisph.Scene` field (the same rule for Python, TOML, --set and a
    checkpoint's scene record); returns the value, normalised where that changes nothing (a
    TOML/JSON list of bools becomes a tuple)."""
    positive = dict(lo=0, lo_open=True)
    if name == "dim":
        v = number("dim", value, integer=True, lo=1, hi=3)
        return v
    if name in ("name", "description"):
        return word(name, value)
    if name == "domain":
        if value is None:
            return None
        try:
            lo, hi = value
        except (TypeError, ValueError):
            raise bad("domain", value, "a pair (lo, hi) of dim-vectors") from None
        vector("domain lo", lo, dim)
        vector("domain hi", hi, dim)
        return value
    if name == "periodic":
        return booleans("periodic", value, dim)
    if name == "gravity":
        if value is None:
            return None
        vector("gravity", value, dim)
        return value
    if name in ("rho0", "c0", "gamma", "alpha", "cfl", "t_end"):
        return number(name, value, **positive)
    if name == "dt":
        return number(name, value, optional=True, **positive)
    if name == "background_pressure":
        return number(name, value)
    if name in ("delta", "shifting", "av_alpha", "av_beta", "nu", "conduction"):
        return number(name, value, lo=0)
    if name == "shepard_every":
        return number(name, value, integer=True, lo=0)
    if name == "kernel_sum_correction":  # sweeps of eq. (81)
        return number(name, value, integer=True, lo=0, hi=16)
    if name in ("energy", "radvary", "gradient_correction"):
        return boolean(name, value)
    if name in CHOICES:
        return word(name, value, CHOICES[name])
    return value


# ---------------------------------------------------------------------- the named scenes' keywords
# ranges of the named scenes' own keywords (by name; a keyword not listed is only typed)
POSITIVE_KEYWORDS = {"dx", "a", "width", "depth", "length", "radius", "tank_length",
                     "tank_height", "rho0", "c0", "alpha", "re", "t_end", "half_length",
                     "rho_left", "p_left", "rho_right", "p_right", "gamma", "length_ratio",
                     "u0", "height", "speed", "column_height"}
NONNEGATIVE_KEYWORDS = {"g", "av_alpha", "av_beta", "delta", "shifting", "nu", "omega",
                        "conduction", "grade"}
COUNT_KEYWORDS = {"layers": 1, "n": 2, "ny": 2}


def _annotation_kind(default, annotation) -> tuple[str | None, bool]:
    """(kind, optional) of a keyword from its default and annotation text."""
    text = annotation if isinstance(annotation, str) else getattr(annotation, "__name__", "")
    parts = {t.strip() for t in str(text).split("|") if t.strip()}
    optional = default is None or "None" in parts
    if is_bool(default) or parts - {"None"} == {"bool"}:
        return "bool", optional
    if "str" in parts or isinstance(default, str):
        return "str", optional
    if parts & {"int"} and not parts & {"float"}:
        return "int", optional
    if parts & {"float", "int"} or is_number(default):
        return "number", optional
    return None, optional


def keyword(field: str, value, default=None, annotation=None):
    """Check a keyword of a named scene (``dam_break(dx=...)``) by its annotation and default,
    with the range its name implies (:data:`POSITIVE_KEYWORDS`, ...)."""
    kind, optional = _annotation_kind(default, annotation)
    if value is None and optional:
        return None
    if kind == "bool":
        return boolean(field, value)
    if kind == "str":
        return word(field, value)
    if kind in ("number", "int"):
        if field == "dim":
            return number(field, value, integer=True, lo=1, hi=3)
        if field in COUNT_KEYWORDS:
            return number(field, value, integer=True, lo=COUNT_KEYWORDS[field], optional=optional)
        if field in POSITIVE_KEYWORDS:
            return number(field, value, lo=0, lo_open=True, optional=optional)
        if field in NONNEGATIVE_KEYWORDS:
            return number(field, value, lo=0, optional=optional)
        return number(field, value, integer=kind == "int", optional=optional)
    return value


# ---------------------------------------------------------------------- checkpoint metadata
def checkpoint_meta(meta: dict, name: str) -> dict:
    """The run state a checkpoint's metadata must hold, typed: ``t``, ``step``, ``dt``,
    ``max_support``, ``fields``, ``scene``; a TaisphError naming the file and the
    entry otherwise."""
    def fail(key, value, allowed):
        return TaisphError(f"checkpoint {name!r}: damaged metadata: {bad(key, value, allowed)}")

    rules = {
        "t": lambda v: number("t", v, lo=0),
        "step": lambda v: number("step", v, integer=True, lo=0),
        "dt": lambda v: number("dt", v, lo=0, lo_open=True, optional=True),
        "max_support": lambda v: number("max_support", v, lo=0, lo_open=True),
    }
    for key, rule in rules.items():
        if key not in meta:
            raise TaisphError(f"checkpoint {name!r}: damaged metadata: the entry {key!r} is missing")
        try:
            rule(meta[key])
        except TaisphError as exc:
            raise TaisphError(f"checkpoint {name!r}: damaged metadata: {exc}") from None
    if not isinstance(meta.get("fields"), list) or not all(isinstance(f, str) for f in meta["fields"]):
        raise fail("fields", meta.get("fields"), "a list of field names")
    scene = meta.get("scene")
    if not isinstance(scene, dict) or not isinstance(scene.get("parameters"), dict) \
            or not isinstance(scene.get("parts"), list):
        raise fail("scene", type(scene).__name__, "the scene record (parameters, parts)")
    if not isinstance(meta.get("dt_limits", {}), dict):
        raise fail("dt_limits", meta.get("dt_limits"), "a table of limits")
    run = meta.get("run", {})
    if not isinstance(run, dict):
        raise fail("run", run, "a table of run settings")
    return meta
