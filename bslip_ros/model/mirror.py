"""Leg-swap mirror symmetry (docs/model.md, "Stability").

Reflecting the world in the vertical x-z plane (y -> -y) and swapping the legs maps a walk of
one walker onto a walk of its mirror image: the walker with the legs exchanged and the
azimuths negated (k1' = k2, α1' = α2, l01' = l02, β1' = -β2 and vice versa). For docs/model.md's
difference parameters this is (Δk, Δα, Δβ, Δl0) -> (-Δk, -Δα, -Δβ, -Δl0) at fixed β0. The
mirror image's Poincaré section (SS on its leg 1) is the reflection of the original's
mid-stride section (SS on leg 2, after the takeoff of leg 1), so the two periodic gaits have
conjugate reduced maps (the same eigenvalues) and opposite heading changes.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from .coords import state_to_xc
from .params import WalkerParams
from .policies import BO
from .walker import Walker


def mirrored(params: WalkerParams) -> WalkerParams:
    """The mirror-image walker: legs exchanged, azimuths negated (same energy)."""
    return params.replace(k1=params.k2, k2=params.k1, l01=params.l02, l02=params.l01,
                          alpha1=params.alpha2, alpha2=params.alpha1,
                          beta1=-params.beta2, beta2=-params.beta1)


def mirror_section(params: WalkerParams, xc: Sequence[float]) -> np.ndarray | None:
    """x_c of the mirror-image walker whose walk is the reflection of ``params``' BO walk
    from ``xc``: run half a stride (to the takeoff of leg 1) and reflect. None if that half
    stride fails."""
    try:
        walker = Walker.from_xc(params, xc)
    except ValueError:
        return None
    for _ in range(2):
        if walker.step(BO()).failure is not None:
            return None
    (leg,) = walker.feet
    y = walker.y.copy()
    foot = walker.feet[leg].copy()
    y[1], y[4], foot[1] = -y[1], -y[4], -foot[1]
    return state_to_xc(y, foot)

