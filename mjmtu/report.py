"""The study report: a Markdown page that reads top to bottom, built from result records only
(fit, stride, sweep). It computes nothing the results do not already hold, except the short reading
of the sweep, which quotes their numbers."""

from __future__ import annotations

import numpy as np

from . import __version__
from .fit import FitResult, comparison_rows
from .stride import StrideResult
from .sweep import SweepResult


def _fit_table(fit: FitResult) -> str:
    lines = ["| | Table S1 (Sawicki & Khan 2016) | fitted here |", "|---|---:|---:|"]
    lines += [f"| {a} | {b} | {c} |" for a, b, c in comparison_rows(fit)]
    return "\n".join(lines)


#: the sweep outcomes a table shows, in order: (outcome, header with unit, format, scale to that unit)
SWEEP_COLUMNS = (
    ("k_exo_nm_per_rad", "k_exo (N·m/rad)", "{:.0f}", 1),
    ("peak_force_n", "peak F (N)", "{:.0f}", 1),
    ("mean_activation", "mean a", "{:.3f}", 1),
    ("ce_excursion_m", "CE excursion (mm)", "{:.1f}", 1e3),
    ("see_energy_returned_j", "SEE recoil (J)", "{:.2f}", 1),
    ("exo_energy_returned_j", "exo return (J)", "{:.2f}", 1),
    ("ce_work_pos_j", "CE + work (J)", "{:.2f}", 1),
    ("metabolic_change_pct", "PF metabolic Δ (%)", "{:+.1f}", 1),
    ("compensatory_impulse_nms", "comp. impulse (N·m·s)", "{:.2f}", 1),
    ("forward_force_error_pct", "fwd check err (%)", "{:.2f}", 1),
)


def sweep_rows(sweep: SweepResult) -> tuple[list[str], list[list[str]]]:
    """The headers and the formatted rows (one per stiffness) of :data:`SWEEP_COLUMNS`."""
    o = sweep.outcomes
    headers = [header for _, header, _, _ in SWEEP_COLUMNS]
    rows = [[fmt.format(o[name][i] * scale) for name, _, fmt, scale in SWEEP_COLUMNS]
            for i in range(o["k_exo_nm_per_rad"].size)]
    return headers, rows


def _sweep_table(sweep: SweepResult) -> str:
    headers, rows = sweep_rows(sweep)
    lines = ["| " + " | ".join(headers) + " |", "|" + "---:|" * len(headers)]
    lines += ["| " + " | ".join(row) + " |" for row in rows]
    return "\n".join(lines)


def reading(sweep: SweepResult) -> str:
    """A short, number-quoting reading of the sweep, with what the model can and cannot say."""
    o = sweep.outcomes
    k = o["k_exo_nm_per_rad"]
    i0, i1 = int(np.argmin(k)), int(np.argmax(k))
    comp = o["compensatory_impulse_nms"]
    onset = k[np.flatnonzero(comp > 0.05 * max(comp.max(), 1e-12))]
    onset_text = (f"it becomes noticeable from about {onset[0]:.0f} N·m/rad" if onset.size and comp.max() > 0.1
                  else "it stays negligible over this range")
    def pct(a, b):
        return (b / a - 1) * 100 if a else float("nan")
    return "\n".join([
        f"From k_exo = {k[i0]:.0f} to {k[i1]:.0f} N·m/rad the spring takes over part of the plantarflexor "
        f"moment: peak MTU force falls from {o['peak_force_n'][i0]:.0f} to {o['peak_force_n'][i1]:.0f} N "
        f"({pct(o['peak_force_n'][i0], o['peak_force_n'][i1]):+.0f} %), mean activation from "
        f"{o['mean_activation'][i0]:.3f} to {o['mean_activation'][i1]:.3f}, and plantarflexor metabolic energy "
        f"per stride changes by {o['metabolic_change_pct'][i1]:+.1f} % ({sweep.metabolic_model}).",
        "",
        f"The muscle-tendon interaction changes as the paper describes (a \"disrupted catapult\"): CE "
        f"excursion over the loaded part of the stride grows from {o['ce_excursion_m'][i0] * 1e3:.1f} to "
        f"{o['ce_excursion_m'][i1] * 1e3:.1f} mm and SEE recoil falls from {o['see_energy_returned_j'][i0]:.2f} "
        f"to {o['see_energy_returned_j'][i1]:.2f} J, while the exo returns up to {o['exo_energy_returned_j'][i1]:.2f} J.",
        "",
        f"Keeping the net moment that of normal walking needs a dorsiflexor moment wherever the spring exceeds "
        f"the net plantarflexor moment; {onset_text} (impulse {comp[i1]:.2f} N·m·s per stride at the stiffest "
        "spring). That cost is not in the plantarflexor metabolic number.",
        "",
        "**What this can and cannot say about the sweet spot.** " + _metabolic_shape(k, o["metabolic_j"]) +
        " A sweet spot has to come from what the plantarflexor number leaves out or what is reported beside it: the "
        "compensatory dorsiflexor (and antagonist) cost, changes of gait that real users make, and the "
        "cost of the rest of the body. Measured whole-body savings are much smaller than these "
        "plantarflexor-only numbers: about 7 % at an intermediate stiffness (Collins, Wiggin & Sawicki, Nature "
        "2015) and 4.2 % at 50 N·m/rad over 0-250 N·m/rad (Nuckols & Sawicki, JNER 2020). The plantarflexors "
        "are only part of whole-body metabolic power, so these numbers are not directly comparable.",
    ])


