"""PySPH 1.0b2's 2-D WCSPH dam break at a chosen spacing, timed per step.

Runs pysph.examples.dam_break_2d (WCSPH scheme, Wendland quintic kernel, PEC
integrator, adaptive time step, h = hdx * dx with hdx = 1.3) with one fix: the
shipped example builds its particle arrays with the module-level h = 1.3 * 0.03 and
m = 1000 * 0.03**2 of its default spacing whatever --dx says (only the scheme's h0 and
dt follow --dx), so at a finer spacing the particles carry far too much mass and too
large a kernel and the run blows up. Here create_particles sets h = hdx * dx and
m = rho0 * dx**2 on both the fluid and the boundary arrays for the spacing actually
used.

Throughput is measured as sphlab measures its own: (fluid + boundary particles) x
steps / wall seconds between the end of the first step and the end of the last (so
code generation, compilation and setup are excluded), written as JSON to --json.

Usage: python scripts/pysph_dam_break.py --tf 0.05 --out DIR --json FILE [--dx DX]
(run with OMP_NUM_THREADS set; --openmp is always passed to PySPH).
"""
import argparse
import json
import sys
import time

from pysph.examples import dam_break_2d as db


class TimedDamBreak(db.DamBreak2D):
    """The shipped example with h and m set for the chosen spacing, timed per step."""

    def create_particles(self):
        arrays = super().create_particles()
        for pa in arrays:
            pa.h[:] = self.hdx * self.dx
            pa.m[:] = db.ro * self.dx**2
        self.counts = {pa.name: pa.get_number_of_particles() for pa in arrays}
        return arrays

    def post_step(self, solver):
        now = time.perf_counter()
        if not hasattr(self, "first_step_end"):
            self.first_step_end = now
            self.steps_timed = 0
        else:
            self.steps_timed += 1
        self.last_step_end = now


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    # 1/0.0116 + 1 by 2/0.0116 + 1 lattice sites: about 15 000 fluid particles.
    parser.add_argument("--dx", type=float, default=0.0116)
    parser.add_argument("--tf", type=float, default=0.05)
    parser.add_argument("--out", required=True)
    parser.add_argument("--json", required=True)
    args = parser.parse_args()
    app = TimedDamBreak(fname="dam_break_2d")
    app.run(
        [
            "--openmp",
            "--dx", str(args.dx),
            "--tf", str(args.tf),
            "-d", args.out,
            "--disable-output",
            "--pfreq", "1000000",
        ]
    )
    seconds = app.last_step_end - app.first_step_end
    n = sum(app.counts.values())
    result = {
        "code": "PySPH 1.0b2 dam_break_2d (WCSPH)",
        "dx": args.dx,
        "h": app.hdx * args.dx,
        "fluid_particles": app.counts.get("fluid", 0),
        "boundary_particles": app.counts.get("boundary", 0),
        "steps": app.steps_timed,
        "seconds": seconds,
        "end_time": args.tf,
        "particle_steps_per_s": n * app.steps_timed / seconds if seconds > 0 else 0.0,
    }
    with open(args.json, "w") as f:
        json.dump(result, f, indent=2)
    print(json.dumps(result))


if __name__ == "__main__":
    sys.exit(main())
