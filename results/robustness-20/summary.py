#!/usr/bin/env python3
"""Success rates of every trajectory file of the robustness matrix (from the validator's JSON),
as matrix.csv and as the Markdown table of README.md (printed). Standard library only."""
import csv
import json
import pathlib

HERE = pathlib.Path(__file__).resolve().parent
PLANNERS = ["astar", "pp", "cbs"]
CELLS = [
    f"{p}-{d}-{k}"
    for p in ["uniform", "cross"]
    for d in ["0.12", "0.20"]
    for k in ["mixed", "urban", "boxes", "clutter"]
]


def main():
    rows, algos = [], []
    for cell in CELLS:
        for v in sorted((HERE / cell).glob("validate-*.json")):
            algo = v.stem.removeprefix("validate-")
            s = json.loads(v.read_text())["summary"]
            rows.append(
                {
                    "cell": cell,
                    "algo": algo,
                    "episodes": s["episodes"],
                    "successes": s["successes"],
                    "success_rate": s["successes"] / s["episodes"],
                    "collisions": s["collisions"],
                    "timeouts": s["timeouts"],
                    "mean_soc": s["mean_soc"],
                }
            )
            if algo not in algos:
                algos.append(algo)
    # The suites' fingerprints, so that a re-made cell can be checked against these numbers.
    with open(HERE / "fingerprints.csv", "w") as f:
        f.write("cell,suite_fingerprint\n")
        for cell in CELLS:
            suite = json.loads((HERE / cell / "suite.json").read_text())
            f.write(f"{cell},{suite['fingerprint']}\n")
    with open(HERE / "matrix.csv", "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)
    learners = [a for a in algos if a not in PLANNERS]
    rate = {(r["cell"], r["algo"]): r["success_rate"] for r in rows}
    head = ["suite (placement, density, kind)", "blind A*", "PP", "CBS", *learners]
    print("| " + " | ".join(head) + " |")
    print("|" + "---|" * len(head))
    for cell in CELLS:
        a = rate.get((cell, "astar"))
        cells = [cell.replace("-", ", ")]
        for algo in PLANNERS + learners:
            r = rate.get((cell, algo))
            text = "—" if r is None else f"{100 * r:.1f}%"
            # Bold where a learner is not above blind A* on this cell.
            if algo in learners and r is not None and a is not None and r <= a:
                text = f"**{text}**"
            cells.append(text)
        print("| " + " | ".join(cells) + " |")
    for algo in learners:
        won = sum(
            1 for c in CELLS if (c, algo) in rate and rate[(c, algo)] > rate[(c, "astar")]
        )
        mean = sum(rate[(c, algo)] for c in CELLS) / len(CELLS)
        mean_a = sum(rate[(c, "astar")] for c in CELLS) / len(CELLS)
        print(f"\n{algo}: above blind A* on {won} of {len(CELLS)} cells; "
              f"mean {100 * mean:.1f}% against blind A* {100 * mean_a:.1f}%")


if __name__ == "__main__":
    main()
