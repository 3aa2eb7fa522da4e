"""The elastic ankle exoskeleton's effect on the MTU: the inverse solution at each exo stiffness
(net-moment invariance) and the per-stride outcomes of a stiffness sweep (pure numpy; the MuJoCo runs
that feed it are in :mod:`mjmtu.sweep`, the clutch timing in :mod:`mjmtu.clutch`).

Net-moment invariance (Sawicki & Khan 2016's inverse approach): kinematics and net ankle moment stay
those of normal walking, so the biological MTU supplies m_bio = m_net - m_exo. Where m_bio < 0 the
plantarflexors cannot supply it; the MTU force is then zero and the moment the exo adds beyond the
net plantarflexor moment must come from the dorsiflexors. That compensatory moment is reported.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from .energetics import (
    ce_power,
    exo_power,
    integrate,
    metabolic_model,
    positive_and_negative_work,
    see_power,
    time_derivative,
)
from .mtu import MuscleTendonParameters, activation_from_force, tendon_length


@dataclass(frozen=True)
class StrideKinematics:
    """What the inverse needs at the simulation time base, all taken from a MuJoCo run of the model.

    moment_exo_per_k: the exo moment per unit stiffness (N·m per N·m/rad), from qfrc_spring of a run
    at k = 1 with the clutch: m_exo(k) = k·moment_exo_per_k exactly, because the spring is linear.
    """

    time_s: np.ndarray
    percent_stride: np.ndarray
    ankle_angle_rad: np.ndarray
    l_mtu_m: np.ndarray
    moment_arm_m: np.ndarray
    moment_net_nm: np.ndarray
    moment_exo_per_k: np.ndarray


@dataclass
class InverseSolution:
    """The MTU at each exo stiffness from net-moment invariance. Arrays are (n_stiffness, n_time).

    force_n: max(m_bio, 0)/r. l_see_m: L_SEE0 + ΔL(F). l_ce_m: L_MTU - L_SEE (where F = 0 the tendon is
    taken at its slack length). v_ce_m_s: -dL_CE/dt (shortening +). activation: S1 inverted, unclipped.
    infeasible: no activation in [0, 1] gives F; this includes small or zero demands below the passive
    fiber force F_max·fL_pas(l~), which a taut tendon in series with a passive fiber cannot go under
    (a < 0), and demands above capacity (a > 1). compensatory_moment_nm: dorsiflexor
    moment the exo adds beyond the net plantarflexor moment, max(0, m_exo - max(m_net, 0)).
    """

    k_exo_nm_per_rad: np.ndarray
    time_s: np.ndarray
    percent_stride: np.ndarray
    moment_exo_nm: np.ndarray
    moment_bio_nm: np.ndarray
    force_n: np.ndarray
    l_see_m: np.ndarray
    l_ce_m: np.ndarray
    v_ce_m_s: np.ndarray
    activation: np.ndarray
    infeasible: np.ndarray
    compensatory_moment_nm: np.ndarray


def inverse_solution(
    p: MuscleTendonParameters, kin: StrideKinematics, k_exo: ArrayLike
) -> InverseSolution:
    """Vectorized inverse over many stiffness values (N·m/rad)."""
    k = np.atleast_1d(np.asarray(k_exo, dtype=float))[:, None]
    m_exo = k * kin.moment_exo_per_k[None, :]
    m_bio = kin.moment_net_nm[None, :] - m_exo
    force = np.maximum(m_bio, 0.0) / kin.moment_arm_m[None, :]
    l_see = tendon_length(p, force)
    l_ce = kin.l_mtu_m[None, :] - l_see
    v_ce = -time_derivative(l_ce, kin.time_s)
    solved = activation_from_force(p, force, l_ce, v_ce)
    return InverseSolution(
        k_exo_nm_per_rad=k[:, 0],
        time_s=kin.time_s,
        percent_stride=kin.percent_stride,
        moment_exo_nm=m_exo,
        moment_bio_nm=m_bio,
        force_n=force,
        l_see_m=l_see,
        l_ce_m=l_ce,
        v_ce_m_s=v_ce,
        activation=solved.activation,
        infeasible=solved.infeasible,
        compensatory_moment_nm=np.maximum(m_exo - np.maximum(kin.moment_net_nm[None, :], 0.0), 0.0),
    )


#: Columns of sweep.csv, in order (units in the names).
OUTCOME_COLUMNS = (
    "k_exo_nm_per_rad", "peak_force_n", "peak_activation", "mean_activation", "ce_excursion_m",
    "peak_shortening_velocity_m_s", "ce_work_pos_j", "ce_work_neg_j", "see_energy_stored_j",
    "see_energy_returned_j", "exo_energy_stored_j", "exo_energy_returned_j", "compensatory_impulse_nms",
    "peak_compensatory_moment_nm", "metabolic_j", "metabolic_change_pct", "infeasible_points",
    "forward_force_error_pct",
)


def stride_outcomes(
    p: MuscleTendonParameters,
    kin: StrideKinematics,
    inv: InverseSolution,
    metabolic: str = "minetti_alexander1997",
    baseline_metabolic_j: float | None = None,
) -> dict[str, np.ndarray]:
    """Per-stride outcomes for every stiffness of ``inv`` (arrays of length n_stiffness).

    CE excursion and peak shortening velocity are taken over the loaded points (F > 0), where the
    inverse determines the fiber length. Activation is clipped to [0, 1] for peak/mean and metabolic
    cost; infeasible points are counted. The metabolic change is relative to k = 0 (computed here
    unless ``baseline_metabolic_j`` is given).
    """
    t = inv.time_s
    f = inv.force_n
    loaded = f > 0.0
    a = np.clip(inv.activation, 0.0, 1.0)
    l_ce_loaded = np.where(loaded, inv.l_ce_m, np.nan)
    v_loaded = np.where(loaded, inv.v_ce_m_s, np.nan)
    p_ce = ce_power(f, inv.v_ce_m_s)
    p_see = see_power(f, inv.l_see_m, t)
    p_exo = exo_power(inv.moment_exo_nm, kin.ankle_angle_rad, t)
    out = {name: np.full(f.shape[0], np.nan) for name in OUTCOME_COLUMNS}
    out["k_exo_nm_per_rad"] = inv.k_exo_nm_per_rad
    out["peak_force_n"] = f.max(axis=1)
    out["peak_activation"] = a.max(axis=1)
    out["mean_activation"] = a.mean(axis=1)
    with np.errstate(invalid="ignore"):
        out["ce_excursion_m"] = np.nanmax(l_ce_loaded, axis=1) - np.nanmin(l_ce_loaded, axis=1)
        out["peak_shortening_velocity_m_s"] = np.nanmax(v_loaded, axis=1)
    out["ce_work_pos_j"], out["ce_work_neg_j"] = positive_and_negative_work(p_ce, t)
    stored, returned = positive_and_negative_work(p_see, t)
    out["see_energy_stored_j"], out["see_energy_returned_j"] = stored, 0.0 - returned
    stored, returned = positive_and_negative_work(p_exo, t)
    out["exo_energy_stored_j"], out["exo_energy_returned_j"] = stored, 0.0 - returned
    out["compensatory_impulse_nms"] = integrate(inv.compensatory_moment_nm, t)
    out["peak_compensatory_moment_nm"] = inv.compensatory_moment_nm.max(axis=1)
    out["metabolic_j"] = metabolic_energy(p, inv, metabolic)
    out["infeasible_points"] = inv.infeasible.sum(axis=1).astype(float)
    if baseline_metabolic_j is None:
        baseline_metabolic_j = float(metabolic_energy(p, inverse_solution(p, kin, [0.0]), metabolic)[0])
    out["metabolic_change_pct"] = (out["metabolic_j"] / baseline_metabolic_j - 1.0) * 100.0
    return out


def metabolic_energy(p: MuscleTendonParameters, inv: InverseSolution, metabolic: str = "minetti_alexander1997") -> np.ndarray:
    """Plantarflexor metabolic energy per stride (J) at each stiffness, with the named model."""
    a = np.clip(inv.activation, 0.0, 1.0)
    return integrate(metabolic_model(metabolic)(p, a, inv.l_ce_m, inv.v_ce_m_s), inv.time_s)
