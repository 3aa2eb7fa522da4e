"""MuJoCo user callbacks for the Hill MTU actuator, and their safe installation.

State and input (per muscle actuator, dyn/gain/bias type "user", actdim 1):
- ``data.act[adr]`` = L_CE, the CE length in m;
- ``data.ctrl[i]`` = activation a in [0, 1] (raw: callbacks see ctrl before any ctrlrange clamp).
The actuator force is -F_SEE(L_MTU - L_CE), negative because a pulling tendon actuator has a
negative force in MuJoCo. F_SEE is not affine in activation for a compliant-tendon muscle, so the
gain callback returns 0 and the bias callback returns the whole force.

Integration scheme: MuJoCo advances ``act`` by explicit Euler, act += dt·act_dot. The dyn callback
makes that step implicit against the MTU length predicted for the end of the step (ten_length +
dt·ten_velocity) and reports act_dot = (L_CE_new - L_CE)/dt. The actuator's ``dynprm[5]`` names the
scheme (``mjmtu.actuator_params.INTEGRATION_SCHEMES``):
- 1, ``linearly_implicit_euler`` (the bundled default): one Newton step of the backward-Euler
  equation from L_CE, with the force-velocity curve kept exact where the fiber saturates;
- 0, ``backward_euler``: the same equation solved to convergence (mtu.fiber_length_backward_euler).
At 1 ms both are within 0.24 % of peak force of a converged run; scheme 1 costs a third as much.
Both are stable at 1 ms even at zero activation, where the stiff SEE makes an explicit update
diverge. ``dynprm[6]`` and ``dynprm[7]`` name the readings of S2 and S3 (0 as printed; 1 peak at
L_CE0 / zero below L_CE0); :mod:`mjmtu.actuator_params` reads the whole layout. Use the Euler (or
implicit/implicitfast) integrator: under RK4 the callbacks fire four times a step and the implicit
update would be applied to intermediate stages.

The callbacks are process-global in MuJoCo. Install them only after every model is compiled
(compiling with a Python callback installed fails, mujoco issue 1014) and always through
:func:`installed_callbacks`, which removes them on exit, even on error.
"""

from __future__ import annotations

import mujoco

from . import native
from .actuator_params import read_parameters
from .errors import InputError
from .mtu import (
    MuscleTendonParameters,
    _linearly_implicit_euler_step,
    fiber_length_backward_euler,
    tendon_force,
)

_SETTERS = (mujoco.set_mjcb_act_gain, mujoco.set_mjcb_act_bias, mujoco.set_mjcb_act_dyn)
_GETTERS = (mujoco.get_mjcb_act_gain, mujoco.get_mjcb_act_bias, mujoco.get_mjcb_act_dyn)


def _parameters(m: mujoco.MjModel, i: int) -> tuple[MuscleTendonParameters, str]:
    """The actuator's parameters, curve readings and scheme name, read from its dynprm by
    :func:`mjmtu.actuator_params.read_parameters` (InputError names the actuator and the slot)."""
    try:
        return read_parameters(m.actuator_dynprm[i], "", "MuJoCo model")
    except InputError:  # again, for the message: the actuator's name is looked up only then
        return read_parameters(m.actuator_dynprm[i], _actuator_name(m, i), "MuJoCo model")


def _actuator_name(m: mujoco.MjModel, i: int) -> str:
    return mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_ACTUATOR, i) or f"#{i}"


def _mtu_length(m: mujoco.MjModel, d: mujoco.MjData, i: int) -> float:
    return float(d.ten_length[m.actuator_trnid[i, 0]])


def python_gain(m: mujoco.MjModel, d: mujoco.MjData, i: int) -> float:
    """Gain callback: 0, the whole force is in the bias (see module docstring)."""
    return 0.0


def python_bias(m: mujoco.MjModel, d: mujoco.MjData, i: int) -> float:
    """Bias callback: -F_SEE(L_MTU - L_CE) in N (tension is negative in MuJoCo)."""
    p, _ = _parameters(m, i)
    l_ce = float(d.act[m.actuator_actadr[i]])
    return -float(tendon_force(p, _mtu_length(m, d, i) - l_ce))


#: (data, actuator) of the muscle whose CE length the running loop prescribes (strain mode), or None:
#: the Python copy of callbacks.c's marker (see :class:`prescribed_fiber`)
_prescribed: tuple | None = None


