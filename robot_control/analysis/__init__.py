"""Linear analysis for the course's joint models: poles, Routh-Hurwitz, errors, state space.

One public import path: ``from robot_control import analysis`` (``analysis.routh_hurwitz``) and
``from robot_control.analysis import routh_hurwitz`` reach every name below. The theory is
split by topic, one module per part of the notes:

- ``routh``: the Routh-Hurwitz test of any degree (§3.3).
- ``pid``: P/PD/PID on the reduced joint model: characteristic polynomials (eqs 20, 25, 28),
  ω_n and ζ, the PID bound (eq 30, errata 8), ``check_pid_stable``, gain design (§3.4-3.6).
- ``steady_state``: error transfer functions and the final value theorem (§3.4-3.7).
- ``flexible``: the flexible joint (§3.8, §4: eqs 39-50, errata 11).
- ``linear``: continuous-time state space: transfer functions, controllability, observability,
  pole placement, Lyapunov, the Luenberger observer and state feedback (§2, §4).
- ``sampled``: the digital implementation: ZOH discretisation, discrete pole placement and
  observer, the sampled PID loop and its spectral radius.
- ``multivariable``: chapter 5 (eqs 55-75): inverse dynamics error dynamics, Lyapunov matrix,
  the robust correction and its ultimate bound, the gravity offset of plain PD, gain checks.
- ``network``: chapters 6-7: impedances and admittances, Thevenin/Norton ports, reciprocal
  bases, task constraints, the apparent mass, impedance and hybrid rules, contact forces.
- ``dynamical``: chapter 2: simulating a vector field, equilibria, Jacobians, stability.

The names of the last three are reached the same way but loaded on first use (they import
scipy's integrators and optimisers, which a controller's start does not need).

Conventions (chapter 3 of the notes, with the checklist's errata):

- Reduced joint model, eq 16: ``J θ̈ + B θ̇ = u − d`` with ``J = J_m`` (``+ J_l/r²`` when a load
  is lumped in), ``B = B_m + K_b K_m/R``, ``u = K_m V/R`` (torque units) and ``d = +τ_l/r``
  (errata 5). The tracking error is ``e = θ_d − θ``, so a step disturbance ``D`` under P control
  leaves ``e_ss = +D/k_p``.
- Polynomial coefficients are highest power first (the ``numpy.roots`` convention) unless a name
  says otherwise.
- Flexible joint (eqs 39-50, errata 11): state ``x = [θ_l, θ̇_l, θ_m, θ̇_m]``, the input ``u`` is
  the motor torque.

Everything here is pure: numpy and scipy only, no ROS, no simulator.
"""

from robot_control.analysis.flexible import (
    flexible_joint_char_poly,
    flexible_joint_frequency,
    flexible_joint_ss,
    pd_on_load_char,
    pd_on_motor_char,
)
from robot_control.analysis.linear import (
    controllability_matrix,
    controllability_rank,
    is_asymptotically_stable,
    is_lyapunov_stable,
    LuenbergerObserver,
    lyapunov,
    normalize_tf,
    observability_matrix,
    observability_rank,
    observer_gain,
    place_poles,
    reference_gain,
    StateFeedback,
    transfer_function,
)
from robot_control.analysis.pid import (
    check_pid_stable,
    closed_loop_poles,
    design_pd,
    design_pid,
    natural_frequency_damping,
    p_char,
    pd_char,
    pid_char,
    pid_stability_bound,
    second_order_from_poles,
)
from robot_control.analysis.routh import (
    explicit_hurwitz,
    is_hurwitz,
    ROUTH_EPSILON,
    ROUTH_ZERO_RTOL,
    routh_array,
    routh_hurwitz,
    RouthResult,
)
from robot_control.analysis.sampled import (
    discrete_reference_gain,
    DiscreteObserver,
    place_poles_discrete,
    sampled_pid_loop,
    spectral_radius,
    zoh_discretize,
)
from robot_control.analysis.steady_state import (
    error_transfer_functions,
    ErrorTransferFunctions,
    steady_state_error,
)

__all__ = [
    'DiscreteObserver',
    'ErrorTransferFunctions',
    'LuenbergerObserver',
    'ROUTH_EPSILON',
    'ROUTH_ZERO_RTOL',
    'RouthResult',
    'StateFeedback',
    'check_pid_stable',
    'closed_loop_poles',
    'controllability_matrix',
    'controllability_rank',
    'design_pd',
    'design_pid',
    'discrete_reference_gain',
    'error_transfer_functions',
    'explicit_hurwitz',
    'flexible_joint_char_poly',
    'flexible_joint_frequency',
    'flexible_joint_ss',
    'is_asymptotically_stable',
    'is_hurwitz',
    'is_lyapunov_stable',
    'lyapunov',
    'natural_frequency_damping',
    'normalize_tf',
    'observability_matrix',
    'observability_rank',
    'observer_gain',
    'p_char',
    'pd_char',
    'pd_on_load_char',
    'pd_on_motor_char',
    'pid_char',
    'pid_stability_bound',
    'place_poles',
    'place_poles_discrete',
    'reference_gain',
    'routh_array',
    'routh_hurwitz',
    'sampled_pid_loop',
    'second_order_from_poles',
    'spectral_radius',
    'steady_state_error',
    'transfer_function',
    'zoh_discretize',
]

_ON_FIRST_USE = ('multivariable', 'network', 'dynamical')


def _public(module: object) -> list[str]:
    """A module's public names: its ``__all__``, else what it defines without a leading _."""
    names = getattr(module, '__all__', None)
    if names is not None:
        return list(names)
    return [name for name, value in vars(module).items() if not name.startswith('_') and
            getattr(value, '__module__', None) == getattr(module, '__name__', None)]


def __getattr__(name: str) -> object:
    """The public names of the modules loaded on first use (PEP 562)."""
    import importlib
    for part in _ON_FIRST_USE:
        module = importlib.import_module(f'{__name__}.{part}')
        if name in _public(module):
            return getattr(module, name)
    raise AttributeError(f'module {__name__!r} has no attribute {name!r}')


def __dir__() -> list[str]:
    import importlib
    return sorted(set(__all__) | {n for part in _ON_FIRST_USE for n in _public(
        importlib.import_module(f'{__name__}.{part}'))})