def _metabolic_shape(k: np.ndarray, metabolic_j: np.ndarray) -> str:
    order = np.argsort(k)
    m = metabolic_j[order]
    if np.all(np.diff(m) < 0):
        return ("The plantarflexor metabolic energy falls monotonically with stiffness here: with kinematics and "
                "net moment held at normal walking, the plantarflexors alone show no optimum.")
    best = k[order][int(np.argmin(m))]
    return f"The plantarflexor metabolic energy is lowest at {best:.0f} N·m/rad over the swept range."


def build_report(fit: FitResult, stride: StrideResult, sweep: SweepResult, fig_ext: str = "png") -> str:
    """The full report.md text; figure paths are relative to the report's folder."""
    synthetic = ("**The CE strain pattern is SYNTHETIC** (built from published landmarks, not measured); "
                 "supply measured ultrasound data with `--strain`.") if fit.strain_synthetic else f"CE strain pattern: {fit.strain_source}."
    s = stride.summary()
    return "\n".join([
        "# mjmtu study report",
        "",
        f"mjmtu {__version__}. Model after Sawicki & Khan, IEEE TBME 63(5):914-923, 2016.",
        f"Data: {fit.data_source}. {synthetic}",
        "",
        "## 1. Morphology fit (seed section C)",
        "",
        _fit_table(fit),
        "",
        f"RMSE: {fit.settings.inflation}; counted where m_net > 0. Nelder-Mead: {fit.nfev} evaluations. "
        "Files: `fit.json`, `fitted.xml`.",
        "",
        f"![fit](fit.{fig_ext})",
        "",
        "## 2. One stride with the fitted model (no exo)",
        "",
        f"Peak MTU force {s['peak_force_n']:.0f} N, peak muscle moment {s['peak_moment_muscle_nm']:.1f} N·m, "
        f"CE excursion {s['ce_excursion_m'] * 1e3:.1f} mm, moment RMSE {s['rmse_vs_data_nm']:.2f} N·m "
        f"({stride.mode} mode). Files: `stride.csv`, `stride.sto`.",
        "",
        f"![stride](stride.{fig_ext})",
        "",
        "## 3. Exo stiffness sweep",
        "",
        f"Clutch timed from the data: engaged from {sweep.clutch.engage_percent:.1f} % (foot flat, slack at "
        f"{np.degrees(sweep.clutch.slack_angle_rad):.1f}°) to {sweep.clutch.release_percent:.1f} % of the stride. "
        "Inverse solution by net-moment invariance; the forward check tracks it in MuJoCo. "
        "Files: `sweep/sweep.csv`, `sweep/timeseries/`.",
        "",
        _sweep_table(sweep),
        "",
        f"![sweep time series](sweep/sweep_timeseries.{fig_ext})",
        "",
        f"![sweep outcomes](sweep/sweep_outcomes.{fig_ext})",
        "",
        "## 4. Reading",
        "",
        reading(sweep),
        "",
    ])
