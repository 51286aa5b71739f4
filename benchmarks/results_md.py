"""Write the error-against-run-time results: JSON, a figure and RESULTS.md with the targets."""

import json
import math
import tomllib
from pathlib import Path

TARGET_ERROR = 0.05


def _runs(entry):
    return entry if isinstance(entry, list) else []


def _err(r):
    return max(r.get("mean_error", math.inf), r.get("sd_error", math.inf))


def time_to_target(runs, warm=True, key="wall_s"):
    """The least wall time of the runs (warm or cold) whose error is within the target."""
    ok = [r[key] for r in runs if r.get("warm") == warm and _err(r) <= TARGET_ERROR]
    return min(ok) if ok else None


def _fmt(x, unit="s", digits=3):
    if x is None:
        return "-"
    if isinstance(x, float) and not math.isfinite(x):
        return str(x)
    return f"{x:.{digits}g} {unit}".strip()


def _label(case):
    if case["method"] == "laplace":
        return "laplace"
    if case["method"] == "svi":
        return f"svi, {case['chains']}x{case['draws']} draws"
    if case.get("mcse"):
        return f"nuts, defaults (≤ {case['chains']}x{case['draws']}, mcse {case['mcse']})"
    return f"nuts {case['chains']}x{case['draws']} (+{case['warmup']})"


def conjugate_rows(result):
    """One row per (source, method, budget, warm/cold) of the conjugate sh problem."""
    rows = []
    for case in result.get("conjugate") or []:
        for r in _runs(case["runs"]):
            rows.append(
                {
                    "law": case["law"],
                    "source": "crater_infer",
                    "method": _label(case),
                    **r,
                }
            )
    for name, runs in (result.get("peers") or {}).items():
        # a peer's budgets run one after another in one process: only its first call is cold
        for i, r in enumerate(_runs(runs)):
            r = {**r, "warm": i > 0}
            budget = (
                f"{r.get('chains', '')}x{r['draws']} (+{r['tune']})"
                if "draws" in r
                else f"32 walkers x {r['steps']}"
                if "steps" in r
                else ""
            )
            rows.append({"law": "sh", "source": name, "method": f"{name} {budget}".strip(), **r})
    return rows


TARGETS = tomllib.loads((Path(__file__).parent / "targets.toml").read_text())["target"]
"""The targets, as data (``benchmarks/targets.toml``)."""


def _lookup(result, path):
    """The value at a dotted ``path`` of the results, or None where it was not measured."""
    value = result
    for key in path.split("."):
        value = value.get(key) if isinstance(value, dict) else None
    return value


def _against_peer(result, t):
    """crater_infer's least warm time to the error target against a peer's (the peer's
    quickest warm run where it never got within it): (shown, met)."""
    rows = [r for r in conjugate_rows(result) if r["law"] == "sh"]
    best = {}
    for r in rows:
        got = time_to_target([r], warm=True)
        if got is not None and (r["source"] not in best or got < best[r["source"]][0]):
            best[r["source"]] = (got, r["method"])
    ours, theirs, peer = best.get("crater_infer"), best.get(t["peer"]), t["peer"]
    note = ""
    if theirs is None:  # the peer never got within the target: its quickest warm run
        runs = [r for r in rows if r["source"] == peer and r.get("warm") and "wall_s" in r]
        if runs:
            quick = min(runs, key=lambda r: r["wall_s"])
            theirs = (quick["wall_s"], quick["method"])
            note = (
                f" ({peer} never got within {TARGET_ERROR} sd in this run: its errors"
                f" were {min(_err(r) for r in runs):.2g} and above)"
            )
    if not (ours and theirs):
        return "-", None
    shown = (
        f"{ours[0] / theirs[0]:.3g}× {peer} ({ours[1]}: {ours[0]:.3g} s; "
        f"{theirs[1]}: {theirs[0]:.3g} s){note}"
    )
    nuts = [r for r in rows if r["source"] == "crater_infer" and r["method"].startswith("nuts")]
    ours_nuts = time_to_target(nuts)
    if ours_nuts is not None and ours_nuts != ours[0]:
        shown += f"; NUTS alone {ours_nuts / theirs[0]:.3g}×"
    cold = [r for r in rows if r["source"] == "crater_infer" and not r.get("warm")]
    cold_peer = [r for r in rows if r["source"] == peer and not r.get("warm")]
    ok = [r["wall_s"] for r in cold if _err(r) <= TARGET_ERROR]
    if ok and cold_peer:
        quickest = min(r["wall_s"] for r in cold_peer)
        shown += f"; cold {min(ok) / quickest:.3g}× its quickest cold run"
    return shown, ours[0] <= theirs[0] / t["ratio"]


