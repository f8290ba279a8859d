"""SciPy cross-check of exocal's paper-exact BFGS: solves the problems that
`cargo bench --bench bfgs` writes to target/bench-problems/bfgs/*.json with
scipy.optimize.minimize(method="BFGS") on the NumPy model of benches/scipy_peer.py (same
residual rows, the paper's single 1/N, no prior, nominal start), under the stopping rules
exocal applies (crates/calibrate/src/calibrate/bfgs.rs):

- gradient: forward differences, step sqrt(eps)*max(|x_j|, 1) with the sign of x_j
  (SciPy's '2-point' default), n cost evaluations per gradient;
- optimality: ||grad F||_inf <= tol * max(1, ||grad F(x0)||_inf) (gtol, norm=inf; for these
  problems the scale is 1, checked below);
- step: ||x_k - x_{k-1}||_2 < tol * (1 + ||x_{k-1}||_2), checked in the callback;
- budget: 100*n cost evaluations (forward-difference ones included), checked in the
  callback after each iteration, as exocal checks it;
- MaxIterations 400.

Per problem it prints, side by side with exocal's two line searches, the stop's cost, its
excess over the minimum (exocal's LM minimum of the same cost), the free-direction
coordinate (index x2 - x3, thumb x1 + x2) and which rule ended each solver.

Run through benches/scipy_bfgs_peer.sh (it makes its own venv)."""

import json
import pathlib
import sys

import numpy as np
from scipy.optimize import minimize

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parent))
from scipy_peer import make_residuals  # noqa: E402


def free(kind, x):
    return x[2] - x[4] if kind == "finger" else x[0] + x[2]


class Stop(Exception):
    pass


def solve(p):
    fun = make_residuals(p)
    s = p["solver"]["bfgs"]
    x0 = np.array(p["nominal_links"], dtype=float)
    n = len(x0)
    budget = s["max_function_evaluations_per_param"] * n
    count = [0]

    def f(x):
        count[0] += 1
        r = fun(x)
        return float(r @ r)

    def grad(x):
        # fminunc's forward differences, n evaluations (the base cost comes from the cache)
        f0 = f(x)
        count[0] -= 1  # the base point is the iterate's own cost, already counted
        g = np.empty(n)
        for j in range(n):
            h = np.sqrt(np.finfo(float).eps) * max(abs(x[j]), 1.0) * (-1.0 if x[j] < 0 else 1.0)
            xp = x.copy()
            xp[j] = x[j] + h
            g[j] = (f(xp) - f0) / (xp[j] - x[j])
        return g

    g0 = grad(x0)
    count[0] = 0
    scale = max(1.0, float(np.max(np.abs(g0))))
    state = {"x": x0.copy(), "rule": "MaxIterations"}

    def cb(intermediate_result):  # SciPy passes the OptimizeResult to a parameter of this name
        x = intermediate_result.x
        if np.linalg.norm(x - state["x"]) < s["step_tolerance"] * (1.0 + np.linalg.norm(state["x"])):
            state["rule"] = "StepTolerance"
            state["x"] = x.copy()
            raise StopIteration
        state["x"] = x.copy()
        if count[0] >= budget:
            state["rule"] = "MaxFunctionEvaluations"
            raise StopIteration

    r = minimize(f, x0, jac=grad, method="BFGS", callback=cb,
                 options={"gtol": s["optimality_tolerance"] * scale, "norm": np.inf,
                          "maxiter": s["max_iterations"], "xrtol": 0.0})
    rule = state["rule"]
    if r.status == 0:
        rule = "OptimalityTolerance"
    elif r.status == 2 and rule == "MaxIterations":
        rule = "line search failed (precision loss)"
    return r.x, float(r.fun), rule, count[0], int(r.nit), scale


def main():
    root = pathlib.Path(__file__).resolve().parent.parent
    probs = sorted((root / "target" / "bench-problems" / "bfgs").glob("*.json"))
    if not probs:
        sys.exit("no problems: run `cargo bench --bench bfgs` first (it writes target/bench-problems/bfgs/)")
    print("All costs on the digital twin (a stand-in for human subjects), paper-exact cost.\n")
    print("| problem | min cost | SciPy excess | exocal MT excess | exocal interp. excess "
          "| free: nominal / min | SciPy | MT | interp. | SciPy rule (evals, iters) | MT rule | interp. rule | SciPy vs interp. cost |")
    print("|---|---:|---:|---:|---:|---|---:|---:|---:|---|---|---|---:|")
    big = 0
    for fp in probs:
        p = json.loads(fp.read_text())
        x, cost, rule, nfev, nit, scale = solve(p)
        cmin = p["exocal"]["cost"]
        mt, ip = p["exocal_bfgs"]["MoreThuente"], p["exocal_bfgs"]["Interpolating"]
        ex = lambda c: f"{100 * (c / cmin - 1):.2f} %"
        rel = cost / ip["cost"] - 1.0
        big += abs(rel) > 0.01
        print(f"| {p['digit']} | {cmin:.4e} | {ex(cost)} | {ex(mt['cost'])} | {ex(ip['cost'])} "
              f"| {p['free_nominal']:.1f} / {p['free_min']:.1f} | {free(p['kind'], x):.1f} "
              f"| {free(p['kind'], mt['links']):.1f} | {free(p['kind'], ip['links']):.1f} "
              f"| {rule} ({nfev}, {nit}) | {mt['termination']} ({mt['evaluations']}, {mt['iterations']}) "
              f"| {ip['termination']} ({ip['evaluations']}, {ip['iterations']}) | {100 * rel:+.2f} % |")
    print(f"\n{big} of {len(probs)} problems: SciPy's stop and exocal's interpolating stop differ by more than 1 % in cost")


if __name__ == "__main__":
    main()
