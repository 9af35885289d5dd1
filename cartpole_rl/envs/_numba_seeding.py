"""numpy's ``SeedSequence`` -> ``PCG64`` -> ``random()`` in compiled code, bit for bit.

Making a seeded numpy generator costs ~15 us, and an evaluation of ``n`` episodes makes one per
episode for its start state (``env.reset(seed=s)``) and one per episode for a perturbation's
physics draw: on 10,000 episodes more than half a second, several times the simulation. These
functions give the same doubles as ``np.random.Generator(np.random.PCG64(SeedSequence(
entropy))).random()`` for many entropies in one call (numpy's algorithms, which numpy keeps
stable: ``numpy/random/bit_generator.pyx`` and ``pcg64.h``); the tests compare them with numpy
itself. Imported only with numba (:mod:`cartpole_rl.envs.kernel`).
"""

import numba
import numpy as np

_M32 = np.uint64(0xFFFFFFFF)
_INIT_A, _MULT_A = np.uint64(0x43B0D7E5), np.uint64(0x931E8875)
_INIT_B, _MULT_B = np.uint64(0x8B51F9DD), np.uint64(0x58F38DED)
_MIX_L, _MIX_R = np.uint64(0xCA01F9DD), np.uint64(0x4973F715)
_SHIFT16, _SHIFT32 = np.uint64(16), np.uint64(32)
_MULT_HI, _MULT_LO = np.uint64(2549297995355413924), np.uint64(4865540595714422341)
_ONE, _SIXTY_THREE = np.uint64(1), np.uint64(63)


@numba.njit(cache=True, inline="always")
def _hashmix(value, hash_const):
    """numpy's ``hashmix`` on uint32 values held in uint64: ``(value, new hash_const)``."""
    value = (value ^ hash_const) & _M32
    hash_const = (hash_const * _MULT_A) & _M32
    value = (value * hash_const) & _M32
    return value ^ (value >> _SHIFT16), hash_const


@numba.njit(cache=True, inline="always")
def _mix(x, y):
    result = ((_MIX_L * x) - (_MIX_R * y)) & _M32
    return result ^ (result >> _SHIFT16)


@numba.njit(cache=True, inline="always")
def _mulhi(a, b):
    """The high 64 bits of the 128-bit product of two uint64."""
    a0, a1, b0, b1 = a & _M32, a >> _SHIFT32, b & _M32, b >> _SHIFT32
    p00, p01, p10, p11 = a0 * b0, a0 * b1, a1 * b0, a1 * b1
    mid = (p00 >> _SHIFT32) + (p01 & _M32) + (p10 & _M32)
    return p11 + (p01 >> _SHIFT32) + (p10 >> _SHIFT32) + (mid >> _SHIFT32)


@numba.njit(cache=True, inline="always")
def _step(hi, lo, inc_hi, inc_lo):
    """PCG64's ``state = state * MULT + inc`` (mod 2**128) on (high, low) words."""
    new_hi = _mulhi(lo, _MULT_LO) + lo * _MULT_HI + hi * _MULT_LO
    new_lo = lo * _MULT_LO
    out_lo = new_lo + inc_lo
    carry = _ONE if out_lo < new_lo else np.uint64(0)
    return new_hi + inc_hi + carry, out_lo


@numba.njit(cache=True, inline="always")
def _output(hi, lo):
    """PCG64's XSL-RR output of a state."""
    value = hi ^ lo
    rot = hi >> np.uint64(58)
    return (value >> rot) | (value << ((np.uint64(64) - rot) & _SIXTY_THREE))


@numba.njit(cache=True)
def uniforms(entropy, lengths, count):
    """``out[i, :count]``: the first ``count`` ``random()`` doubles of the generator seeded
    with ``SeedSequence(entropy[i, :lengths[i]])`` (uint32 words, numpy's coercion of the
    seed: an int below 2**32 is one word, ``[seed, salt]`` two)."""
    n = entropy.shape[0]
    out = np.empty((n, count))
    pool = np.empty(4, dtype=np.uint64)
    words = np.empty(8, dtype=np.uint64)
    for i in range(n):
        m = lengths[i]
        hash_const = _INIT_A
        for k in range(4):  # the entropy into the pool, the hash run out past it
            value = entropy[i, k] if k < m else np.uint64(0)
            pool[k], hash_const = _hashmix(value, hash_const)
        for src in range(4):
            for dst in range(4):
                if src != dst:
                    mixed, hash_const = _hashmix(pool[src], hash_const)
                    pool[dst] = _mix(pool[dst], mixed)
        for src in range(4, m):
            for dst in range(4):
                mixed, hash_const = _hashmix(entropy[i, src], hash_const)
                pool[dst] = _mix(pool[dst], mixed)
        hash_const = _INIT_B
        for k in range(8):  # generate_state(4, uint64): 8 uint32 words, little-endian pairs
            value = (pool[k % 4] ^ hash_const) & _M32
            hash_const = (hash_const * _MULT_B) & _M32
            value = (value * hash_const) & _M32
            words[k] = value ^ (value >> _SHIFT16)
        seed_hi = words[0] | (words[1] << _SHIFT32)
        seed_lo = words[2] | (words[3] << _SHIFT32)
        seq_hi = words[4] | (words[5] << _SHIFT32)
        seq_lo = words[6] | (words[7] << _SHIFT32)
        inc_hi = (seq_hi << _ONE) | (seq_lo >> _SIXTY_THREE)
        inc_lo = (seq_lo << _ONE) | _ONE
        hi, lo = _step(np.uint64(0), np.uint64(0), inc_hi, inc_lo)  # pcg64_srandom_r
        lo2 = lo + seed_lo
        hi = hi + seed_hi + (_ONE if lo2 < lo else np.uint64(0))
        hi, lo = _step(hi, lo2, inc_hi, inc_lo)
        for j in range(count):
            hi, lo = _step(hi, lo, inc_hi, inc_lo)
            out[i, j] = np.float64(_output(hi, lo) >> np.uint64(11)) * (1.0 / 9007199254740992.0)
    return out