def _evidence(result, t):
    """The warm Laplace fit of the conjugate sh problem with its log evidence."""
    cases = result.get("conjugate") or []
    runs = next((c["runs"] for c in cases if c["law"] == "sh" and c["method"] == "laplace"), [])
    warm = [r for r in _runs(runs) if r.get("warm")]
    if not warm:
        return None
    r = warm[0]
    total = r["wall_s"] + r.get("evidence_s", 0.0)
    shown = f"{total:.3g} s (Laplace; error {r['log_evidence_error']:.2g} nat)"
    return shown, total <= t["limit"] and r["log_evidence_error"] <= t["error"]


def _largest_campaign(result, t):
    """The fit of 100,000 impacts: R-hat, time, memory, and how the cost grows from 1,000."""
    sizes = [s for s in result.get("sizes") or [] if "error" not in s]
    big = next((s for s in sizes if s["n"] >= 100000), None)
    if not big:
        return None
    pairs = [(a, b) for a, b in zip(sizes, sizes[1:]) if a["n"] >= 1000]
    steps = [(b["wall_s"] / a["wall_s"], b["n"] / a["n"]) for a, b in pairs]
    growth = ", ".join(f"{x:.2g}× the time for {n:.0f}× the impacts" for x, n in steps)
    shown = (
        f"R-hat {big['max_r_hat']:.4f}, {big['wall_s']:.0f} s, "
        f"{big['peak_rss_gib']:.2f} GiB; from 1,000 up: {growth}"
    )
    met = big["max_r_hat"] < t["r_hat"] and big["peak_rss_gib"] <= t["gib"]
    return shown, met and all(x <= n for x, n in steps)


def _stability(result, t):
    """NaN or inf, and the largest relative error against mpmath, over the grid."""
    st = result.get("stability") or {}
    if not st.get("laws"):
        return None
    rel = [v[k] for v in st["laws"].values() for k in ("Dc", "dc", "Dg")]
    rel += [v["Estar_rel"] for v in (st.get("estar") or {}).values()]
    bad = sum(v["nonfinite"] for v in st["laws"].values())
    bad += sum(v["nonfinite"] for v in (st.get("estar") or {}).values())
    met = bad == 0 and max(rel) <= t["relative"]
    return f"{bad} NaN/inf; largest relative error {max(rel):.2g}", met


DERIVED = {
    "against_peer": _against_peer,
    "evidence": _evidence,
    "largest_campaign": _largest_campaign,
    "stability": _stability,
}


def measured(result):
    """(target, shown, met) of each target measured (met None where it was not)."""
    out = []
    for t in TARGETS:
        if "derived" in t:
            got = DERIVED[t["derived"]](result, t)
            if got is None:
                continue
            shown, met = got
        else:
            value = _lookup(result, t["value"])
            unit = t.get("unit", "s")
            shown, met = _fmt(value, unit), None if value is None else value <= t["limit"]
        out.append((t, shown, met))
    return out


def targets(result):
    """(what, now, target, met) for each target (``benchmarks/targets.toml``)."""
    return [
        (t["what"], shown, t.get("target") or f"≤ {t['limit']:g} {t.get('unit', 's')}", met)
        for t, shown, met in measured(result)
    ]


def why_not(result) -> list[str]:
    """For each target not met: where the time goes (from this run) and what would meet it."""
    return [
        "- " + t["missed"].format(**result)
        for t, _, met in measured(result)
        if met is False and "missed" in t
    ]


