"""
Euler buckling of a compressed bar (left out by the thesis, §4.4 body 2).

P_cr = pi^2 E I / (K L)^2, I the smallest second moment of the section, K the effective length
factor of the end conditions: 2 clamped-free (sway), 1 pinned-pinned, 0.7 clamped-pinned,
0.5 clamped-clamped. The check is P <= P_cr / Fs.

Body 2 (upper arm) is clamped at O2 by its locked motor and pinned at O3; when it bends, O3
moves across it and the parallelogram follows freely (body 6 turns about C), so the top end
sways: K = 2. Body 6 (coupler) is pinned at both ends with its ends held: K = 1.
"""

import math


def euler_critical_load_n(youngs_modulus_pa, second_moment_m4, length_m, k_factor):
    for name, v in (('youngs_modulus_pa', youngs_modulus_pa),
                    ('second_moment_m4', second_moment_m4), ('length_m', length_m),
                    ('k_factor', k_factor)):
        if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0.0):
            raise ValueError(f'{name}: must be a finite number > 0, got {v!r}')
    return math.pi ** 2 * youngs_modulus_pa * second_moment_m4 / (k_factor * length_m) ** 2


def buckling_utilisation(compression_n, section, length_m, youngs_modulus_pa, k_factor,
                         safety_factor):
    """Fs * P / P_cr (<= 1 passes); 0 for a bar not in compression."""
    if compression_n <= 0.0:
        return 0.0
    p_cr = euler_critical_load_n(youngs_modulus_pa, section.second_moment_m4, length_m,
                                 k_factor)
    return safety_factor * compression_n / p_cr
