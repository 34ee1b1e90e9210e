#!/usr/bin/env python3
"""Plot a `canopy bench --json` report: Mrays/s per structure and ray kind,
Embree beside it, one panel per scene; or a `canopy bench --accuracy-sweep
--json` report: Mrays/s per accuracy mode, one panel per structure and ray
kind, each bar labelled with the errors that mode makes in verify's cases.

    python3 tools/plot_bench.py BENCH.json OUT.png

(`canopy bench --plot OUT.png` runs this same script, embedded in the binary.)
Needs matplotlib (Debian: python3-matplotlib)."""
import json
import os
import sys


def main():
    if len(sys.argv) != 3:
        sys.exit("usage: plot_bench.py BENCH.json OUT.png")
    try:
        import matplotlib
        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        sys.exit("plot_bench.py: matplotlib is not installed (Debian: python3-matplotlib)")
    with open(sys.argv[1]) as f:
        report = json.load(f)
    if "modes" in report:
        plot_sweep(report, plt, sys.argv[2])
        return
    scenes = []
    for r in report["results"] + report["embree"]:
        if r["scene"] not in scenes:
            scenes.append(r["scene"])
    kinds = ["primary", "shadow", "reflection", "random"]
    series = []  # (label, colour, lookup)
    # The structures measured and their colours, as the registry gives them.
    colours = {s["name"]: s["colour"] for s in report.get("structures", [])}
    accels = []
    for r in report["results"]:
        if r["accel"] not in accels:
            accels.append(r["accel"])
    for a in accels:
        series.append((a, colours.get(a, "#7f7f7f"),
                       lambda s, k, a=a: next((r for r in report["results"] if r["scene"] == s and r["rays"] == k and r["accel"] == a), None),
                       "mrays_s"))
    embree = lambda s, k: next((r for r in report["embree"] if r["scene"] == s and r["rays"] == k), None)
    series.append(("Embree rtcIntersect1", "#555555", embree, "mrays_s"))
    series.append(("Embree rtcIntersect8", "#aaaaaa", embree, "mrays_s_packet8"))

    height = 3.0 * len(scenes) + 0.8  # inches: a panel per scene, and a band for the title and legend
    fig, axes = plt.subplots(len(scenes), 1, figsize=(10, height), squeeze=False)
    width = 0.8 / len(series)
    for ax, scene in zip(axes[:, 0], scenes):
        present = [k for k in kinds if embree(scene, k)]
        for i, (label, colour, lookup, field) in enumerate(series):
            xs, ys, wrong = [], [], []
            for j, k in enumerate(present):
                r = lookup(scene, k)
                if r and r.get(field) is not None:
                    xs.append(j + (i - (len(series) - 1) / 2) * width)
                    ys.append(r[field])
                    wrong.append(not r.get("valid", True))
            bars = ax.bar(xs, ys, width, label=label, color=colour)
            for b, w in zip(bars, wrong):
                if w:
                    b.set_hatch("xx")
                    b.set_edgecolor("red")
        ax.set_xticks(range(len(present)))
        ax.set_xticklabels(present)
        ax.set_ylabel("Mrays/s")
        ax.set_yscale("log")
        ax.set_title(os.path.basename(scene), fontsize=10)
        ax.grid(axis="y", which="both", alpha=0.3)
    handles, labels = axes[0, 0].get_legend_handles_labels()
    top = 1.0 - 0.8 / height
    fig.legend(handles, labels, loc="upper center", ncol=len(series), fontsize=8, bbox_to_anchor=(0.5, 1.0 - 0.35 / height))
    fig.suptitle("canopy bench on " + report["device"] + " (hatched red: hits differ from Embree's)", fontsize=10)
    fig.tight_layout(rect=(0, 0, 1, top))
    fig.savefig(sys.argv[2], dpi=100)


def plot_sweep(report, plt, out):
    panels = []  # (scene, accel)
    for sc in report["scenes"]:
        for r in sc["speed"]:
            if (sc["scene"], r["accel"]) not in panels:
                panels.append((sc["scene"], r["accel"]))
    kinds = ["primary", "shadow", "reflection"]
    height = 2.6 * len(panels) + 0.8
    fig, axes = plt.subplots(len(panels), 1, figsize=(11, height), squeeze=False)
    colours = ["#d62728", "#ff7f0e", "#bcbd22", "#17becf", "#1f77b4", "#2ca02c", "#9467bd"]
    for ax, (scene, accel) in zip(axes[:, 0], panels):
        sc = next(x for x in report["scenes"] if x["scene"] == scene)
        rows = [r for r in sc["speed"] if r["accel"] == accel]
        modes = []
        for r in rows:
            if r["mode"] not in modes:
                modes.append(r["mode"])
        present = [k for k in kinds if any(r["rays"] == k for r in rows)]
        width = 0.8 / max(len(modes), 1)
        for i, mode in enumerate(modes):
            err = next((e for e in sc["errors"] if e["accel"] == accel and e["mode"] == mode), None)
            label = mode
            if err:
                label += " (misses %d, self-hits %d, leaks %d)" % (err["watertight_misses"], err["self_hits"], err["leaks"])
            xs, ys = [], []
            for j, k in enumerate(present):
                r = next((r for r in rows if r["mode"] == mode and r["rays"] == k), None)
                if r:
                    xs.append(j + (i - (len(modes) - 1) / 2) * width)
                    ys.append(r["mrays_s"])
            ax.bar(xs, ys, width, label=label, color=colours[i % len(colours)])
        ax.set_xticks(range(len(present)))
        ax.set_xticklabels(present)
        ax.set_ylabel("Mrays/s")
        ax.set_title("%s, %s" % (os.path.basename(scene), accel), fontsize=10)
        ax.grid(axis="y", alpha=0.3)
        ax.legend(fontsize=7, loc="upper right")
    fig.suptitle("canopy bench --accuracy-sweep on " + report["device"], fontsize=10)
    fig.tight_layout(rect=(0, 0, 1, 1.0 - 0.5 / height))
    fig.savefig(out, dpi=100)


if __name__ == "__main__":
    main()