def plot(result, path):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 3, figsize=(16, 5), constrained_layout=True)
    ax = axes[0]
    rows = [r for r in conjugate_rows(result) if r["law"] == "sh"]

    def series(r):  # crater_infer by method, each peer as itself
        if r["source"] != "crater_infer":
            return r["source"]
        return f"crater_infer {r['method'].split()[0].rstrip(',')}"

    names = sorted({series(r) for r in rows}, key=lambda s: (not s.startswith("crater"), s))
    colours = dict(zip(names, plt.rcParams["axes.prop_cycle"].by_key()["color"] * 2))
    markers = {"crater_infer laplace": "D", "crater_infer svi": "^", "crater_infer nuts": "o"}
    for r in rows:
        if "wall_s" not in r or not math.isfinite(_err(r)):
            continue
        name = series(r)
        ax.scatter(
            r["wall_s"],
            max(_err(r), 1e-3),
            s=36,
            color=colours[name],
            facecolors=colours[name] if r["warm"] else "none",
            marker=markers.get(name, "s"),
        )
    for name in names:
        ax.scatter([], [], color=colours[name], label=name, marker=markers.get(name, "s"))
    ax.axhline(TARGET_ERROR, color="grey", lw=0.8, ls="--")
    ax.set(
        xscale="log",
        yscale="log",
        xlabel="wall time [s] (filled: warm, open: cold)",
        ylabel="worst error of posterior means and sds [exact sd]",
        title="conjugate sh, 300 impacts: error against run time",
    )
    ax.legend(fontsize=8)

    ax = axes[1]
    full = (result.get("full") or {}).get("rows", [])
    if not full:
        ax.text(0.5, 0.5, "full model: not run", ha="center", transform=ax.transAxes)
        ax.set_axis_off()
    for method, marker in (("laplace", "D"), ("svi", "^"), ("nuts", "o")):
        pts = [r for r in full if r["method"] == method]
        ax.scatter(
            [r["wall_s"] for r in pts],
            [max(_err(r), 1e-3) for r in pts],
            marker=marker,
            label=method,
        )
        for r in pts:
            if method == "nuts" and r["second_call"]:
                ax.annotate(
                    f"{r.get('draws_drawn', r['draws'])}+{r['warmup']}"
                    + (" (default)" if r.get("mcse") else ""),
                    (r["wall_s"], max(_err(r), 1e-3)),
                    fontsize=7,
                    xytext=(3, 3),
                    textcoords="offset points",
                )
    if full:
        ax.axhline(TARGET_ERROR, color="grey", lw=0.8, ls="--")
        ax.set(
            xscale="log",
            yscale="log",
            xlabel="wall time in one process [s]",
            ylabel="worst error [reference sd]",
            title="zhao2015-design, every observable, against 4 x 10,000 draws",
        )
        ax.legend(fontsize=8)

    ax = axes[2]
    sizes = [s for s in result.get("sizes") or [] if "error" not in s]
    if sizes:
        n = [s["n"] for s in sizes]
        ax.plot(n, [s["wall_s"] for s in sizes], "o-", label="wall time [s]")
        ax.plot(n, [s["peak_rss_gib"] for s in sizes], "s-", label="peak memory [GiB]")
        ax.axhline(4, color="grey", lw=0.8, ls="--")
        ax.text(n[0], 4.3, "4 GiB", fontsize=8, color="grey")
        ax.set(
            xscale="log",
            yscale="log",
            xlabel="impacts in the campaign",
            title="cost against campaign size (D_c only, defaults, cold)",
        )
        ax.legend(fontsize=8)
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _table(header, rows):
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    lines += ["| " + " | ".join(str(c) for c in row) + " |" for row in rows]
    return "\n".join(lines)


