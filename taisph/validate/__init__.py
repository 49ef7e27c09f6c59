"""Validation: exact solutions, reference data, error metrics and the speed-versus-error sweep
behind ``taisph validate``. Nothing here runs at import."""
from . import exact, metrics, reference
from .cases import CASES, DEFAULT, Case, SceneMissing, Variant, get_case, select
from .runner import run_one, sweep, write_csv

__all__ = ["exact", "metrics", "reference", "CASES", "DEFAULT", "Case", "SceneMissing", "Variant",
           "get_case", "select", "run_one", "sweep", "write_csv"]
