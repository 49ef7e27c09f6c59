"""Run as a script in a child process by :func:`taisph.runtime._probe_gpu` (never imported):
starts Taichi on ``argv[1]`` ('gpu' = Taichi's own choice), prints the backend it got, then runs
a tiny f64 kernel and prints whether its result is right (Taichi does not expose device caps)."""
import sys

import taichi as ti

def main() -> None:
    ti.init(arch=getattr(ti, sys.argv[1]), log_level=ti.ERROR)
    print("ARCH=" + str(ti.lang.impl.current_cfg().arch).split(".")[-1], flush=True)
    f = ti.field(ti.f64, shape=2)

    @ti.kernel
    def third():
        for i in range(2):
            f[i] = ti.f64(1.0) / ti.f64(3.0) + i

    third()
    print("F64=" + str(abs(f[1] - 4.0 / 3.0) < 1e-15), flush=True)


if __name__ == "__main__":  # (nothing runs at import)
    main()
