"""A large patch's residual check with its two yarn families evaluated at once.

The joint Newton's check R(z, p, held) (woven_nlp.patch_newton) is nearly all
yarn Functions, one mapped Function per family, and the families are independent
until the border rows read both. So the check is split in two stages:

    stage 1:  (∇_b𝓛, e) of the warps  ‖  (∇_b𝓛, e) of the wefts     (two threads)
    stage 2:  the border rows, R and its norms from both              (this thread)

each stage a Function evaluated on fixed arrays (newton_steps.bound): the warps
here, the wefts on one helper thread shared by the process (CasADi's numeric
evaluation releases Python's lock). Every value is the one-Function check's, bit
for bit: the same Functions on the same numbers. A forked child starts its own
helper (the parent's thread does not exist there).
"""

from __future__ import annotations

import os
import threading
from concurrent.futures import ThreadPoolExecutor

import casadi as ca
import numpy as np

from .newton_steps import bound

_HELPER: list = []
_LOCK = threading.Lock()


def _helper() -> ThreadPoolExecutor:
    with _LOCK:
        if not _HELPER:
            _HELPER.append(ThreadPoolExecutor(1, thread_name_prefix="woven_nlp-yarns"))
        return _HELPER[0]


def _forget_helper():
    _HELPER.clear()  # its thread is the parent's; a new one starts on first use
    global _LOCK
    _LOCK = threading.Lock()


if hasattr(os, "register_at_fork"):
    os.register_at_fork(after_in_child=_forget_helper)


class TwoStageCheck:
    """``rows`` ∘ (``warps``, ``wefts``) on the arrays ``args`` = (z, p, held):
    ``warps`` and ``wefts`` are Functions of (z, p), ``rows`` of (z, p, held, their
    outputs...); ``outputs`` are the arrays ``rows`` writes. Calling it evaluates."""

    def __init__(self, warps: ca.Function, wefts: ca.Function, rows: ca.Function,
                 args: list[np.ndarray]):
        # every buffer and output array kept (newton_steps.bound)
        self._stages = [bound(f, args[:2]) for f in (warps, wefts)]
        inner = [a for _, _, outs in self._stages for a in outs]
        self._rows = bound(rows, list(args) + inner)
        self.outputs = self._rows[2]

    def __call__(self):
        later = _helper().submit(self._stages[1][1])
        self._stages[0][1]()
        later.result()
        self._rows[1]()
