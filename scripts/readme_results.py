"""Print the README's "Results at a glance" tables from the results.json of full reproduce runs
(one per built-in world), so every number there comes from a run:

    xhap reproduce --out out/virtual && xhap reproduce --world robot --out out/robot
    python scripts/readme_results.py out/virtual/results.json out/robot/results.json
"""

from __future__ import annotations

import json
import sys

from xhap.report import paper


def table(res: dict) -> str:
    c = res["config"]
    T = (c["restoration"]["headline"] if "restoration" in c       # results from before
         else c["experiments"]["headline_threshold"])              # [restoration] existed
    ms = res["min_snr"][paper.MIN_SNR_MCS]["paper"]
    names = list(ms)
    at = {n: min(ms[n], key=lambda r: abs(r["threshold"] - T)) for n in names}
    lines = ["| | " + " | ".join(names) + " |", "|---" * (len(names) + 1) + "|",
             "| ours (dB) | " + " | ".join(("≤ " if at[n].get("at_lo_bound") else "")
                                         + f"{at[n]['min_snr_db']:.2f} ± {at[n]['spread_db']:.2f}"
                                         for n in names) + " |",
             "| paper (dB) | " + " | ".join(
                 f"{paper.min_snr(paper.MIN_SNR_MCS, n, T):.2f}"
                 if paper.min_snr(paper.MIN_SNR_MCS, n, T) is not None else "-" for n in names)
             + " |"]
    t = res["model_table"]["table"]
    acc = ("One-step accuracy on the reported split (Table II averages), MSE (N^2) / restored "
           "at 0.05 N: " + ", ".join(f"{n} {m['mse']:.2e} / {100 * m['restoration_005']:.2f} %"
                                     for n, m in t.items()) + ".")
    figs = res["model_table"]["figures"]["models"]
    burst = [(n, f["horizon"]) for n, f in figs.items() if f.get("horizon")]
    if burst:
        acc += ("\n\nIn a burst, the 10th lost sample restored at 0.05 N: " + ", ".join(
            f"{n} {100 * h['restoration_005'][h['steps'].index(10)]:.1f} %" for n, h in burst)
            + ".")
    cap = res.get("capacity", {})
    head = cap.get("headline")
    if cap.get("models") and head:
        w = head["bandwidth_mhz"]
        if head["radius_m"] is None:
            acc += (f"\n\nCapacity at {w:g} MHz: some receiver reaches the band's ceiling "
                    f"({head['ceiling_users']} users) at every radius of the sweep, so no gain "
                    "is given.")
        else:
            acc += (f"\n\nCapacity at {w:g} MHz in a {head['radius_m']:g} m cell, the smallest "
                    f"radius where no receiver reaches the band's ceiling of "
                    f"{head['ceiling_users']} users (users, mean ± 95 % CI over "
                    f"{cap['drops']} drops; paper: 89 baseline, +59.6 % with xHAP): "
                    + ", ".join(f"{n} {a:.1f} ± {head['ci95'][n]:.1f}"
                                + (f" ({100 * head['gain'][n]:+.1f} %)"
                                   if head["gain"].get(n) is not None else "")
                                for n, a in head["admitted"].items()) + ".")
    return "\n".join(lines) + "\n\n" + acc


def main() -> None:
    for path in sys.argv[1:]:
        res = json.loads(open(path).read())
        world = res["config"]["data"]["world"]
        pc = res.get("point_cache") or {}
        cached = (f", {pc['hits']} of {pc['points']} experiment points read from the cache"
                  if pc.get("hits") else "")
        print(f"### {world} world ({res['dataset']['name']}; {res['seconds'] / 60:.1f} min"
              f"{cached})\n")
        print(table(res))
        print()


if __name__ == "__main__":
    main()
