"""Write the error-against-run-time results: JSON, a figure and RESULTS.md with the targets."""

import json
import math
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
        for r in _runs(runs):
            budget = (
                f"{r.get('chains', '')}x{r['draws']} (+{r['tune']})"
                if "draws" in r
                else f"32 walkers x {r['steps']}"
                if "steps" in r
                else ""
            )
            rows.append({"law": "sh", "source": name, "method": f"{name} {budget}".strip(), **r})
    return rows


def targets(result):
    """(what, now, target, met) for each target of the speed work."""
    out = []
    oh = result.get("overhead") or {}

    def add(what, value, target, limit, unit="s"):
        met = None if value is None else value <= limit
        out.append((what, _fmt(value, unit), target, met))

    add(
        "`fit data/zhao2015-design --model sh`, fresh process, empty caches",
        oh.get("fit_cold", {}).get("wall_s"),
        "≤ 15 s",
        15,
    )
    add("the same, second process", oh.get("fit_warm", {}).get("wall_s"), "≤ 5 s", 5)
    add(
        "a second fit in one process, another campaign of the same design",
        oh.get("second_fit_same_process", {}).get("second_s"),
        "≤ 1 s",
        1,
    )
    add(
        "D_c-only fit of 225 impacts, cold",
        oh.get("dc_only_225_cold", {}).get("wall_s"),
        "≤ 5 s",
        5,
    )
    add(
        "`compare data/quarter-demo --models sh,quarter,spreading`, cold",
        oh.get("compare_quarter_demo_cold_s"),
        "≤ 60 s",
        60,
    )
    add("`predict --json` (second call)", oh.get("predict_warm_s"), "≤ 1 s", 1)

    rows = [r for r in conjugate_rows(result) if r["law"] == "sh"]
    best = {}
    for r in rows:
        t = time_to_target([r], warm=True)
        if t is not None and (r["source"] not in best or t < best[r["source"]][0]):
            best[r["source"]] = (t, r["method"])
    ours = best.get("crater_infer")
    nuts = [r for r in rows if r["source"] == "crater_infer" and r["method"].startswith("nuts")]
    ours_nuts = time_to_target(nuts)
    for peer, ratio in (("emcee", 3), ("pymc", 20)):
        theirs = best.get(peer)
        if ours and theirs:
            value = (
                f"{ours[0] / theirs[0]:.3g}× {peer} ({ours[1]}: {ours[0]:.3g} s; "
                f"{theirs[1]}: {theirs[0]:.3g} s)"
            )
            if ours_nuts is not None:
                value += f"; NUTS alone {ours_nuts / theirs[0]:.3g}×"
            out.append(
                (
                    f"conjugate 300 impacts, warm time to means and sds within {TARGET_ERROR} sd",
                    value,
                    f"≤ 1/{ratio} of {peer}",
                    ours[0] <= theirs[0] / ratio,
                )
            )
        else:
            out.append(
                (
                    f"conjugate: time to {TARGET_ERROR} sd against {peer}",
                    "-",
                    f"≤ 1/{ratio} of {peer}",
                    None,
                )
            )

    ev = [
        r
        for r in _runs(
            next(
                (
                    c["runs"]
                    for c in result.get("conjugate") or []
                    if c["law"] == "sh" and c["method"] == "laplace"
                ),
                [],
            )
        )
        if r.get("warm")
    ]
    if ev:
        r = ev[0]
        total = r["wall_s"] + r.get("evidence_s", 0.0)
        out.append(
            (
                "log evidence within 0.05 nat of exact, warm, fit included",
                f"{total:.3g} s (Laplace; error {r['log_evidence_error']:.2g} nat)",
                "≤ 2 s",
                total <= 2 and r["log_evidence_error"] <= 0.05,
            )
        )

    sizes = [s for s in result.get("sizes") or [] if "error" not in s]
    big = next((s for s in sizes if s["n"] >= 100000), None)
    if big:
        per = {s["n"]: s["wall_s"] / s["n"] for s in sizes if s["n"] >= 1000}
        linear = max(per.values()) / min(per.values()) if len(per) > 1 else None
        value = (
            f"R-hat {big['max_r_hat']:.4f}, {big['wall_s']:.0f} s, {big['peak_rss_gib']:.2f} GiB"
            + (f"; time per impact varies {linear:.2g}× from 1,000 up" if linear else "")
        )
        met = big["max_r_hat"] < 1.01 and big["peak_rss_gib"] <= 4
        out.append(
            ("100,000 impacts, default settings", value, "R-hat < 1.01, linear cost, ≤ 4 GiB", met)
        )

    st = result.get("stability") or {}
    if st.get("laws"):
        rel = [v[k] for v in st["laws"].values() for k in ("Dc", "dc", "Dg")]
        rel += [v["Estar_rel"] for v in (st.get("estar") or {}).values()]
        bad = sum(v["nonfinite"] for v in st["laws"].values())
        bad += sum(v["nonfinite"] for v in (st.get("estar") or {}).values())
        out.append(
            (
                "stability grid",
                f"{bad} NaN/inf; largest relative error {max(rel):.2g}",
                "no NaN/inf; ≤ 1e-10 vs mpmath",
                bad == 0 and max(rel) <= 1e-10,
            )
        )
    return out


def plot(result, path):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 3, figsize=(16, 5), constrained_layout=True)
    ax = axes[0]
    rows = [r for r in conjugate_rows(result) if r["law"] == "sh"]
    sources = sorted({r["source"] for r in rows}, key=lambda s: (s != "crater_infer", s))
    colours = dict(zip(sources, plt.rcParams["axes.prop_cycle"].by_key()["color"] * 2))
    for r in rows:
        if "wall_s" not in r or not math.isfinite(_err(r)):
            continue
        ax.scatter(
            r["wall_s"],
            max(_err(r), 1e-3),
            s=36,
            color=colours[r["source"]],
            facecolors=colours[r["source"]] if r["warm"] else "none",
            marker="o" if r["source"] == "crater_infer" else "s",
        )
    for s in sources:
        ax.scatter([], [], color=colours[s], label=s, marker="o" if s == "crater_infer" else "s")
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
    (out / "RESULTS.md").write_text("\n".join(md) + "\n")
