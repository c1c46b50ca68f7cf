"""Where the ES settles for a given orbit: the minimiser of the orbit-averaged map, next to p*.

The bounded-update ES flies ``sqrt(alpha omega) [cos(omega t + kappa y), sin(omega t + kappa y)]``:
an orbit of radius ``r = sqrt(alpha / omega)`` whose centre drifts.  The orbit closes (the
centre stops) when the first harmonic of y around it vanishes, i.e. (divergence theorem) where
the gradient of y averaged over the orbit's disc is zero: the centre settles at the minimiser
``c*(r)`` of the *orbit-averaged* map, not at p*, and ``|c*(r) - p*|`` does not depend on kappa,
the sampling, the low-pass or the EMI.  The map ``y = |h|^(-1/3)`` of a tilted dipole is not
symmetric about p*, so ``c*`` moves off p* as the orbit grows.

``python3 -m arva_es.host_sim.studies.orbit_bias [--runs 300] [--radius 5.55 2.5 2.0]`` prints the
distribution of ``|c*(r) - p*|`` over the scenarios of a campaign spec (geometry only, nothing
is flown), which is how the ``converges_off_p_star`` runs of the paper tuning were explained
(docs/design-notes/tuning.md).
"""

from __future__ import annotations

import argparse

import numpy as np
from scipy.optimize import minimize

#: Points on the orbit for the average (the map is smooth on the scale of a 1 m orbit step).
ORBIT_POINTS = 48


def orbit_averaged(geometry, centre, radius_m: float) -> float:
    """Mean of the noise-free conditioned map y over the circle of ``radius_m`` around ``centre``."""
    th = np.linspace(0.0, 2.0 * np.pi, ORBIT_POINTS, endpoint=False)
    pts = np.stack([centre[0] + radius_m * np.cos(th), centre[1] + radius_m * np.sin(th)], axis=-1)
    return float(np.mean(geometry.conditioned_on_plane(pts)))


def settled_centre(geometry, radius_m: float) -> np.ndarray:
    """``c*(r)``: the minimiser of the orbit-averaged map (Nelder-Mead from p*)."""
    res = minimize(lambda c: orbit_averaged(geometry, c, radius_m), np.asarray(geometry.p_star_plane),
                   method="Nelder-Mead", options={"xatol": 1e-5, "fatol": 1e-12})
    return np.asarray(res.x, dtype=float)


def orbit_bias_m(geometry, radius_m: float) -> float:
    """``|c*(r) - p*|`` in metres."""
    return float(np.linalg.norm(settled_centre(geometry, radius_m) - geometry.p_star_plane))


def main(argv=None) -> int:
    from arva_es.design.config import PAPER_CONFIG_PATH

    from arva_es.host_sim.campaigns.run import design_of, run_design
    from arva_es.host_sim.campaigns.spec import DEFAULT_SPEC_PATH, parse_spec, sample_run
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--config", default=None, help="configuration file (default: configs/paper.toml)")
    p.add_argument("--spec", default=None)
    p.add_argument("--runs", type=int, default=300)
    p.add_argument("--radius", type=float, nargs="+", default=None,
                   help="orbit radii in metres (default: the configuration's sqrt(alpha_max/omega))")
    a = p.parse_args(argv)
    with open(a.config or PAPER_CONFIG_PATH, encoding="utf-8") as f:
        design = design_of(f.read())
    with open(a.spec or DEFAULT_SPEC_PATH, encoding="utf-8") as f:
        spec = parse_spec(f.read())
    radii = a.radius or [design.es.radius_m]
    geos = [run_design(design, sample_run(spec, design, i)).geometry for i in range(a.runs)]
    for r in radii:
        b = np.array([orbit_bias_m(g, r) for g in geos])
        print(f"orbit radius {r:.2f} m: |c* - p*| median {np.median(b):.2f} m, p90 {np.percentile(b, 90):.2f} m, "
              f"p99 {np.percentile(b, 99):.2f} m, max {b.max():.2f} m; above 1 m in {100 * np.mean(b > 1.0):.1f} % "
              f"of {a.runs} scenarios")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
