"""The batched forms of the laws by name, and one way to build them from a law's mapping.

``tune`` and ``sweep`` evaluate a law on N robots at once through its batched form: the paper's
laws in laws/paper_batch.py, backstepping_ct and adaptive_ct in laws/nonholonomic_batch.py
(point_ct has none). ``batch_law`` builds one from a ``make_law`` mapping, every robot with the
mapping's values except where ``per_robot`` gives one value per robot.
"""

from __future__ import annotations

import numpy as np

from wmr_controller.common.errors import ConfigError
from wmr_controller.common.numbers import per_axis
from wmr_controller.laws import nonholonomic_batch, paper_batch
from wmr_controller.laws.registry import LAW_TYPES

BATCH_FORMS = {**paper_batch.BATCH_FORMS, **nonholonomic_batch.BATCH_FORMS}


def batch_form(kind: str):
    """The batch class of a law name, or None when the law has no batched form."""
    return BATCH_FORMS.get(kind)


def batch_law_names() -> str:
    """The laws with a batched form, for messages."""
    return ", ".join(k for k in LAW_TYPES if k in BATCH_FORMS)


def batch_law(spec: dict, model, robots: int, per_robot: dict | None = None):
    """The batched form of the law of ``spec`` (a ``make_law`` mapping) for ``robots`` robots
    with the controller ``model`` (scalar or ``batch_model``): the gains of ``per_robot``
    (kp, kv, ki: (N, 3)) and its settings ((N,) each) per robot, the rest from ``spec``."""
    kind = spec.get("type")
    cls = batch_form(kind)
    if cls is None:
        raise ConfigError(
            f"controller.type: {kind!r} has no batch form (laws with one: {batch_law_names()})"
        )
    per_robot = per_robot or {}
    period = spec.get("sample_period")
    if kind in paper_batch.BATCH_FORMS:

        def gains(term):
            if term in per_robot:
                return per_robot[term]
            return np.tile(per_axis(spec.get(term, 0.0), f"controller.{term}"), (robots, 1))

        return paper_batch.make_batch_law(
            kind, model, gains("kp"), gains("kv"), gains("ki") if cls.uses_ki else None, period,
            spec.get("integral_limit"),
        )  # fmt: skip
    settings = {s.name: per_robot.get(s.name, spec.get(s.name, s.default_value))
                for s in cls.law_class.settings}  # fmt: skip
    return cls(model, period, robots, **settings)
