"""Per-object exploration options of the reference controllers, chosen on the tuning tasks.

The four laws are generic: :meth:`~baselines.controllers.base.ShapeServoController.from_env` builds them from
the env's feature dimension, control period, velocity limits and success tolerance. What is not generic is how
the Jacobian ``J(0)`` is best measured at the start (Algorithm 1 line 2), because the objects answer a stroke
of the grippers differently. Like rl-zoo3's hyperparameter files per env id, :data:`OBJECT_DEFAULTS` gives an
object the exploration options chosen for it on the tuning tasks (seeds 2000+, never the reporting ones), the
same for the four controllers:

* ``ElasticCable``: ``jacobian_prior = True``: ``J(0)`` is the cable's prior
  (:mod:`baselines.controllers.jacobian_priors`: the mean quasi-static Jacobian at the start of the tuning tasks
  2000-2047, measured offline), and the policy does not explore. No stroke pattern measures the cable's ``J(0)``
  near its quasi-static Jacobian (a median relative error of 0.84-0.99, noise-free features included: the bowed,
  table-friction cable answers a 6 mm stroke unlike a 1 mm probe), while the prior is nearer each task's own
  (0.59). ``exploration_fit = "jumps"`` stays for ``jacobian_prior=False``: the bowed cable can snap through to
  its other side during the differential strokes (the centroid feature jumps by 0.02-0.1 within a step); the
  global fit reads that jump as the response to the strokes, the jump-aware fit takes it as a level shift.
* ``NHBeam``: ``jacobian_prior = True``, for the same reason (the beam's prior is 0.67 of the quasi-static
  Jacobian's size from each task's own, and in closed loop it holds more tasks than the exploration's ``J(0)``).
* ``LinearSponge``: ``jacobian_prior = True``. The prior was first tried before LKF started from the prior's own
  covariance, and then lost on LKF; with that covariance it holds more tasks for all four laws on the tuning
  tasks 2048-2191 in all three conditions (114 fixed / 46 broken), and it saves the sponge's 6 s exploration.
  ``exploration_pause = 6`` (0.2 s of rest after each stroke) stays for ``jacobian_prior=False``: the sponge is
  slow, it has not followed a stroke when the next one starts, so without the rest the fit of ``J(0)`` reads a
  lagging response.
* ``PlasticFolder``: ``jacobian_prior = True``, chosen the same way (77 fixed / 36 broken on those tasks).
* ``RigidBox``: ``exploration_steps = 2`` (4 mm strokes instead of 6 mm). The box cannot deform, so a
  differential stroke only strains the two grasps; a shorter one strains them less.

``from_env(env)`` applies the entry of ``env.unwrapped.object_name`` under any option passed explicitly;
``from_env(env, object_defaults=False)`` builds the generic defaults. An object without an entry (or an env
without ``object_name``) gets the generic defaults.

Only exploration options (and ``jacobian_prior``, which replaces the exploration) may be in the table: they shape
the estimate's start, ``J(0)`` (and with the prior LKF's ``P(0)``, the prior's measured spread) and nothing after
it, so the laws, their hold
band, stall and return rules and output stage are the same on every object, and the oracles of
:mod:`baselines.controllers.oracles`, which do not explore, are untouched. ``docs/design_notes.md``
("Exploration per object") has the measurements: ``shapeservo tune --seeds 96 --generic --kwargs ...`` per
candidate on the tuning tasks 2000-2095, chosen on 2000-2047, checked on 2048-2095 and then on 2096-2191
(``--first-seed 96``) before any reporting task was run with them; the cable's fit in "A jump-aware exploration
fit for the cable", chosen the same way on the cable's tuning tasks; the prior of the cable and the beam in "A prior
Jacobian for J(0)": the prior measured on 2000-2047, chosen per object on 2048-2095, checked on 2096-2191 and on
the hard goals and the reflection-aware features before any reporting task was run with it; the sponge's and the
folder's prior in "The prior ``J(0)`` for the sponge and the folder, with LKF's covariance", chosen the same way on
2048-2191.
"""

from __future__ import annotations

from collections.abc import Mapping
from types import MappingProxyType
from typing import Any

__all__ = ["EXPLORATION_OPTIONS", "OBJECT_DEFAULTS", "object_defaults"]

#: Options an entry of :data:`OBJECT_DEFAULTS` may set: the exploration's, nothing the law reads afterwards.
EXPLORATION_OPTIONS = frozenset(
    {"exploration_steps", "exploration_pause", "exploration_amplitude", "exploration_fit", "jacobian_prior"}
)


def _frozen(table: dict[str, dict[str, Any]]) -> Mapping[str, Mapping[str, Any]]:
    """``table`` read-only, after checking that every entry sets exploration options only."""
    for obj, opts in table.items():
        extra = set(opts) - EXPLORATION_OPTIONS
        if extra:
            raise ValueError(f"OBJECT_DEFAULTS[{obj!r}] sets {sorted(extra)}, not exploration options")
    return MappingProxyType({obj: MappingProxyType(dict(opts)) for obj, opts in table.items()})


#: Object name -> exploration options of every reference controller on it (read-only). See the module docstring.
OBJECT_DEFAULTS: Mapping[str, Mapping[str, Any]] = _frozen(
    {
        "ElasticCable": {"exploration_fit": "jumps", "jacobian_prior": True},
        "LinearSponge": {"exploration_pause": 6, "jacobian_prior": True},
        "PlasticFolder": {"jacobian_prior": True},
        "NHBeam": {"jacobian_prior": True},
        "RigidBox": {"exploration_steps": 2},
    }
)


def object_defaults(object_name: str | None) -> dict[str, Any]:
    """The exploration options of the reference controllers on ``object_name`` (a new dict; {} for none)."""
    if object_name is None:
        return {}
    return dict(OBJECT_DEFAULTS.get(object_name, {}))
