#!/usr/bin/env python3
"""Prints eigen_bench's results as the Markdown tables of docs/performance.md.

Usage: eigen_tables.py [--merged OUT.json] BENCH.json [BENCH.json ...]
Each BENCH.json is one eigen_bench process's --benchmark_out (JSON) with
repetitions. Every time is the minimum of CPU time over the "min" aggregates
of all files, in ms: on this VM a whole process is sometimes 20 % slower
than the next, so the minimum is taken over processes as well as repetitions.
--merged writes those minima as one JSON (for plot_eigen_bench.py).
Tables: the 2,000-point / 200-vector case against Spectra, Figure 18 redone,
and dense against Lanczos.
"""
import json
import sys


def load(paths):
    """(contexts, run name -> the fastest min aggregate, or single run, over all files)."""
    contexts, runs = [], {}
    for path in paths:
        data = json.load(open(path))
        contexts.append(data["context"])
        for r in data["benchmarks"]:
            if r.get("run_type") == "aggregate" and r.get("aggregate_name") != "min":
                continue
            scale = {"ns": 1e-6, "us": 1e-3, "ms": 1.0, "s": 1e3}[r["time_unit"]]
            run = dict(r, ms=r["cpu_time"] * scale)
            best = runs.get(r["run_name"])
            if best is None or run["ms"] < best["ms"]:
                runs[r["run_name"]] = run
    return contexts, runs


def ms(run):
    return "-" if run is None else f"{run['ms']:.0f}"


def residuals(*runs):
    return " / ".join(f"{r['residual']:.0e}" for r in runs if r is not None) or "-"


def case_2000_200(runs):
    get = lambda family, source: runs.get(f"{family}/{source}/2000/200")
    print("| variant | surface | bunny | residual |")
    print("| --- | --- | --- | --- |")
    ours = [get("SmallestEigenpairs", s) for s in ("surface", "bunny")]
    print(f"| **SmallestEigenpairs (chosen)** | **{ms(ours[0])}** | **{ms(ours[1])}** | "
          f"{residuals(*ours)} |")
    for family, label in (("SpectraSparseLU", "`SparseSymShiftSolve` (SparseLU)"),
                          ("SpectraLDLT", "SimplicialLDLT (AMD) op")):
        pair = [get(family, s) for s in ("surface", "bunny")]
        if any(pair):
            print(f"| Spectra `SymEigsShiftSolver`, {label}, ncv = 2m | {ms(pair[0])} | "
                  f"{ms(pair[1])} | {residuals(*pair)} |")
    print()


def figure_18(runs):
    sizes = sorted({(int(n.split("/")[2]), int(n.split("/")[3]))
                    for n in runs if n.startswith("SmallestEigenpairs/surface/")})
    print("| a | m | surface ms | steps | bunny ms | steps | bunny components | max residual |")
    print("| --- | --- | --- | --- | --- | --- | --- | --- |")
    for a, m in sizes:
        s = runs.get(f"SmallestEigenpairs/surface/{a}/{m}")
        b = runs.get(f"SmallestEigenpairs/bunny/{a}/{m}")
        worst = max(r["residual"] for r in (s, b) if r is not None)
        print(f"| {a} | {m} | {ms(s)} | {s['steps']:.0f} | {ms(b)} | "
              f"{'-' if b is None else format(b['steps'], '.0f')} | "
              f"{'-' if b is None else format(b['components'], '.0f')} | {worst:.1e} |")
    print()


def crossover(runs):
    sizes = sorted({int(n.split("/")[2]) for n in runs if n.startswith("CrossoverDense/")})
    if not sizes:
        return
    print("| a | " + " | ".join(str(a) for a in sizes) + " |")
    print("| --- |" + " --- |" * len(sizes))
    dense = [runs[f"CrossoverDense/surface/{a}/{a // 10}"] for a in sizes]
    lanczos = [runs[f"CrossoverLanczos/surface/{a}/{a // 10}"] for a in sizes]
    print("| dense `SelfAdjointEigenSolver` | " + " | ".join(f"{r['ms']:.2g}" for r in dense) + " |")
    # A Lanczos run that took no Krylov step fell back to the dense solver.
    print("| shift-invert Lanczos | " + " | ".join(
        "(dense)" if r.get("steps", 1) == 0 else f"{r['ms']:.2g}" for r in lanczos) + " |")
    print()


def graph_build(runs):
    line = []
    for source in ("surface", "bunny"):
        times = sorted((int(n.split("/")[2]), r["ms"]) for n, r in runs.items()
                       if n.startswith(f"KnnLaplacian/{source}/"))
        if times:
            line.append(f"{source} " + " / ".join(f"{t:.1f}" for _, t in times) + " ms for a = " +
                        " / ".join(str(a) for a, _ in times))
    if line:
        print("Graph build (`BuildKnnLaplacian`, k = 8): " + "; ".join(line) + ".\n")


def main(argv):
    merged = None
    if len(argv) >= 2 and argv[0] == "--merged":
        merged, argv = argv[1], argv[2:]
    if not argv:
        sys.exit(__doc__)
    contexts, runs = load(argv)
    if merged:
        with open(merged, "w") as f:
            json.dump({"context": contexts[0], "benchmarks": list(runs.values())}, f)
    loads = "; ".join(", ".join(f"{x:.2f}" for x in c.get("load_avg", [])) for c in contexts)
    print(f"Run of {contexts[0]['date']}: {len(contexts)} processes, the fastest of each "
          f"benchmark; {contexts[0]['num_cpus']} CPUs, load averages {loads}.\n")
    print("### The 2,000-point / 200-vector case (CPU ms)\n")
    case_2000_200(runs)
    print("### Figure 18 redone (CPU ms; steps = Lanczos operator applications)\n")
    figure_18(runs)
    print("### Dense or Lanczos (count = a / 10, CPU ms, smooth surface)\n")
    crossover(runs)
    graph_build(runs)


if __name__ == "__main__":
    main(sys.argv[1:])
