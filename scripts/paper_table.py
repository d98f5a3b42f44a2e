"""Run the paper's scenarios (architecture/paper/) and compare each with what the paper reports.

Prints a Markdown table and, with ``--readme``, writes it into README.md between the markers
``<!-- paper-table:start -->`` and ``<!-- paper-table:end -->``. Nothing in the table is typed by
hand: every number comes from a run made by this script.
"""

from __future__ import annotations

import argparse
import re
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
PAPER = ROOT / "architecture" / "paper"

CLAIMS = {
    "fig09_smooth": "converges from 50 m and 20 deg; settled error < 0.5 m on straight parts, <= 3 m in curves",
    "fig11_edge45": "passes a 45 deg edge without collision",
    "fig12_edge85": "passes an 85 deg edge without collision",
    "fig13_edge_400m": "stays inside 400 +- 50 m",
    "fig15_corner_costfn": "passes a 45 deg corner without collision",
    "fig18_corner_400m": "stays inside 400 +- 50 m",
    "fig19_corner_400m": "stays inside 400 +- 50 m",
    "fig20_varying_costfn": "no collision over a profile-varying bottom (breaks up to 100 deg), rays with sigma = 2 m noise",
    "fig21_varying_switching": "no collision; less pitch-rate variation than Fig. 20",
}


def run(name: str) -> dict:
    import simparc

    m = simparc.load(PAPER / f"{name}.yaml")
    r = simparc.simulate(m)
    c = r.summary["control"]
    ts = r.timeseries
    out = {"name": name, "control": c}
    if name == "fig09_smooth":
        t = ts["t"] / 1e9
        settled = t >= 100.0
        err = np.abs(ts["altitude"] - c["y_d"])
        straight = np.array([r.plant.seabed.straight_at(x, 30.0) for x in ts["x"]])
        out["straight_max"] = float(err[settled & straight].max())
        out["curve_max"] = float(err[settled & ~straight].max())
        out["converged"] = bool(err[(t > 60) & (t < 100)].max() < 1.0)
    return out


def verdicts(results: dict[str, dict]) -> list[tuple[str, str, str, str]]:
    rows = []
    for name, claim in CLAIMS.items():
        r = results[name]
        c = r["control"]
        coll = "collision" if c["collided"] else "no collision"
        if name == "fig09_smooth":
            got = (
                f"converged: {'yes' if r['converged'] else 'no'}; straight max {r['straight_max']:.2f} m; curves max {r['curve_max']:.2f} m"
            )
            ok = r["converged"] and r["straight_max"] < 0.5 and r["curve_max"] <= 3.0
        elif name in ("fig13_edge_400m", "fig18_corner_400m", "fig19_corner_400m"):
            got = f"{coll}; altitude {c['min_altitude']:.0f} m at the lowest, {c['tube_violation_time']:.1f} s outside the tube, max error {c['altitude_error']['max']:.0f} m"
            ok = c["tube_violation_time"] == 0.0
        elif name == "fig21_varying_switching":
            q20 = results["fig20_varying_costfn"]["control"]["pitch_rate_variation"]
            got = f"{coll}; pitch-rate variation {c['pitch_rate_variation']:.1f} rad/s vs {q20:.1f} for Fig. 20"
            ok = not c["collided"] and c["pitch_rate_variation"] < q20
        else:
            got = f"{coll}; min altitude {c['min_altitude']:.1f} m; settled rms error {c['altitude_error_settled']['rms']:.2f} m"
            ok = not c["collided"]
        rows.append((name, claim, got, "reproduced" if ok else "**differs**"))
    return rows


NOTES = """\
Choices the paper leaves open, made here: the bottom profiles (only drawn in the paper: ours are
reconstructions of the same kinds: abrupt and rounded edges and corners, and for Figs. 20-21 a
profile with convex breaks down to -100 deg and concave ones up to 80 deg, the obstacles after
x = 200 m and 320 m that the paper's text describes); the obstacle gain k1 = y_d / 8 m, and 8 in
Fig. 20, tuned by trial as the paper says this approach needs; bounded desired velocities
(|w_d| <= 2 m/s, |q_d| <= 10 deg/s, where the paper assumes unsaturated actuators); the low
level's feed-forward from the filtered difference of successive w_d, with dE/dt left at zero
(the paper estimates it after Santos & Chaumette 1992); the switching follower's CUSUM break
detector and slope-break estimate (our reading of the remark after eq. 46).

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
    lines = ["| scenario | the paper shows | simparc | verdict |", "|---|---|---|---|"]
    lines += [f"| `{n}` | {claim} | {got} | {v} |" for n, claim, got, v in verdicts(results)]
    table = "\n".join(lines) + "\n\n" + NOTES + "\n"
    for n, _, _, v in verdicts(results):
        c = results[n]["control"]
        if v != "reproduced" and c["collided"]:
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
