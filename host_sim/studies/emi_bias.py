"""How far the receiver's constant EMI bias can move the dig point, and whether fitting it helps.

The localisation's model is the dipole's field magnitude (firmware/LOCATE.md, "Model"); the
receiver's EMI adds a quasi-constant vector ``b`` to the field (host_sim/plant/receiver.py),
which no weighting describes because it is the same on every sample.  To first order a bias
changes sample ``i``'s magnitude by ``hhat_i . b`` (``hhat_i`` the model field's direction
there), so the converged fit moves by ``S b`` with ``S = -(J^T J)^-1 J^T G`` (``J`` the
weighted Jacobian of the fit's last pass, ``G`` the weighted residuals' derivative in ``b``):
``|S|_2 * B`` bounds the dig point's shift for any bias of magnitude ``B``.  For each run of a
campaign spec this study flies the mission, takes the unit's final sample set and fit, and
prints that bound at the qualified bias (``arva.qualified_noise_max / sim.arva_noise_max``
times ``sim.arva_bias``), the shift the qualified noise ball's own magnitude bias
(``E|h + n| - |h|`` about ``R^2 / (5 |h|)``) gives, and what a nine-parameter fit with ``b``
among the unknowns (float64, scipy's Levenberg-Marquardt from the unit's fit) makes of the
same samples: its dig error and its 95 % radius beside the unit's.

``python3 -m arva_es.host_sim.studies.emi_bias [--runs 40] [--spec PATH] [--config NAME]``
"""

from __future__ import annotations

import argparse

import numpy as np

#: Radius factor of the 95 % circle of a 2-D Gaussian (sqrt of chi-square 2 dof at 0.95).
CHI2_95_2DOF_SQRT = 2.4477


def fit_rows(state) -> dict:
    """The unit's final fit (float64): samples, weights, parameters and the weighted Jacobian
    of the magnitude model at the fit, in the unit's parametrisation (LOCATE.md, "Model")."""
    n = int(state["n_fit"])
    p = state["fit_p"][:3 * n].reshape(-1, 3).astype(float)
    y, w = state["fit_y"][:n].astype(float), state["fit_w"][:n].astype(float)
    th = state["best"].astype(float)
    az, el, c = th[3], th[4], th[5]
    m = np.array([np.cos(el) * np.cos(az), np.cos(el) * np.sin(az), np.sin(el)])
    ma = np.array([-np.cos(el) * np.sin(az), np.cos(el) * np.cos(az), 0.0])
    me = np.array([-np.sin(el) * np.cos(az), -np.sin(el) * np.sin(az), np.cos(el)])
    d = p - th[:3]
    r2 = (d * d).sum(1)
    r = np.sqrt(r2)
    k = d @ m
    kr = k / r2
    g = 1.0 + 3.0 * k * kr
    s6 = g ** (-1.0 / 6.0)
    q = k / (r * g)
    wcs = w * c * s6
    jac = np.empty((n, 6))
    jac[:, :3] = -(wcs[:, None] * (d / r[:, None] - q[:, None] * (m[None, :] - kr[:, None] * d)))
    jac[:, 3] = -(wcs * q * (d @ ma))
    jac[:, 4] = -(wcs * q * (d @ me))
    jac[:, 5] = w * r * s6
    dh = d / r[:, None]
    hv = 3.0 * (dh @ m)[:, None] * dh - m[None, :]
    return {"n": n, "p": p, "y": y, "w": w, "theta": th, "jac": jac,
            "hhat": hv / np.linalg.norm(hv, axis=1)[:, None]}


def bias_sensitivity(rows: dict, ball_radius: float) -> tuple[np.ndarray, np.ndarray]:
    """``S`` (2 x 3: dig point shift per unit bias, plane axes) and the dig point shift the
    noise ball of ``ball_radius`` gives through its magnitude bias."""
    y, w, jac = rows["y"], rows["w"], rows["jac"]
    hmag = y ** -3.0
    dy_dh = -y / (3.0 * hmag)                  # y = |h|^(-1/3)
    pinv = np.linalg.solve(jac.T @ jac, jac.T)
    # res_i = w_i (model_i - y_i): a data change dy_i changes res_i by -w_i dy_i
    sens = pinv @ ((w * dy_dh)[:, None] * rows["hhat"])
    ball = pinv @ (w * dy_dh * ball_radius ** 2 / (5.0 * hmag))
    return sens[:2], ball[:2]