def write(result, out: Path):
    out = Path(out)
    (out / "results").mkdir(parents=True, exist_ok=True)
    (out / "results" / "error_vs_runtime.json").write_text(
        json.dumps(result, indent=2, default=str)
    )
    plot(result, out / "error_vs_runtime.png")
    m = result["machine"]
    v = ", ".join(f"{k} {x}" for k, x in m["versions"].items() if x)
    md = [
        "# Benchmark results: error against run time",
        "",
        f"Written by `python -m benchmarks.error_vs_runtime{' --quick' if result['quick'] else ''}`"
        f" on {m['date']}, commit `{m['commit']}`, in {result['seconds'] / 60:.1f} min.",
        f"Machine: {m['cpu']}, {m['cores']} cores, {m['memory_gib']} GiB, CPU only, float64;"
        f" Python {m['python']}; {v}.",
        "",
        "![error against run time](error_vs_runtime.png)",
        "",
        "## Targets",
        "",
        _table(
            ["what", "now", "target", "met"],
            [
                (w, n, t, {True: "yes", False: "**no**", None: "not measured"}[ok])
                for w, n, t, ok in targets(result)
            ],
        ),
        "",
    ]
    notes = why_not(result)
    if notes:
        md += ["Targets not met, why, and what would meet them:", "", *notes, ""]
    rows = conjugate_rows(result)
    if rows:
        md += [
            "## Conjugate problems (exact posterior, elpd_loo and evidence known)",
            "",
            "300 simulated impacts, D_c only, known relative scatter 0.05, Gaussian priors on"
            " ln C and β (sh) or ln K (quarter). Errors in units of the exact posterior sd;"
            " wall time of the call (imports excluded); `cold` is the first call in a fresh"
            " process with empty caches, `warm` a second call with another seed.",
            "",
            _table(
                [
                    "law",
                    "method",
                    "run",
                    "wall s",
                    "mean err",
                    "sd err",
                    "min ESS",
                    "ESS/s",
                    "elpd_loo err",
                    "log Z err",
                ],
                [
                    (
                        r["law"],
                        r["method"],
                        "warm" if r.get("warm") else "cold",
                        _fmt(r.get("wall_s"), ""),
                        _fmt(r.get("mean_error"), ""),
                        _fmt(r.get("sd_error"), ""),
                        _fmt(r.get("min_ess_bulk"), "", 4),
                        _fmt(r["min_ess_bulk"] / r["wall_s"], "", 3)
                        if r.get("min_ess_bulk")
                        else "-",
                        _fmt(r.get("elpd_loo_error"), ""),
                        _fmt(r.get("log_evidence_error"), ""),
                    )
                    for r in rows
                ],
            ),
            "",
        ]
        cf = [r for r in rows if r["source"] == "curve_fit"]
        if cf:
            md += [
                "`curve_fit` on ln(D_c/D) against ln Π (what most labs do) reports standard"
                f" errors {', '.join(f'{x:.3g}' for x in cf[0]['sd_ratio'])} times the exact"
                " posterior sds of (ln C, β) here, where the model is exactly linear with"
                " known noise; it has no prior and no predictive checks, and on the full"
                " model (depth, residue and E* sharing C and β) it has no answer at all.",
                "",
            ]
        errs = {
            k: v["error"]
            for k, v in (result.get("peers") or {}).items()
            if isinstance(v, dict) and "error" in v
        }
        if errs:
            md += ["Peers not run: " + "; ".join(f"{k}: {e}" for k, e in errs.items()), ""]
    full = result.get("full")
    if full and "rows" in full:
        ref = full["reference"]
        md += [
            "## Full model (zhao2015-design, sh, every observable)",
            "",
            f"Against a reference run of 4 x {ref['draws']} NUTS draws ({ref['wall_s']:.0f} s,"
            f" R-hat {ref['max_r_hat']:.4f}) over {len(ref['parameters'])} parameters; errors in"
            " reference sd (the reference's own Monte Carlo error is about 0.005; the largest of"
            " 11 parameters' errors at a target MCSE of 0.02 is typically 0.05). All calls in"
            " one process; `first` compiles that budget's sampler. `drawn`: draws per chain"
            " actually drawn (the default stops once its MCSE target is met).",
            "",
            _table(
                [
                    "method",
                    "draws (most)",
                    "drawn",
                    "warmup",
                    "mcse target",
                    "call",
                    "wall s",
                    "mean err",
                    "sd err",
                    "R-hat",
                ],
                [
                    (
                        r["method"],
                        r["draws"],
                        r.get("draws_drawn", "-"),
                        r["warmup"],
                        r.get("mcse") or "-",
                        "again" if r["second_call"] else "first",
                        _fmt(r["wall_s"], ""),
                        _fmt(r["mean_error"], ""),
                        _fmt(r["sd_error"], ""),
                        _fmt(r.get("max_r_hat"), "", 4),
                    )
                    for r in full["rows"]
                ],
            ),
            "",
        ]
    sizes = result.get("sizes")
    if sizes:
        md += [
            "## Cost against campaign size",
            "",
            "D_c-only sh campaigns (3 liquids x 3 beds x 4 drop sizes), default settings, each in"
            " a fresh process with empty caches. Above 10^8 pointwise values the log likelihood"
            " and predictive draws keep every k-th draw (`thin`).",
            "",
            _table(
                ["impacts", "wall s", "sampling s", "peak GiB", "R-hat", "min ESS", "thin"],
                [
                    (
                        s["n"],
                        _fmt(s.get("wall_s"), ""),
                        _fmt(s.get("runtime_s", {}).get("sampling"), ""),
                        _fmt(s.get("peak_rss_gib"), ""),
                        _fmt(s.get("max_r_hat"), "", 4),
                        _fmt(s.get("min_ess_bulk"), "", 4),
                        s.get("pointwise_thinning", "-"),
                    )
                    if "error" not in s
                    else (s["n"], s["error"], "", "", "", "", "")
                    for s in sizes
                ],
            ),
            "",
        ]
    st = result.get("stability")
    if st and st.get("laws"):
        md += [
            "## Numerical stability against mpmath (50 digits)",
            "",
            "Grid: E 1e-12 to 1e15 J, D 0.1 to 10 mm, η 1e-4 to 2 Pa s, σ 0.02 to"
            " 0.08 N/m, a 45 µm and a 725 µm bed; at each law's defaults and the paper's shared"
            " constants. Relative errors of D_c, d_c and D_g; gradients of ln D_c in each law"
            " parameter against mpmath's derivatives (relative, or absolute below 1); `float32"
            " inputs`: the relative error when the inputs are rounded to float32 (the package"
            " computes in float64 and refuses float32 mode).",
            "",
            _table(
                ["law", "D_c", "d_c", "D_g", "gradient", "float32 inputs", "NaN/inf", "points"],
                [
                    (
                        k,
                        f"{v['Dc']:.2g}",
                        f"{v['dc']:.2g}",
                        f"{v['Dg']:.2g}",
                        f"{v['grad']:.2g}",
                        f"{v['float32_inputs']:.2g}",
                        v["nonfinite"],
                        v["points"],
                    )
                    for k, v in st["laws"].items()
                ],
            ),
            "",
            f"Sharpest marble crossover (widths {st['crossover']['widths']}): largest relative"
            f" error of D_g {st['crossover']['Dg_rel']:.2g},"
            f" {st['crossover']['nonfinite']} NaN/inf.",
            "",
        ]
        if st.get("estar"):
            md += [
                "E* over 320 configurations (D 0.1 to 10 mm, η 1e-4 to 2 Pa s, σ 0.02 and"
                " 0.08 N/m, two beds, φc from 0.3 to 1 - 1e-7, where the root meets the pole"
                " of the raw jamming ratio), against a 160-step bisection at 50 digits:",
                "",
                _table(
                    ["law", "E* relative error", "gradient (implicit) error", "NaN/inf", "flagged"],
                    [
                        (
                            k,
                            f"{v['Estar_rel']:.2g}",
                            f"{v['grad_rel']:.2g}",
                            v["nonfinite"],
                            v["flagged"],
                        )
                        for k, v in st["estar"].items()
                    ],
                ),
                "",
            ]
        if st.get("solver"):
            sv = st["solver"]
            md += [
                f"The E* solver's bracket tolerance against its error (sh, {sv['configs']}"
                f" configurations; the package uses {sv['package_x_tol']:g}):",
                "",
                _table(
                    [
                        "tolerance (ln E)",
                        "largest error in ln E*",
                        "mean iterations",
                        "most iterations",
                    ],
                    [
                        (
                            f"{r['x_tol']:g}",
                            f"{r['max_abs_error_lnE']:.2g}",
                            f"{r['mean_iterations']:.2f}",
                            r["max_iterations"],
                        )
                        for r in sv["rows"]
                    ],
                ),
                "",
            ]
    # keep the sections other benchmarks write (calibration.py, kernels.py, first_contact.py)
    previous = (out / "RESULTS.md").read_text() if (out / "RESULTS.md").exists() else ""
    for name in ("calibration", "kernels", "first-contact"):
        start, end = f"<!-- {name}: ", f"<!-- /{name} -->"
        if start in previous and end in previous:
            md += ["", previous[previous.index(start) : previous.index(end) + len(end)]]
    (out / "RESULTS.md").write_text("\n".join(md) + "\n")
