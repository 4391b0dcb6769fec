"""The random numbers of the kernel's netem, so a seeded fault hits the same frames everywhere.

Linux's netem qdisc draws its loss and duplication events from ``prandom_u32_state``, a
combined Tausworthe generator (L'Ecuyer's LFSR113), seeded with ``prandom_seed_state`` from the
qdisc's ``TCA_NETEM_PRNG_SEED`` (kernel ≥ 6.11): an event happens when its probability, as a
u32, is ≥ the draw. :class:`NetemRandom` is that generator, so the fault model
(:mod:`abs_link.faults`) and a netem qdisc given the same seed and probability decide every
frame alike. The bus tests hold it to the sandbox kernel's netem frame by frame.

Every fault of the model has one generator; it draws once per frame the fault looks at (and
the random bits and payloads of ``corrupt`` and ``babble`` come from it too), so a fault's
pattern depends only on its seed and on the frames that reach it.
"""

from __future__ import annotations

_U32 = 0xFFFFFFFF


def probability_u32(rate: float) -> int:
    """A probability within (0, 1] as netem takes it: a u32 compared with each draw.

    Notes
    -----
    Scaling and overflow: ``rate · (2³² − 1)``, truncated; 1.0 gives ``2³² − 1``, which every
    draw is ≤ (an event every time).
    """
    return min(_U32, int(rate * _U32))


def _seeded(value: int, minimum: int) -> int:
    # Each component's state must not be below its minimum (its low bits would stay zero).
    return value + minimum if value < minimum else value


class NetemRandom:
    """``prandom_u32_state`` seeded by ``prandom_seed_state(seed)`` (module docstring).

    Parameters
    ----------
    seed : int within [0, 2⁶⁴)
    """

    __slots__ = ("_s1", "_s2", "_s3", "_s4")

    def __init__(self, seed: int) -> None:
        folded = ((seed >> 32) ^ (seed << 10) ^ seed) & _U32
        self._s1 = _seeded(folded, 2)
        self._s2 = _seeded(folded, 8)
        self._s3 = _seeded(folded, 16)
        self._s4 = _seeded(folded, 128)

    def next_u32(self) -> int:
        """The next draw, within [0, 2³²)."""
        s1, s2, s3, s4 = self._s1, self._s2, self._s3, self._s4
        s1 = (((s1 & 0xFFFFFFFE) << 18) & _U32) ^ ((((s1 << 6) & _U32) ^ s1) >> 13)
        s2 = (((s2 & 0xFFFFFFF8) << 2) & _U32) ^ ((((s2 << 2) & _U32) ^ s2) >> 27)
        s3 = (((s3 & 0xFFFFFFF0) << 7) & _U32) ^ ((((s3 << 13) & _U32) ^ s3) >> 21)
        s4 = (((s4 & 0xFFFFFF80) << 13) & _U32) ^ ((((s4 << 3) & _U32) ^ s4) >> 12)
        self._s1, self._s2, self._s3, self._s4 = s1, s2, s3, s4
        return s1 ^ s2 ^ s3 ^ s4

    def event(self, probability: int) -> bool:
        """One draw: True when ``probability`` (a u32, :func:`probability_u32`) is ≥ it."""
        return probability >= self.next_u32()

    def below(self, bound: int) -> int:
        """A draw within [0, bound) (for bit positions and payloads; bound ≤ 2³²)."""
        return self.next_u32() % bound