def fit_with_bias(rows: dict) -> tuple[np.ndarray, float, np.ndarray]:
    """Nine-parameter fit (the unit's six plus the bias, plane axes) from the unit's fit:
    dig point (anchor-relative), its 95 % radius and the fitted bias."""
    from scipy.optimize import least_squares
    p, y, w = rows["p"], rows["y"], rows["w"]
    unit = 1e-7                                 # bias parameters in units of 1e-7 (scaling)

    def residuals(th):
        t, az, el, c, b = th[:3], th[3], th[4], th[5], th[6:9] * unit
        m = np.array([np.cos(el) * np.cos(az), np.cos(el) * np.sin(az), np.sin(el)])
        d = p - t
        r = np.linalg.norm(d, axis=1)
        dh = d / r[:, None]
        field = (1.0 / (c ** 3 * r ** 3))[:, None] * (3.0 * (dh @ m)[:, None] * dh - m[None, :])
        return w * (np.linalg.norm(field + b[None, :], axis=1) ** (-1.0 / 3.0) - y)

    fit = least_squares(residuals, np.concatenate([rows["theta"], np.zeros(3)]), method="lm",
                        x_scale="jac")
    vf = max(1.0, 2.0 * fit.cost / (rows["n"] - 9))
    cov = np.linalg.inv(fit.jac.T @ fit.jac) * vf
    radius = CHI2_95_2DOF_SQRT * np.sqrt(np.linalg.eigvalsh(cov[:2, :2])[-1])
    return fit.x[:2], float(radius), fit.x[6:9] * unit


def study_run(design, spec, run: int) -> dict | None:
    """Fly ``run`` of ``spec`` with the localisation and measure its fit (None: no fit)."""
    from arva_es.host_sim.campaigns.run import fly
    from arva_es.host_sim.campaigns.spec import sample_run
    from arva_es.host_sim.loops.locate_run import LocateFeed
    scenario = sample_run(spec, design, run)
    result, d = fly(design, spec, scenario)
    feed = LocateFeed(d)
    for k in range(len(result.inputs)):
        feed.after_tick(k, result.inputs[k], int(result.outputs["status"][k]))
    state = feed.unit.state()
    if not feed.have or int(state["have_warm"]) == 0 or int(state["n_fit"]) < 12:
        return None
    cfg = d.config
    qualified = cfg.arva.qualified_noise_max / cfg.sim.arva_noise_max
    rows = fit_rows(state)
    sens, ball = bias_sensitivity(rows, cfg.arva.qualified_noise_max)
    anchor = state["anchor"].astype(float)
    proj = np.asarray(d.geometry.victim_projection_plane, dtype=float)
    dig9, radius9, bias9 = fit_with_bias(rows)
    return {"run": run, "depth_m": float(rows["theta"][2] + anchor[2]),
            "emi_scale": float(scenario.faults.emi_scale),
            "dig_error_m": float(np.linalg.norm(np.asarray(feed.estimate["dig_plane_m"], float) - proj)),
            "radius_m": float(feed.estimate["radius_m"]),
            "bias_shift_bound_m": float(np.linalg.svd(sens, compute_uv=False)[0]
                                        * qualified * np.linalg.norm(cfg.sim.arva_bias)),
            "ball_shift_m": float(np.linalg.norm(ball)),
            "fit9_dig_error_m": float(np.linalg.norm(dig9 + anchor[:2] - proj)),
            "fit9_radius_m": radius9, "fit9_bias": float(np.linalg.norm(bias9)),
            "true_bias": float(scenario.faults.emi_scale * np.linalg.norm(cfg.sim.arva_bias))}


def main(argv=None) -> int:
    from arva_es.design.config import load_config
    from arva_es.design.config import find_config
    from arva_es.design.design import compute_design
    from arva_es.host_sim.campaigns.spec import load_spec
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--runs", type=int, default=40)
    ap.add_argument("--spec", default=None, help="campaign spec (default: the packaged default)")
    ap.add_argument("--config", default="paper", help="configuration name or path (default: paper)")
    args = ap.parse_args(argv)
    design = compute_design(load_config(find_config(args.config)))
    spec = load_spec(args.spec)
    out = [r for r in (study_run(design, spec, i) for i in range(args.runs)) if r is not None]
    print("run depth_m emi  dig_err radius  bias_bound@qual ball@qual  fit9_err fit9_radius fit9|b|/true|b|")
    for r in out:
        print(f"{r['run']:3d} {r['depth_m']:6.1f} {r['emi_scale']:4.2f} {r['dig_error_m']:7.3f} "
              f"{min(r['radius_m'], 99):6.2f} {r['bias_shift_bound_m']:10.3f} {r['ball_shift_m']:10.3f} "
              f"{r['fit9_dig_error_m']:9.3f} {r['fit9_radius_m']:9.2f} {r['fit9_bias'] / r['true_bias']:9.1f}")
    bound = np.array([r["bias_shift_bound_m"] for r in out])
    e6 = np.array([r["dig_error_m"] for r in out])
    e9 = np.array([r["fit9_dig_error_m"] for r in out])
    print(f"{len(out)} runs with a fit: bias shift bound at the qualified bias median {np.median(bound):.3f} m, "
          f"max {bound.max():.3f} m; dig error median 6-parameter {np.median(e6):.3f} m, "
          f"9-parameter {np.median(e9):.3f} m (9 better in {int((e9 < e6).sum())} of {len(out)})")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
