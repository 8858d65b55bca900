"""Motor noise: stride-to-stride variability of the leg parameters (ROS-free).

Each perturbed leg parameter (k [N/m], alpha [rad], beta [rad], l0 [m]) of each leg gets its
own zero-mean Gaussian sequence e_j, indexed by that leg's step count j (one touchdown per leg
per stride, so j counts strides). The walker uses ``nominal + e_j`` for the leg's whole step:
the values are drawn when the leg lifts off (it is in swing, unloaded, so the change costs no
energy) and hold through its next touchdown, stance and takeoff. Three processes:

- ``white``: independent draws, standard deviation sigma.
- ``ar1``: e_{j+1} = phi e_j + sqrt(1 - phi^2) sigma w_j with phi = exp(-1 / L), L the
  correlation length in strides (the autocorrelation at lag n is phi^n = exp(-n / L)); the
  first value is drawn from the stationary distribution N(0, sigma^2).
- ``fgn``: fractional Gaussian noise with Hurst exponent H in (0, 1) (H = 0.5: white; H > 0.5:
  long-range correlated, autocovariance ~ H (2H - 1) sigma^2 n^(2H - 2)), exact, by the
  Davies–Harte (circulant embedding) method: the autocovariance
  gamma(n) = sigma^2 / 2 (|n + 1|^2H - 2 |n|^2H + |n - 1|^2H) of n = 0..N is embedded in a
  circulant matrix of size 2N whose eigenvalues (an FFT) are non-negative for fGn, and
  one complex Gaussian vector scaled by their square roots gives the sequence. A sequence
  is generated for a horizon of N steps up front (``horizon``); past it a new, independent
  block of the same length starts.

Seeds: every stream (leg, parameter) comes from ``numpy.random.SeedSequence(seed)`` spawned
in a fixed order, so a seed fixes every value. :func:`walker_seed` derives the seed of walker
``i`` of an ensemble from (ensemble seed, i); that integer alone reproduces the walk (e.g. in
the simulator node).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field

import numpy as np

#: Parameters that can be perturbed, and the unit of their standard deviation at this API.
NOISE_PARAMETERS: dict[str, str] = {"k": "N/m", "alpha": "rad", "beta": "rad", "l0": "m"}
KINDS = ("white", "ar1", "fgn")
#: steps generated per fGn block
DEFAULT_HORIZON = 4096


class NoiseError(ValueError):
    """A bad noise setting; ``parameter`` names it."""

    def __init__(self, parameter: str, message: str) -> None:
        super().__init__(message)
        self.parameter = parameter


@dataclass(frozen=True)
class NoiseSpec:
    """What noise to apply (SI units, angles in rad).

    ``sigma``: standard deviation per parameter name in :data:`NOISE_PARAMETERS`
    (e.g. ``{"k": 200.0, "alpha": math.radians(0.2)}``); missing names are not perturbed.
    ``kind``: "white", "ar1" (with ``corr_length`` L in strides, > 0) or "fgn" (with
    ``hurst`` H in (0, 1)). ``legs``: which legs are perturbed (1 = right, 2 = left).
    """

    sigma: Mapping[str, float] = field(default_factory=dict)
    kind: str = "white"
    corr_length: float = 0.0
    hurst: float = 0.5
    legs: tuple[int, ...] = (1, 2)
    horizon: int = DEFAULT_HORIZON

    def __post_init__(self) -> None:
        for name, value in self.sigma.items():
            if name not in NOISE_PARAMETERS:
                raise NoiseError("noise", f"noise parameter {name!r} is unknown: must be one "
                                          f"of {', '.join(NOISE_PARAMETERS)}")
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value >= 0):
                raise NoiseError(name, f"noise {name} = {value!r} is out of range: must be a "
                                       f"finite number >= 0 ({NOISE_PARAMETERS[name]})")
        if self.kind not in KINDS:
            raise NoiseError("kind", f"noise kind = {self.kind!r} is unknown: must be one of "
                                     f"{', '.join(KINDS)}")
        if self.kind == "ar1" and not (math.isfinite(self.corr_length)
                                       and self.corr_length > 0):
            raise NoiseError("corr_length", f"corr_length = {self.corr_length!r} is out of "
                                            "range: must be a finite number > 0 (strides)")
        if self.kind == "fgn" and not 0.0 < self.hurst < 1.0:
            raise NoiseError("hurst", f"hurst = {self.hurst!r} is out of range: must be in "
                                      "(0, 1)")
        if not self.legs or any(leg not in (1, 2) for leg in self.legs):
            raise NoiseError("legs", f"legs = {self.legs!r}: must be a non-empty subset of "
                                     "(1, 2)")
        if int(self.horizon) < 2:
            raise NoiseError("horizon", f"horizon = {self.horizon!r}: must be >= 2 steps")

    @property
    def active(self) -> bool:
        """True when any parameter has a non-zero standard deviation."""
        return any(v > 0 for v in self.sigma.values())


def walker_seed(seed: int, index: int) -> int:
    """The seed of walker ``index`` of an ensemble with seed ``seed`` (a 63-bit integer from
    ``SeedSequence(seed, spawn_key=(index,))``): independent streams per walker, the same
    whatever runs them (serial, processes, Dask) and reproducible from the integer alone."""
    state = np.random.SeedSequence(int(seed), spawn_key=(int(index),)).generate_state(2)
    return int((int(state[0]) << 31 ^ int(state[1])) & ((1 << 63) - 1))


def fgn_davies_harte(n: int, hurst: float, rng: np.random.Generator) -> np.ndarray:
    """``n`` samples of unit-variance fractional Gaussian noise with Hurst exponent
    ``hurst`` (Davies & Harte 1987; exact in distribution)."""
    if n < 1:
        return np.empty(0)
    lags = np.arange(n + 1, dtype=float)
    two_h = 2.0 * hurst
    gamma = 0.5 * (np.abs(lags + 1) ** two_h - 2.0 * lags ** two_h + np.abs(lags - 1) ** two_h)
    row = np.concatenate([gamma, gamma[-2:0:-1]])  # first row of the 2n circulant
    eig = np.fft.fft(row).real
    if eig.min() < -1e-9 * eig.max():  # never for fGn; guards the maths
        raise ArithmeticError("circulant embedding is not non-negative definite")
    eig = np.clip(eig, 0.0, None)
    m = row.size
    w = rng.standard_normal(m) + 1j * rng.standard_normal(m)
    x = np.fft.fft(np.sqrt(eig / m) * w)
    return x.real[:n]


class _Stream:
    """One zero-mean Gaussian sequence of standard deviation sigma (see module doc)."""

    def __init__(self, spec: NoiseSpec, sigma: float, seq: np.random.SeedSequence) -> None:
        self.spec, self.sigma = spec, float(sigma)
        self.rng = np.random.default_rng(seq)
        self.j = 0
        self._block = np.empty(0)
        self._last = 0.0

    def next(self) -> float:
        spec = self.spec
        if spec.kind == "white":
            value = self.sigma * float(self.rng.standard_normal())
        elif spec.kind == "ar1":
            w = float(self.rng.standard_normal())
            if self.j == 0:
                value = self.sigma * w
            else:
                phi = math.exp(-1.0 / spec.corr_length)
                value = phi * self._last + math.sqrt(1.0 - phi * phi) * self.sigma * w
        else:
            i = self.j % spec.horizon
            if i == 0:
                self._block = fgn_davies_harte(spec.horizon, spec.hurst, self.rng)
            value = self.sigma * float(self._block[i])
        self._last = value
        self.j += 1
        return value


class LegNoise:
    """The noise process of one walker: ``LegNoise(spec, seed)``.

    ``draw(leg)`` returns that leg's next perturbation ``{"k": dk_i, ...}`` (SI, rad), one
    call per step of the leg; ``perturb(nominal, leg, current)`` returns ``current``
    (:class:`~bslip_ros.model.WalkerParams`) with leg ``leg``'s parameters set to the
    nominal ones plus a new draw (the other leg untouched). Deterministic for a seed: each
    (leg, parameter) stream has its own generator spawned from ``SeedSequence(seed)`` in the
    order legs (1, 2) x parameters (k, alpha, beta, l0), so adding a parameter to the spec
    does not change the others' values.
    """

    def __init__(self, spec: NoiseSpec, seed: int = 0) -> None:
        self.spec = spec
        self.seed = int(seed)
        children = np.random.SeedSequence(self.seed).spawn(2 * len(NOISE_PARAMETERS))
        self._streams: dict[tuple[int, str], _Stream] = {}
        for li, leg in enumerate((1, 2)):
            for pi, name in enumerate(NOISE_PARAMETERS):
                sigma = spec.sigma.get(name, 0.0)
                if leg in spec.legs and sigma > 0:
                    self._streams[(leg, name)] = _Stream(
                        spec, sigma, children[li * len(NOISE_PARAMETERS) + pi])

    def draw(self, leg: int) -> dict[str, float]:
        """Leg ``leg``'s next perturbation per parameter (SI, rad; absent = 0)."""
        return {name: stream.next() for (lg, name), stream in self._streams.items()
                if lg == leg}

    def sequence(self, leg: int, name: str, n: int) -> np.ndarray:
        """The next ``n`` values of one stream (for analysis and tests)."""
        stream = self._streams.get((leg, name))
        if stream is None:
            return np.zeros(n)
        return np.array([stream.next() for _ in range(n)])

    def apply(self, walker, leg: int, nominal) -> None:
        """The hook for a stepping loop (:class:`~bslip_ros.model.Walker`): give leg ``leg``
        its next draw, ``walker.params = perturb(nominal, leg, walker.params)``. Call it for
        leg 2 when a walk starts at a section (SS on leg 1, leg 2 in swing) and for leg s
        right after each takeoff of leg s (the leg is then in swing: no energy changes)."""
        walker.params = self.perturb(nominal, leg, walker.params)

    def perturb(self, nominal, leg: int, current=None):
        """``current`` (default ``nominal``) with leg ``leg``'s k, alpha, beta, l0 set to
        ``nominal``'s plus a new draw. Raises ParameterError if a draw leaves the valid range
        (e.g. k <= 0: the noise is too large)."""
        current = nominal if current is None else current
        delta = self.draw(leg)
        if not delta:
            return current
        i = leg - 1
        changes = {}
        for name, field_name in (("k", "k"), ("alpha", "alpha"), ("beta", "beta"),
                                 ("l0", "l0")):
            if name in delta:
                changes[f"{field_name}{leg}"] = getattr(nominal, name)[i] + delta[name]
        return current.replace(**changes)


def parse_noise(text: str) -> dict[str, float]:
    """``"k:200,alpha:0.2"`` -> {"k": 200.0, "alpha": 0.2} (the CLI's units: N/m, deg, deg,
    m). Raises NoiseError naming the bad item."""
    out: dict[str, float] = {}
    if not text.strip():
        return out
    for item in text.split(","):
        name, sep, value = item.partition(":")
        name = name.strip()
        if not sep or name not in NOISE_PARAMETERS:
            raise NoiseError("noise", f"--noise item {item!r} is not NAME:STD with NAME one of "
                                      f"{', '.join(NOISE_PARAMETERS)}")
        try:
            out[name] = float(value)
        except ValueError:
            raise NoiseError("noise", f"--noise item {item!r}: {value!r} is not a number"
                             ) from None
    return out


def sigma_to_si(cli_sigma: Mapping[str, float]) -> dict[str, float]:
    """CLI units (N/m, deg, deg, m) -> SI/rad."""
    return {name: (math.radians(v) if name in ("alpha", "beta") else float(v))
            for name, v in cli_sigma.items()}
