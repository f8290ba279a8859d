"""SciPy peer of exocal's calibration: solves the problems that
`cargo bench --bench calibrate` writes to target/bench-problems/*.json with
scipy.optimize.least_squares(method="lm") on a vectorised NumPy model of docs/model.md §2-§3
(same residual rows and scales, same prior rows, same start, same tolerances), and prints
the median wall time of one calibration beside exocal's solution.

Run through benches/scipy_peer.sh (it makes its own venv)."""

import json
import pathlib
import statistics
import sys
import time

import numpy as np
from scipy.optimize import least_squares

PI = np.pi


def wrap(a):
    return np.pi - np.mod(np.pi - a, 2.0 * np.pi)  # (-pi, pi]


def meet(c0x, c0y, r0, c1x, c1y, r1):
    dx, dy = c1x - c0x, c1y - c0y
    d2 = dx * dx + dy * dy
    d = np.sqrt(d2)
    ux, uy = dx / d, dy / d
    s = np.clip((r0 * r0 - r1 * r1 + d2) / (2.0 * d), -r0, r0)
    h = np.sqrt(np.maximum(r0 * r0 - s * s, 0.0))
    return c0x + ux * s - uy * h, c0y + uy * s + ux * h


def forward(p, x, s):
    """Joint angles and predicted redundant sensors of every sample (rows of s)."""
    alpha, beta, gamma = s[:, 0], s[:, 1], s[:, 2]
    b1, psi0 = p["b1"], p["psi0"]
    d2, a2 = p["loop2"]
    x1, y1, l1, c1, vx, vy = x[:6]
    px, py = x1 + b1 * np.cos(alpha), y1 + b1 * np.sin(alpha)
    w2 = px * px + py * py
    dd1 = np.sqrt(np.maximum(w2 - c1 * c1, 0.0))
    phi1 = np.arctan2(py, px) - np.arctan2(c1, dd1)
    j2x, j2y = l1 * np.cos(phi1), l1 * np.sin(phi1)
    esa = np.sqrt(d2 * d2 + a2 * a2 - 2.0 * d2 * a2 * np.cos(beta))
    ax, ay = meet(px, py, esa, j2x, j2y, np.hypot(vx, vy))
    phi2 = np.arctan2(ay - j2y, ax - j2x) - np.arctan2(vy, vx)
    rx, ry = meet(px, py, d2, ax, ay, a2)
    th = [wrap(psi0 - phi1), wrap(phi1 - phi2), None]
    de1 = wrap(np.arctan2(ry - py, rx - px) - alpha)
    if p["kind"] == "finger":
        de2 = wrap(np.arctan2(ry - ay, rx - ax) - (phi2 + PI / 2))
    else:
        d3, a3 = p["loop3"]
        x4, y4 = x[6:8]
        j3x, j3y = j2x + p["l2"] * np.cos(phi2), j2y + p["l2"] * np.sin(phi2)
        esa3 = np.sqrt(d3 * d3 + a3 * a3 - 2.0 * d3 * a3 * np.cos(gamma))
        bx, by = meet(ax, ay, esa3, j3x, j3y, np.hypot(x4, y4))
        phi3 = np.arctan2(by - j3y, bx - j3x) - np.arctan2(y4, x4)
        r3x, r3y = meet(ax, ay, d3, bx, by, a3)
        th[2] = wrap(phi2 - phi3)
        de2 = wrap(np.arctan2(r3y - ay, r3x - ax) - np.arctan2(ry - ay, rx - ax))
    return th, (de1, de2)


def terms(p):
    if p["kind"] == "finger":
        return [("flat", "t", 0, 0.0), ("flat", "t", 1, 0.0), ("flat", "d", 0, 0), ("flat", "d", 1, 0),
                ("mcp", "t", 1, 0.0), ("mcp", "d", 0, 0)]
    return [("flat", "t", 0, p["psi0"]), ("flat", "t", 1, 0.0), ("flat", "t", 2, 0.0), ("flat", "d", 0, 0),
            ("flat", "d", 1, 0), ("mcp", "t", 2, 0.0), ("mcp", "d", 0, 0), ("mcp", "d", 1, 0)]


def make_residuals(p):
    data = {ph: np.array(p[ph]) for ph in ("flat", "mcp")}
    tt = terms(p)
    prior = p["prior"]
    pm, ps = np.array(prior["mean_mm"]), np.sqrt(np.array(prior["lambda"])) / np.array(prior["sigma_mm"])

    # "per_phase_mean" (default): each phase its own 1/N_phase; "single_mean": the paper's
    # one 1/N over both phases (pipelines/paper-exact.toml).
    single = p.get("normalisation", "per_phase_mean") == "single_mean"
    n_all = max(len(data["flat"]) + len(data["mcp"]), 1)

    def residuals(x):
        rows = []
        for ph in ("flat", "mcp"):
            s = data[ph]
            th, de = forward(p, x, s)
            cols = []
            for (tph, q, j, ref), w in zip(tt, p["weights"]):
                if tph != ph:
                    continue
                scale = np.sqrt(w / (n_all if single else max(len(s), 1)))
                v = wrap(th[j] - ref) if q == "t" else wrap(de[j] - s[:, 3 + j])
                cols.append(scale * v)
            rows.append(np.stack(cols, axis=1).ravel())  # sample-major, as exocal
        rows.append(ps * (x - pm))
        return np.concatenate(rows)

    return residuals


def main():
    root = pathlib.Path(__file__).resolve().parent.parent
    probs = sorted((root / "target" / "bench-problems").glob("*.json"))
    if not probs:
        sys.exit("no problems: run `cargo bench --bench calibrate` first (it writes target/bench-problems/)")
    repeats = int(sys.argv[1]) if len(sys.argv) > 1 else 30
    total = 0.0
    print("| calibration | samples | SciPy LM [ms] | nfev | cost rel. diff | max link diff [mm] |")
    print("|---|---:|---:|---:|---:|---:|")
    for f in probs:
        p = json.loads(f.read_text())
        fun = make_residuals(p)
        x0 = np.array(p["nominal_links"])
        sol = p["solver"]
        kw = dict(method="lm", ftol=sol["ftol"], xtol=sol["xtol"], gtol=sol["gtol"])
        times = []
        for _ in range(repeats):
            t0 = time.perf_counter()
            r = least_squares(fun, x0, **kw)
            times.append(time.perf_counter() - t0)
        ms = 1e3 * statistics.median(times)
        cost = float(np.sum(r.fun ** 2))
        ex = p["exocal"]
        dcost = (cost - ex["cost"]) / ex["cost"]
        dl = float(np.max(np.abs(r.x - np.array(ex["links"]))))
        n = len(p["flat"]) + len(p["mcp"])
        print(f"| {p['digit']} | {n} | {ms:.2f} | {r.nfev} | {dcost:+.1e} | {dl:.1e} |")
        total += ms
    print(f"\nstudy equivalent (7 subjects x 500 draws x (index + thumb), one core): "
          f"{total * 3500 / 1e3:.1f} s of SciPy LM")


if __name__ == "__main__":
    main()