def python_dyn(m: mujoco.MjModel, d: mujoco.MjData, i: int) -> float:
    """Dyn callback: dL_CE/dt (m/s) of the implicit CE step to the end of this time step, by the
    scheme in dynprm[5]: 0 the backward-Euler solve, 1 its linearly implicit (one Newton step) form,
    with the curve readings of dynprm[6] (S2) and dynprm[7] (S3). Any other value raises InputError.
    0 for a muscle whose CE length the loop prescribes (:class:`prescribed_fiber`): the loop sets it
    before the next step, so its CE step would be thrown away."""
    p, scheme = _parameters(m, i)
    marked = _prescribed
    if marked is not None and marked[0] is d and marked[1] == i:
        return 0.0
    dt = float(m.opt.timestep)
    l_ce = float(d.act[m.actuator_actadr[i]])
    tendon = m.actuator_trnid[i, 0]
    l_mtu_next = float(d.ten_length[tendon] + dt * d.ten_velocity[tendon])
    if scheme == "backward_euler":
        l_new = fiber_length_backward_euler(p, l_ce, l_mtu_next, float(d.ctrl[i]), dt)
    else:
        l_new = _linearly_implicit_euler_step(p, l_ce, l_mtu_next, float(d.ctrl[i]), dt)
    return (l_new - l_ce) / dt


class prescribed_fiber:  # noqa: N801 (used as a function: ``with prescribed_fiber(data, i, "native"):``)
    """Within the block, actuator ``actuator`` of ``data`` is a muscle whose CE length the caller sets
    before every step (strain mode): the dyn callback of ``implementation`` ("python" or "native")
    returns 0 for it instead of a CE step that the next prescribed length overwrites (an unknown
    scheme or reading code still fails: InputError in Python, NaN in C). The C playback marks it so
    itself (playback.c); the Python loop uses this. The mark is per thread in C, as the callbacks run
    in the thread that steps."""

    def __init__(self, data: mujoco.MjData, actuator: int, implementation: str) -> None:
        self._mark, self._native = (data, int(actuator)), implementation == "native"

    def __enter__(self) -> None:
        global _prescribed
        _prescribed = self._mark
        if self._native:
            native.prescribe_fiber(*self._mark)

    def __exit__(self, *exc_info) -> None:
        global _prescribed
        _prescribed = None
        if self._native:
            native.prescribe_fiber(None, -1)


_default: str | None = None


def default_implementation() -> str:
    """"native" when the compiled callbacks load in this environment, else "python" (decided once per
    process, as the library loads once)."""
    global _default
    if _default is None:
        _default = "native" if native.native_available() else "python"
    return _default


def callbacks_installed() -> bool:
    """True when any MuJoCo actuator callback is installed in this process."""
    return any(get() is not None for get in _GETTERS)


def uninstall_callbacks() -> None:
    """Remove all three actuator callbacks (safe to call at any time)."""
    for setter in _SETTERS:
        setter(None)


class installed_callbacks:  # noqa: N801 (used as a function: ``with installed_callbacks("native"):``)
    """Install the muscle callbacks for the duration of a ``with`` block, then always remove them.
    MuJoCo's profiling timer is switched off meanwhile (as :func:`mjmtu.native.profiling_timer_disabled`).

    ``implementation``: "python" (the readable reference in this module) or "native" (the compiled
    C callbacks of :mod:`mjmtu.native`, same equations, engine speed). Compile every model first.
    A plain class rather than a generator context manager: it is entered once per stride.
    """

    def __init__(self, implementation: str = "python") -> None:
        if implementation == "python":
            self._callbacks = (python_gain, python_bias, python_dyn)
        elif implementation == "native":
            self._callbacks = native.native_callbacks()
        else:
            raise ValueError(f"implementation must be 'python' or 'native', got {implementation!r}")

    def __enter__(self) -> None:
        if any(get() is not None for get in _GETTERS):
            raise RuntimeError(
                "MuJoCo actuator callbacks are already installed in this process; mjmtu will not "
                "replace them (they are global). Uninstall them first."
            )
        self._timer = native.profiling_timer_off()
        try:
            for setter, cb in zip(_SETTERS, self._callbacks):
                setter(cb)
        except BaseException:
            self.__exit__()
            raise

    def __exit__(self, *exc_info) -> None:
        try:
            uninstall_callbacks()
        finally:
            native.profiling_timer_restore(self._timer)
