"""The elliptical drop's signed axis errors (issue 15): a / a_ODE - 1 and b / b_ODE - 1 at t_end
of ``taisph validate elliptical_drop``'s own runs, for scene overrides given per run.

    TAISPH_THREADS=1 python benchmarks/drop_error_split.py 'RESOLUTION:{"key": value}' ...

e.g. 'fine:{}' 'fine:{"av_alpha": 0}' 'fine:{"av_alpha": 0, "c0": 2800}': the default, without the
artificial viscosity, and that with the sound speed doubled. Results:
docs/validation/elliptical_drop_issue15.md.
"""
import sys, json
from taisph.validate import CASES, run_one
c = CASES["elliptical_drop"]
for spec in sys.argv[1:]:
    res, _, ov = spec.partition(":")
    ov = json.loads(ov or "{}")
    r, p = run_one(c, res, precision="f64", scene_overrides=ov)
    if r["status"] != "ok":
        print(res, ov, r["status"], flush=True)
        continue
    a_s = p["a"][-1] / p["a_end"] - 1
    b_s = p["b"][-1] / p["b_end"] - 1
    print(res, ov, "a %+.5f b %+.5f area %.5f steps %d" % (a_s, b_s, r["area_err"], r["steps"]), flush=True)
