"""Run the paper's scenarios (architecture/paper/) and compare each with what the paper reports.

Prints a Markdown table and, with ``--readme``, writes it into README.md between the markers
``<!-- paper-table:start -->`` and ``<!-- paper-table:end -->``. Nothing in the table is typed by
hand: every number comes from a run made by this script.
"""

from __future__ import annotations

import argparse
import re
import sys
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(Path(__file__).resolve().parent))
PAPER = ROOT / "architecture" / "paper"

#: what the paper's text says of each figure, and the criteria that make it measurable
CLAIMS = {
    "fig09_smooth": "converges from 50 m and 20 deg; settled error < 0.5 m on straight parts, <= 3 m in curves (7.1)",
    "fig11_edge45": "passes a 45 deg edge (7.2: 'no collision expected')",
    "fig12_edge85": "passes an 85 deg edge (7.2); the transient 'is difficult to quantify'",
    "fig13_edge_400m": "stays inside 400 +- 50 m (7.2, the TOBI constraint)",
    "fig15_corner_costfn": "passes a 45 deg corner without collision (7.3)",
    "fig18_corner_400m": "'the operational requirements of 400 m +- 50 is easily respected' (7.3)",
    "fig19_corner_400m": "'the operational requirements of 400 m +- 50 is easily respected' (7.3)",
    "fig20_varying_costfn": "'contour following is achieved without collision', noisy rays sigma = 2 m (7.4)",
    "fig21_varying_switching": "'contour following achieved as required ... corners and edges well handled at the desired altitude ... an abruptly changing profile do not lead to an oscillatory behavior' (7.4)",
}

IMG = ROOT / "docs" / "img"


