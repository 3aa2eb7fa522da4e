"""Mechanical work, elastic energy and metabolic energy over a stride (pure numpy).

Sign conventions: MTU force F is tension (N, >= 0); V_CE is shortening positive (m/s), so CE power
F·V_CE > 0 is positive (concentric) work. SEE power F·dL_SEE/dt > 0 is energy being stored. Exo power
m_exo·dq/dt > 0 (plantarflexor moment while dorsiflexing) is energy being stored in the spring.

Metabolic models are chosen by name (:data:`METABOLIC_MODELS`):
- ``minetti_alexander1997``: Minetti AE, Alexander RMcN (1997), A theory of metabolic costs for bipedal
  gaits, J Theor Biol 186:467-476. P = a·F_max·V_max·φ(ṽ), φ(ṽ) = (0.054 + 0.506ṽ + 2.46ṽ²) /
  (1 - 1.13ṽ + 12.8ṽ² - 1.64ṽ³) for shortening 0 <= ṽ <= 1. The paper's relation is for shortening
  only; **lengthening (ṽ < 0) is costed as isometric, φ = φ(0) = 0.054**, a stated choice (eccentric
  work is cheaper than concentric, and this ignores any further saving). ṽ > 1 is costed at φ(1).
- ``minetti_alexander1997_fl``: the same, with the isometric force scaled by the active force-length
  curve (a·F_max·fL_act(l̃)), as some lumped ankle models do; offered to show how much this choice matters.
"""

from __future__ import annotations

from typing import Callable

import numpy as np
from numpy.typing import ArrayLike

from .curves import fiber_force_length_active_sawicki2016
from .mtu import MuscleTendonParameters


def integrate(y: ArrayLike, t: ArrayLike) -> np.ndarray:
    """Trapezoidal integral of y over t along the last axis (a scalar array for 1-D y)."""
    return np.trapezoid(np.asarray(y, dtype=float), np.asarray(t, dtype=float), axis=-1)


def positive_and_negative_work(power_w: ArrayLike, t: ArrayLike) -> tuple[np.ndarray, np.ndarray]:
    """Work (J) done while power is positive, and while it is negative (a negative number), along the
    last axis. Clipping before the trapezoid misses at most one interval's worth at each sign change."""
    p = np.asarray(power_w, dtype=float)
    return integrate(np.maximum(p, 0.0), t), integrate(np.minimum(p, 0.0), t)


def time_derivative(y: ArrayLike, t: ArrayLike) -> np.ndarray:
    """dy/dt along the last axis by second-order central differences (one-sided at the ends)."""
    return np.gradient(np.asarray(y, dtype=float), np.asarray(t, dtype=float), axis=-1)


def ce_power(force_n: ArrayLike, v_ce_m_s: ArrayLike) -> np.ndarray:
    """CE mechanical power F·V_CE (W); V_CE shortening positive, so + = the CE does positive work."""
    return np.asarray(force_n, dtype=float) * np.asarray(v_ce_m_s, dtype=float)


def see_power(force_n: ArrayLike, l_see_m: ArrayLike, t: ArrayLike) -> np.ndarray:
    """SEE power F·dL_SEE/dt (W) along the last axis; + = the tendon stores energy, - = it returns it."""
    return np.asarray(force_n, dtype=float) * time_derivative(l_see_m, t)


def exo_power(moment_exo_nm: ArrayLike, ankle_angle_rad: ArrayLike, t: ArrayLike) -> np.ndarray:
    """Exo spring power m_exo·dq/dt (W) along the last axis (plantarflexor moment, dorsiflexion angle
    positive); + = the spring stores energy, - = it returns it."""
    return np.asarray(moment_exo_nm, dtype=float) * time_derivative(ankle_angle_rad, t)


def phi_minetti_alexander1997(v_norm: ArrayLike) -> np.ndarray:
    """Minetti & Alexander's dimensionless metabolic power φ(ṽ), ṽ = shortening velocity / V_max.

    Shortening only in the paper; here ṽ < 0 (lengthening) takes φ(0) = 0.054 and ṽ > 1 takes φ(1).
    """
    v = np.clip(np.asarray(v_norm, dtype=float), 0.0, 1.0)
    return (0.054 + 0.506 * v + 2.46 * v**2) / (1.0 - 1.13 * v + 12.8 * v**2 - 1.64 * v**3)


def metabolic_power_minetti_alexander1997(
    p: MuscleTendonParameters, activation: ArrayLike, l_ce: ArrayLike, v_ce: ArrayLike
) -> np.ndarray:
    """Metabolic power (W): a·F_max·V_max·φ(ṽ). Activation is clipped to [0, 1] (infeasible points
    are reported elsewhere; here they cost what a fully active muscle would)."""
    a = np.clip(np.asarray(activation, dtype=float), 0.0, 1.0)
    return a * p.f_max * p.v_max * phi_minetti_alexander1997(np.asarray(v_ce, dtype=float) / p.v_max)


def metabolic_power_minetti_alexander1997_fl(
    p: MuscleTendonParameters, activation: ArrayLike, l_ce: ArrayLike, v_ce: ArrayLike
) -> np.ndarray:
    """As :func:`metabolic_power_minetti_alexander1997` with the isometric force scaled by fL_act(l̃)."""
    fl = fiber_force_length_active_sawicki2016(np.asarray(l_ce, dtype=float) / p.l_ce0)
    return metabolic_power_minetti_alexander1997(p, activation, l_ce, v_ce) * fl


MetabolicModel = Callable[[MuscleTendonParameters, ArrayLike, ArrayLike, ArrayLike], np.ndarray]

#: Metabolic models by name.
METABOLIC_MODELS: dict[str, MetabolicModel] = {
    "minetti_alexander1997": metabolic_power_minetti_alexander1997,
    "minetti_alexander1997_fl": metabolic_power_minetti_alexander1997_fl,
}


def metabolic_model(name: str) -> MetabolicModel:
    """Look a metabolic model up by name."""
    try:
        return METABOLIC_MODELS[name]
    except KeyError:
        from .errors import InputError

        raise InputError(f"metabolic model must be one of {', '.join(METABOLIC_MODELS)}, got {name!r}") from None
