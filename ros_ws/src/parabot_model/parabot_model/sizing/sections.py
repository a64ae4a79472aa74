"""
Hollow tube sections: area, second moment, shear and torsion factors, mass per length.

Thesis §4.4–4.6: body 3 is a round tube (outer diameter D, inner d); bodies 2, 5, 6 are square
tubes (outer side a, inner side b). Formulas are the textbook ones (Timoshenko, Roark), each
checked by hand in test_sizing_sections.py:

- round:  A = pi (D^2 - d^2) / 4,  I = pi (D^4 - d^4) / 64,  c = D / 2,
          J = pi (D^4 - d^4) / 32 (torsion constant = polar moment).
- square: A = a^2 - b^2,  I = (a^4 - b^4) / 12 (axis parallel to a side),  c = a / 2,
          J = t (a - t)^3 with t = (a - b) / 2 (Bredt, thin wall, mid-line square).

Transverse shear: tau_max = V Q / (I w) at the neutral axis, with Q the first moment of the half
section and w the wall width cut there; written tau_max = k V / A with
  round:  k = (4/3) (R^2 + R r + r^2) / (R^2 + r^2)   (4/3 solid, 2 thin-walled)
  square: k = A (a^3 - b^3) / (8 I (a - b))           (3/2 solid).
"""

from dataclasses import dataclass
import math

import numpy as np


class _Tube:
    """
    What every tube section derives from its outer and inner size.

    A subclass names its two size fields in ``sizes`` (outer, inner; metres).
    """

    kind = ''
    sizes = ('', '')

    def __post_init__(self):
        _check_dims(self.outer_m, self.inner_m, *self.sizes)

    @property
    def outer_m(self):
        return getattr(self, self.sizes[0])

    @property
    def inner_m(self):
        return getattr(self, self.sizes[1])

    @property
    def wall_m(self):
        return 0.5 * (self.outer_m - self.inner_m)

    @property
    def outer_fibre_m(self):
        return 0.5 * self.outer_m

    def label(self):
        return f'{self.kind} {self.outer_m * 1e3:g} x {self.wall_m * 1e3:g} mm'


@dataclass(frozen=True)
class RoundTube(_Tube):
    """Round tube, outer diameter D and inner diameter d (m)."""

    outer_diameter_m: float
    inner_diameter_m: float

    kind = 'round'
    sizes = ('outer_diameter_m', 'inner_diameter_m')

    @property
    def area_m2(self):
        return 0.25 * math.pi * (self.outer_diameter_m ** 2 - self.inner_diameter_m ** 2)

    @property
    def second_moment_m4(self):
        return math.pi * (self.outer_diameter_m ** 4 - self.inner_diameter_m ** 4) / 64.0

    @property
    def torsion_constant_m4(self):
        return 2.0 * self.second_moment_m4

    @property
    def shear_factor(self):
        R, r = 0.5 * self.outer_diameter_m, 0.5 * self.inner_diameter_m
        return 4.0 / 3.0 * (R * R + R * r + r * r) / (R * R + r * r)

    def torsion_stress_pa(self, torque_nm):
        return np.abs(torque_nm) * self.outer_fibre_m / self.torsion_constant_m4

    def bending_stress_pa(self, moment_y_nm, moment_z_nm):
        """
        Largest normal stress from bending about the two transverse axes.

        A round section bends about the resultant axis.
        """
        return np.hypot(moment_y_nm, moment_z_nm) * self.outer_fibre_m / self.second_moment_m4


@dataclass(frozen=True)
class SquareTube(_Tube):
    """Square tube, outer side a and inner side b (m); sides parallel to the bending axes."""

    outer_side_m: float
    inner_side_m: float

    kind = 'square'
    sizes = ('outer_side_m', 'inner_side_m')

    @property
    def area_m2(self):
        return self.outer_side_m ** 2 - self.inner_side_m ** 2

    @property
    def second_moment_m4(self):
        return (self.outer_side_m ** 4 - self.inner_side_m ** 4) / 12.0

    @property
    def torsion_constant_m4(self):
        t = self.wall_m
        return t * (self.outer_side_m - t) ** 3

    @property
    def shear_factor(self):
        a, b = self.outer_side_m, self.inner_side_m
        return self.area_m2 * (a ** 3 - b ** 3) / (8.0 * self.second_moment_m4 * (a - b))

    def torsion_stress_pa(self, torque_nm):
        """Bredt: tau = T / (2 A_m t), A_m the area inside the wall's mid-line."""
        t = self.wall_m
        return np.abs(torque_nm) / (2.0 * (self.outer_side_m - t) ** 2 * t)

    def bending_stress_pa(self, moment_y_nm, moment_z_nm):
        """
        Largest normal stress from bending about both axes parallel to the sides.

        The largest stress is at a corner.
        """
        return ((np.abs(moment_y_nm) + np.abs(moment_z_nm)) * self.outer_fibre_m
                / self.second_moment_m4)


def _check_dims(outer, inner, outer_name, inner_name):
    for name, value in ((outer_name, outer), (inner_name, inner)):
        if isinstance(value, bool) or not isinstance(value, (int, float)) \
                or not math.isfinite(value):
            raise ValueError(f'{name}: expected a finite number, got {value!r}')
    if not outer > 0.0:
        raise ValueError(f'{outer_name}: must be > 0, got {outer!r}')
    if not 0.0 <= inner < outer:
        raise ValueError(f'{inner_name}: must satisfy 0 <= {inner_name} < {outer_name} '
                         f'({outer!r}), got {inner!r}')


def make_section(kind, outer_m, inner_m):
    """Return a tube from its kind ('round' or 'square') and outer/inner sizes (m)."""
    if kind == 'round':
        return RoundTube(outer_m, inner_m)
    if kind == 'square':
        return SquareTube(outer_m, inner_m)
    raise ValueError(f'kind: expected round or square, got {kind!r}')


def with_wall(kind, outer_m, wall_m):
    """Return a tube from its outer size and wall thickness (m), as tube catalogues list them."""
    return make_section(kind, outer_m, outer_m - 2.0 * wall_m)


def mass_per_length_kg_m(section, density_kg_m3):
    return density_kg_m3 * section.area_m2