def run(name: str) -> dict:
    import simparc
    from simparc.output.plots import plant_figures

    m = simparc.load(PAPER / f"{name}.yaml")
    r = simparc.simulate(m)
    if r.summary.get("incomplete"):
        raise RuntimeError(f"{name}: the run stopped early: {r.summary['incomplete']['reason']}")
    c = r.summary["control"]
    ts = r.timeseries
    out = {"name": name, "control": c, "criteria": criteria(r)}
    t = ts["t"] / 1e9
    if name == "fig09_smooth":
        settled = t >= 100.0
        err = np.abs(ts["altitude"] - c["y_d"])
        straight = np.array([r.plant.seabed.straight_at(x, 30.0) for x in ts["x"]])
        out["straight_max"] = float(err[settled & straight].max())
        out["curve_max"] = float(err[settled & ~straight].max())
        out["converged"] = bool(err[(t > 60) & (t < 100)].max() < 1.0)
    if name == "fig12_edge85":
        # the settled window holds the edge's transient: say where the edge is and what follows
        err = ts["altitude"] - c["y_d"]
        edge_t = float(t[np.argmax(ts["x"] >= 250.0)])
        late = t >= t[-1] - 30.0
        out["edge_t"] = edge_t
        out["late_rms"] = float(np.sqrt(np.mean(err[late] ** 2)))
        out_ = np.nonzero((t > edge_t) & (np.abs(err) > c["tube"]))[0]
        back = np.nonzero((t > (t[out_[0]] if out_.size else edge_t)) & (np.abs(err) <= c["tube"]))[0]
        out["back_in"] = float(t[back[0]] - edge_t) if back.size else None
    import tempfile

    with tempfile.TemporaryDirectory() as d:
        paths = plant_figures(r, Path(d))
        from PIL import Image

        for p in paths:
            if p.name == "mission.png":
                im = Image.open(p)
                im = im.convert("P", palette=Image.ADAPTIVE, colors=64)
                w, h = im.size
                im = im.resize((w * 7 // 10, h * 7 // 10))
                im.save(IMG / f"paper_{name}.png", optimize=True)
    return out


def criteria(r: object) -> dict:
    """Fig. 21's measurable claims, from the run's timeseries (scripts/random_profiles.py)."""
    from random_profiles import criteria as measure

    return measure(r)


def verdicts(results: dict[str, dict]) -> list[tuple[str, str, str, str]]:
    """(scenario, the paper's claim, the measured values, the verdict computed from the criteria)."""
    rows = []
    for name, claim in CLAIMS.items():
        r = results[name]
        c = r["control"]
        m = r["criteria"]
        coll = "collision" if c["collided"] else "no collision"
        checks: list[tuple[str, bool]] = [("no collision", not c["collided"])]
        if name == "fig09_smooth":
            got = (
                f"converged: {'yes' if r['converged'] else 'no'}; straight max {r['straight_max']:.2f} m; curves max {r['curve_max']:.2f} m"
            )
            checks += [
                ("converges (error < 1 m by 60-100 s)", r["converged"]),
                ("straight error < 0.5 m", r["straight_max"] < 0.5),
                ("curve error <= 3 m", r["curve_max"] <= 3.0),
            ]
        elif name in ("fig13_edge_400m", "fig18_corner_400m", "fig19_corner_400m"):
            got = f"{coll}; altitude {c['min_altitude']:.0f} m at the lowest, {c['tube_violation_time']:.1f} s outside 400 +- 50 m, max error {c['altitude_error']['max']:.0f} m"
            checks.append(("inside 400 +- 50 m", c["tube_violation_time"] == 0.0 and c["altitude_error"]["max"] <= c["tube"]))
        elif name == "fig21_varying_switching":
            got = (
                f"{coll}; inside y_d +- {c['tube']:g} m {100 * m['inside']:.1f} % of the time after 20 s; settled rms {m['rms']:.2f} m, "
                f"max {m['max']:.1f} m; q_d at its bound {m['rate_run']:.1f} s in a row at the longest"
            )
            checks += [
                ("inside the tube >= 85 % of the time", m["inside"] >= 0.85),
                ("no oscillation: q_d at its bound <= 2 s in a row", m["rate_run"] <= 2.0),
                ("settled rms <= 5 m", m["rms"] <= 5.0),
            ]
        elif name == "fig12_edge85":
            back = "never" if r["back_in"] is None else f"{r['back_in']:.0f} s after the edge"
            got = (
                f"{coll}; min altitude {c['min_altitude']:.1f} m; rms error {c['altitude_error_settled']['rms']:.2f} m over t >= 30 s, "
                f"a window that holds the edge (t = {r['edge_t']:.0f} s) and its transient; back inside y_d +- {c['tube']:g} m {back}; "
                f"rms {r['late_rms']:.2f} m over the last 30 s"
            )
        else:
            got = f"{coll}; min altitude {c['min_altitude']:.1f} m; settled rms error {c['altitude_error_settled']['rms']:.2f} m"
        failed = [n for n, ok in checks if not ok]
        if not failed:
            v = "reproduced"
        elif c["collided"]:
            v = "**not reproduced**: " + ", ".join(failed)
        else:
            v = "**partly**: fails " + ", ".join(failed)
        crit = "; ".join(n for n, _ in checks)
        rows.append((name, f"{claim}. Criteria: {crit}", got, v))
    return rows


NOTES = """\
Choices the paper leaves open, made here: the bottom profiles (only drawn in the paper: ours are
reconstructions of the same kinds: abrupt and rounded edges and corners, and for Figs. 20-21 a
profile with convex breaks down to -100 deg and concave ones up to 80 deg, the obstacles after
x = 200 m and 320 m that the paper's text describes); the obstacle gain k1 = y_d / 8 m, and 8 in
Fig. 20, tuned by trial as the paper says this approach needs; bounded desired velocities
(|w_d| <= 2 m/s, |q_d| <= 10 deg/s, where the paper assumes unsaturated actuators); the low
level's feed-forward from the filtered difference of successive w_d. For the switching follower
of Fig. 21: the breaks located on a world-frame map of all three rays' echoes (straight runs cut
by a two-line likelihood-ratio test, our reading of the jump test of the remark after eq. 46,
and the edges whose far side the rays passed over, which the front ray cannot see while the
vehicle climbs); junctions of eq. 41 (edges, beta2) and eq. 51 bounded by eq. 46 (corners),
started at their own A, never tighter than u0 / (0.7 q_max), re-planned from the reference's
pose when the map's view of the break changes; the junction task's depth error taken as z* - z,
the sign of the contour task's error, so that the switch of eq. 45 never passes through a
singular Jacobian; the contour task on its ranges filtered against the mapped straight run
under the vehicle, with dE/dt the surge's share over that run; tau = 2 s and k = 2 (the paper
gives neither for Fig. 21: "thanks to an adequate choice of parameters tau, k_e and k_a"); a C2
switching function. Fig. 21's criteria "inside the tube" and "no oscillation" are made
measurable as in docs/random-profiles.md: inside y_d +- 10 m at least 85 % of the time and a
settled rms at most 5 m, both after the initial settling, and the pitch-rate demand at its
bound at most 2 s in a row over the whole run. The initial settling is the first 20 s (the
files' `settle: 20 s`), the same for every profile: the vehicle starts at y_d, level, 20 s is
six time constants 1/k_e of the task's convergence (eq. 34), and no profile has a break before
x = 150 m (t = 50 s).

Why no concave 100 deg break: at y_d = 10 m and 3 m/s, the 60 deg front ray first meets the far
wall of a 100 deg V corner about 5 m of path before the corner of the y_d offset path, and
turning 100 deg inside that needs a pitch rate of about 40 deg/s (a 4 m radius), four times the
vehicle's 10 deg/s. In simulation every gain tried within the vehicle's rate bounds (k1 1-16,
k_e 0.3-1.5, k_a 0.15-2) touches that wall at t = 92 s; only unbounded demands (q_d 30 deg/s,
w_d 8 m/s) get past it, with thrusts over 100 kN and loops that hit the bottom later. Concave
breaks up to 80 deg pass.
"""


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--readme", action="store_true", help="write the table into README.md")
    ap.add_argument("-j", type=int, default=2, help="parallel runs")
    args = ap.parse_args()
    with ProcessPoolExecutor(args.j) as pool:
        results = {r["name"]: r for r in pool.map(run, CLAIMS)}
    lines = ["| scenario | the paper shows | simparc | verdict | figure |", "|---|---|---|---|---|"]
    lines += [
        f'| `{n}` | {claim} | {got} | {v} | <a href="docs/img/paper_{n}.png"><img src="docs/img/paper_{n}.png" width="220"></a> |'
        for n, claim, got, v in verdicts(results)
    ]
    table = "\n".join(lines) + "\n\n" + NOTES + "\n"
    for n, _, _, _ in verdicts(results):
        c = results[n]["control"]
        if c["collided"]:
            table += (
                f"\n`{n}` differs: the hull touches the bottom at t = {c['collision_time']:.1f} s "
                f"(lowest altitude {c['min_altitude']:.1f} m).\n"
            )
    print(table)
    if args.readme:
        readme = ROOT / "README.md"
        text = readme.read_text(encoding="utf-8")
        new = re.sub(
            r"<!-- paper-table:start -->.*<!-- paper-table:end -->",
            f"<!-- paper-table:start -->\n{table}<!-- paper-table:end -->",
            text,
            flags=re.S,
        )
        readme.write_text(new, encoding="utf-8")


if __name__ == "__main__":
    main()
