#!/usr/bin/env python3
"""Issue 14's accuracy table: the fixed-point filter against the float one,
per scenario, from `host-sim eval` runs of both arithmetics on the same
seeds, particles and steps.

Usage: scripts/arith-table.py [--seeds 200] [--first-seeds 1,1001]
                              [--scenarios default,obs-one] [--jobs 2]
                              [--particles 1000]
                              [--bin target/release/host-sim] [--out DIR]
       scripts/arith-table.py --from DIR     (tables of runs already in DIR)

Runs `host-sim eval --arith float` and `--arith fixed` for each first seed
into DIR/<arith>-<first seed>/ (kept: the eval.md and eval.csv of each),
then prints one Markdown table per seed set and one pooling both:

- pooled RMSE: sqrt(mean over every run of its position RMSE^2) over the
  eval's fixed window (step 100 to the end; every run counts, converged or
  not: the eval's pooled table);
- converged RMSE: mean position RMSE of the converged runs, from each
  run's converged step (the eval's first table);
- fixed / float of each, and whether the pooled one is within 10 %;
- failed float / fixed: runs whose RMSE over the window is over 1 m (a
  wrong mode held, or found late). One such run in 200 moves the pooled
  RMSE by more than 10 % in the one-detection scenarios, in either
  arithmetic: compare the counts on many seeds, not one set's pooled ratio
  (docs/BENCHMARKS.md, issue 14 phase 4);
- the median run's RMSE over the window, fixed / float (what a typical run
  does, which one failure cannot move).

`--particles` (default: the eval's 1000) perturbs every run's random path
without changing its world: the same arithmetic at 999 and at 1000
particles shows how far chance alone moves the pooled RMSE.
"""
import argparse, csv, math, os, subprocess, sys


def rows(path):
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


def stats(runs):
    pooled = math.sqrt(sum(float(r["position_rmse_all_m"]) ** 2 for r in runs) / len(runs))
    conv = [float(r["position_rmse_m"]) for r in runs if r["position_rmse_m"]]
    return pooled, (sum(conv) / len(conv) if conv else float("nan")), len(conv)


def failed(runs):
    return sum(1 for r in runs if float(r["position_rmse_all_m"]) > 1.0)


def median_run(runs):
    v = sorted(float(r["position_rmse_all_m"]) for r in runs)
    n = len(v)
    return v[n // 2] if n % 2 else 0.5 * (v[n // 2 - 1] + v[n // 2])


def table(title, float_runs, fixed_runs):
    names = list(dict.fromkeys(r["scenario"] for r in float_runs))
    out = [f"**{title}**", "",
           "| scenario | runs | pooled RMSE float (m) | pooled RMSE fixed (m) | fixed / float | converged float / fixed | converged RMSE float (m) | converged RMSE fixed (m) | fixed / float | failed (> 1 m) float / fixed | median run fixed / float |",
           "|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|"]
    for n in names:
        a = [r for r in float_runs if r["scenario"] == n]
        b = [r for r in fixed_runs if r["scenario"] == n]
        if not b:
            continue
        (pa, ca, na), (pb, cb, nb) = stats(a), stats(b)
        ok = "" if pb <= 1.1 * pa else " ✗"
        out.append(f"| {n} | {len(a)} | {pa:.4f} | {pb:.4f} | {pb / pa:.3f}{ok} | {na} / {nb} | {ca:.4f} | {cb:.4f} | {cb / ca:.3f} | {failed(a)} / {failed(b)} | {median_run(b) / median_run(a):.3f} |")
    return "\n".join(out) + "\n"


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--seeds", type=int, default=200)
    ap.add_argument("--first-seeds", default="1,1001")
    ap.add_argument("--scenarios", default="default,obs-one")
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--particles", type=int, default=1000)
    ap.add_argument("--bin", default="target/release/host-sim")
    ap.add_argument("--out", default="out/arith")
    ap.add_argument("--from", dest="src")
    a = ap.parse_args()
    base = a.src or a.out
    firsts = a.first_seeds.split(",")
    if not a.src:
        for first in firsts:
            for arith in ("float", "fixed"):
                cmd = [a.bin, "eval", "--seeds", str(a.seeds), "--first-seed", first,
                       "--scenarios", a.scenarios, "--arith", arith, "--jobs", str(a.jobs),
                       "--particles", str(a.particles),
                       "--quiet", "--out", os.path.join(base, f"{arith}-{first}")]
                print(" ".join(cmd), file=sys.stderr)
                subprocess.run(cmd, check=True)
    allf, allx = [], []
    for first in firsts:
        f = rows(os.path.join(base, f"float-{first}", "eval.csv"))
        x = rows(os.path.join(base, f"fixed-{first}", "eval.csv"))
        seeds = sorted({int(r["seed"]) for r in f})
        print(table(f"seeds {seeds[0]}–{seeds[-1]}", f, x))
        allf += f
        allx += x
    print(table("all seed sets pooled" if len(firsts) > 2 else "both seed sets pooled", allf, allx))


if __name__ == "__main__":
    main()
