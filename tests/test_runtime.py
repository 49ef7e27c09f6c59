"""arch='gpu' runs unchanged where Taichi finds a GPU and falls back to the CPU with a warning
where it does not; nothing runs at import."""
import subprocess
import sys
import warnings

import numpy as np

import taisph
from taisph import runtime


def gpu_device_here() -> bool:
    """Whether this machine has a GPU device, found without Taichi: the CUDA driver library,
    or a Vulkan device that ``vulkaninfo`` (Debian: vulkan-tools) lists."""
    import ctypes
    import shutil

    try:
        ctypes.CDLL("libcuda.so.1")
        return True
    except OSError:
        pass
    if shutil.which("vulkaninfo") is None:
        return False
    out = subprocess.run(["vulkaninfo", "--summary"], capture_output=True, text=True, timeout=60)
    return "deviceName" in out.stdout


def test_gpu_request_runs_on_the_gpu_or_falls_back_with_warning():
    """Where a GPU device exists, arch='gpu' must run on it (Taichi's silent CPU fallback is a
    failure here); where none does, on the CPU with a warning that says so."""
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        sim = taisph.Simulation(taisph.scenes.dam_break(dx=0.1), arch="gpu", precision="f32")
    sim.run(steps=5)
    assert np.all(np.isfinite(sim.snapshot()["x"]))
    fell_back = any("CPU" in str(w.message) for w in caught)
    if gpu_device_here():
        assert runtime.on_gpu() and not fell_back, (runtime.actual_arch(), [str(w.message) for w in caught])
    else:
        assert runtime.actual_arch() in ("x64", "arm64") and fell_back


def test_opengl_is_refused_in_one_line(monkeypatch):
    """OpenGL (llvmpipe: ti.init segfaults without EGL_PLATFORM=surfaceless, f64 atomics
    abort, every run ended in an assertion) is refused with a TaisphError before any ti.init."""
    import pytest

    monkeypatch.setenv("TAISPH_GPU_BACKEND", "opengl")
    monkeypatch.setitem(runtime._gpu_probe, "opengl", ("opengl", True))  # as if found
    runtime.ensure("cpu", "f32")  # (a runtime already on arch='gpu' would just be reused)
    generation = runtime.generation()
    with pytest.raises(taisph.TaisphError, match="opengl backend here, which taisph refuses") as info:
        taisph.Simulation(taisph.scenes.dam_break(dx=0.1), arch="gpu", precision="f32")
    assert len(str(info.value).splitlines()) == 1
    assert runtime.generation() == generation  # nothing was reset
    monkeypatch.setenv("TAISPH_GPU_BACKEND", "glide")
    with pytest.raises(taisph.TaisphError, match="TAISPH_GPU_BACKEND='glide'"):
        taisph.Simulation(taisph.scenes.dam_break(dx=0.1), arch="gpu", precision="f32")


def test_f64_refused_before_compiling_where_the_gpu_has_none(monkeypatch):
    """A GPU whose f64 probe kernel failed (Metal; Vulkan devices without shaderFloat64): f64 is
    a clear TaisphError before anything is compiled, and the running simulation stays alive."""
    import pytest

    sim = taisph.Simulation(taisph.scenes.dam_break(dx=0.1), precision="f32")
    monkeypatch.delenv("TAISPH_GPU_BACKEND", raising=False)
    monkeypatch.setitem(runtime._gpu_probe, None, ("vulkan", False))
    with pytest.raises(taisph.TaisphError, match="precision='f64' is not allowed on this GPU"):
        taisph.Simulation(taisph.scenes.dam_break(dx=0.1), arch="gpu", precision="f64")
    sim.run(steps=2)  # not reset
    assert sim.step_count == 2


def test_import_starts_no_taichi_runtime():
    code = ("import taisph, taichi as ti; from taichi.lang import impl; "
            "print(impl.get_runtime().prog is None)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert out.stdout.strip().endswith("True"), out.stdout + out.stderr


def test_pair_lanes_follow_the_loops_and_refuse_a_bad_override(monkeypatch):
    """SIMD lanes (8 in f32, 4 in f64) on the CPU, in serial and in parallel loops alike (the
    pair records in blocks of lanes); TAISPH_LANES overrides, and a bad value is a clear error
    naming it."""
    import pytest
    import taichi as ti

    monkeypatch.delenv("TAISPH_LANES", raising=False)
    sim = taisph.Simulation(taisph.scenes.dam_break(dx=0.1), precision="f32")  # a runtime
    assert sim.solver.lanes == 8  # (their records in blocks of 8 where the loops are parallel)
    assert sim.solver.pairs.block == (0 if runtime.serial_loops() else 8)
    for real, n in {ti.f32: 8, ti.f64: 4}.items():
        assert runtime.pair_lanes(real) == n
    monkeypatch.setenv("TAISPH_LANES", "2")
    assert runtime.pair_lanes(ti.f32) == 2
    for bad in ("eight", "-1", "65"):
        monkeypatch.setenv("TAISPH_LANES", bad)
        with pytest.raises(taisph.TaisphError, match=f"TAISPH_LANES='{bad}'.*0 .*64"):
            runtime.pair_lanes(ti.f32)


def test_taisph_run_refuses_opengl_in_one_line(monkeypatch, capsys, tmp_path):
    """`taisph run --arch gpu` where only OpenGL exists: exit 2 and one line, nothing written."""
    from conftest import refused_in_one_line

    monkeypatch.setenv("TAISPH_GPU_BACKEND", "opengl")
    monkeypatch.setitem(runtime._gpu_probe, "opengl", ("opengl", True))  # as if found
    runtime.ensure("cpu", "f32")
    out = tmp_path / "run"
    err = refused_in_one_line(["run", "dam_break", "--set", "dx=0.1", "--t-end", "0.01",
                               "--arch", "gpu", "--precision", "f32", "--out", str(out)], capsys)
    assert "opengl" in err and "refuses" in err
