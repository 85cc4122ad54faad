"""Contact geometry and contact states of a State, in one place for every caller: the
overlaps of the listed pairs and of the base, the force-carrying contacts per disk, the
Coulomb-limit test and the unbalanced-force ratio.

Room: NumPy functions of a :class:`~diskpile.state.State` or of contact arrays; imports
only ``state``. The engine's kernels have their own per-contact arithmetic
(:mod:`diskpile.native.contact`); everything measured after a run uses this module.
"""

from __future__ import annotations

import numpy as np

from .state import State

#: a contact slides (is at the Coulomb limit) when |ft| >= SLIDING mu fn: within 0.1 % of
#: the cap, which the engine's tangential spring reaches only up to its rounding and a
#: foreign engine's dump up to its printed digits
SLIDING = 1.0 - 1e-3


def at_coulomb_limit(fn, ft, mu) -> np.ndarray:
    """Boolean mask of contacts carrying a normal force ``fn`` [N] > 0 with a tangential
    force ``ft`` [N] at the Coulomb cap ``mu`` fn (``mu`` [-] a number or per contact)
    within :data:`SLIDING`."""
    fn = np.asarray(fn)
    return (fn > 0) & (np.abs(ft) >= SLIDING * np.asarray(mu) * fn)


def overlaps(state: State) -> tuple[np.ndarray, np.ndarray]:
    """Overlaps [m] of the listed pairs (P,) and of each disk with the base (N,) (0 where
    apart)."""
    nb = state.neighbors
    assert nb is not None                       # a stepped State has its list
    i, j = nb.pairs[:, 0], nb.pairs[:, 1]
    d = state.pos[j] + nb.shift * state.box.periods - state.pos[i]
    delta = np.maximum(state.radius[i] + state.radius[j] - np.hypot(d[:, 0], d[:, 1]), 0.0)
    if state.box.has_base:
        base = np.maximum(state.radius - state.pos[:, 1], 0.0)
    else:
        base = np.zeros(state.n)
    return delta, base


def contacts_per_disk(state: State) -> np.ndarray:
    """(N,) number of force-carrying contacts (fn > 0) of each disk, base included."""
    c = state.contacts
    assert c is not None and state.neighbors is not None    # a stepped State has both
    pairs = state.neighbors.pairs[c.fn > 0]
    return np.bincount(pairs.ravel(), minlength=state.n) + (c.fn_base > 0)


def contact_force_magnitudes(state: State) -> np.ndarray:
    """|f| [N] of every force-carrying contact (fn > 0), the pairs' then the base's."""
    c = state.contacts
    assert c is not None                        # a stepped State has its forces
    return np.concatenate([np.hypot(c.fn, c.ft)[c.fn > 0],
                           np.hypot(c.fn_base, c.ft_base)[c.fn_base > 0]])


def unbalanced(state: State, disks: np.ndarray | None = None) -> float:
    """Mean |net force| over ``disks`` (a boolean (N,) mask, default all) divided by the
    mean |contact force| of the force-carrying contacts [-]; NaN without such disks or
    contacts."""
    fmag = contact_force_magnitudes(state)
    net = np.hypot(state.force[:, 0], state.force[:, 1])
    if disks is not None:
        net = net[disks]
    if not net.size or not fmag.size or not np.mean(fmag) > 0:
        return float("nan")
    return float(np.mean(net) / np.mean(fmag))
