"""arch='gpu' runs unchanged where Taichi finds a GPU and falls back to the CPU with a warning
where it does not; nothing runs at import."""
import subprocess
import sys
import warnings

import numpy as np

import taisph
from taisph import runtime


def test_gpu_request_runs_or_falls_back_with_warning():
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        sim = taisph.Simulation(taisph.scenes.dam_break(dx=0.1), arch="gpu", precision="f32")
    sim.run(steps=5)
    assert np.all(np.isfinite(sim.snapshot()["x"]))
    if runtime.actual_arch() in ("x64", "arm64"):
        assert any("no usable GPU" in str(w.message) for w in caught)


def test_import_starts_no_taichi_runtime():
    code = ("import taisph, taichi as ti; from taichi.lang import impl; "
            "print(impl.get_runtime().prog is None)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert out.stdout.strip().endswith("True"), out.stdout + out.stderr


def test_pair_lanes_follow_the_loops_and_refuse_a_bad_override(monkeypatch):
    """SIMD lanes (8 in f32, 4 in f64) where the loops run serially, row by row (0) in
    parallel loops; TAISPH_LANES overrides, and a bad value is a clear error naming it."""
    import pytest
    import taichi as ti

    monkeypatch.delenv("TAISPH_LANES", raising=False)
    taisph.Simulation(taisph.scenes.dam_break(dx=0.1), precision="f32")  # a runtime
    want = {ti.f32: 8, ti.f64: 4} if runtime.serial_loops() else {ti.f32: 0, ti.f64: 0}
    for real, n in want.items():
        assert runtime.pair_lanes(real) == n
    monkeypatch.setenv("TAISPH_LANES", "2")
    assert runtime.pair_lanes(ti.f32) == 2
    for bad in ("eight", "-1", "65"):
        monkeypatch.setenv("TAISPH_LANES", bad)
        with pytest.raises(taisph.TaisphError, match=f"TAISPH_LANES='{bad}'.*0 .*64"):
            runtime.pair_lanes(ti.f32)
