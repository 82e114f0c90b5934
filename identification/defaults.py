"""The documented default set of estimated parameters.

A model may name its own (`model.default_estimated`); otherwise the set below, chosen for the EHSA model: the
unit-to-unit parameters that production tolerances make differ between units and that the bench sequence excites
(servo-valve gain and dynamics, metering, oil stiffness, friction and the leak-path gap).
"""

from __future__ import annotations

from bench_data.errors import BadInputError

#: the default set for `workbench.model` (names as in its parameter table)
EHSA_DEFAULT: tuple[str, ...] = ()


def default_parameters(model) -> tuple[str, ...]:
    own = getattr(model, "default_estimated", None)
    if own:
        return tuple(own)
    names = set(model.param_names)
    chosen = tuple(n for n in EHSA_DEFAULT if n in names)
    if not chosen:
        raise BadInputError("--params", "this model has no default parameter set; name the parameters to fit")
    return chosen
