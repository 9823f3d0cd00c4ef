"""The paper's four terms of an Evaluation by the paper's names (f1, f21, f22, f2, f3, f4),
so tests can compare them with the oracle in tests/reference.py, which uses those names."""

from __future__ import annotations

import numpy as np

import jaxpath

NAMES = {"f1": "collision", "f2": "clearance", "f3": "turning", "f4": "length"}


class PaperView:
    """Attribute access ``e.f1`` .. ``e.f4``, ``e.f21``, ``e.f22`` on an Evaluation; every
    other attribute is the Evaluation's own."""

    def __init__(self, ev: jaxpath.Evaluation):
        self.ev = ev

    def __getattr__(self, name: str):
        if name in NAMES:
            return self.ev.term(NAMES[name])
        if name in ("f21", "f22"):
            return self.ev.parts[name]
        return getattr(self.ev, name)


def evaluate(*args) -> PaperView:
    """:func:`jaxpath.evaluate`, seen through :class:`PaperView`."""
    return PaperView(jaxpath.evaluate(*args))


def as_np(e) -> dict[str, np.ndarray]:
    """The paper's terms and the evaluation's per-path arrays, each leading with N."""
    e = e if isinstance(e, PaperView) else PaperView(e)
    keys = ("f1", "f21", "f22", "f2", "f3", "f4", "cost", "normalised", "feasible",
            "sample_cost", "curve")
    return {k: np.asarray(getattr(e, k)) for k in keys}
