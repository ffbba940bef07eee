"""Target materials: one table of reflectances relative to the wooden door, with their sources.

A material's ``reflectivity(incidence)`` is its returned power at that angle of incidence,
relative to the door at normal incidence (the door is the calibration target of thesis 5.2, so
it is 1 by definition). Two angular behaviours:

* **Lambertian**: rho cos(incidence) (Lambert's cosine law).
* **Specular lobe over a diffuse floor**: rho_d cos(incidence) + rho_s exp(-tan^2(incidence) /
  m^2). A smooth surface is a set of facets with RMS slope m (Beckmann and Spizzichino 1963;
  Torrance and Sparrow 1967); a facet returns the beam to the sensor only if it faces it, so
  the backscattered lobe is the slope distribution at slope tan(incidence).

A **mixture** (the wood board and white wall junction of thesis 5.3.2) is a beam footprint that
falls on several materials: each beam returns the footprint-weighted sum of its parts'
reflectivities at that beam's own incidence.

Reflectance sources: SICK LD-LRS operating instructions (8016506/1G07/2020-11-08) section 3.4.4,
Table 3, typical remission relative to SICK's white standard: untreated wood 40 %, matte white
paper 80 %, white plaster 100 %, shiny stainless steel 120 to 150 % (at normal incidence); and
the USGS spectral library splib05a (Clark et al. 2003, USGS Open File Report 03-395), sample
GDS334, galvanized sheet metal measured off its glint: "a low reflectance of about 12 %" (near
0.8 um). The door's own remission at 792 nm is not published; varnished light wood is brighter
in the near infrared than untreated, soiled fir, and we take it as 65 % of SICK's white.

A name ``material*k`` (in a layout, say) is that material with k times its returned power: the
sensitivity of a result to one material's value.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

DOOR_REMISSION = 0.65  # of SICK's white standard; see the module docstring


@dataclass(frozen=True)
class Material:
    """Returned power relative to the door: a Lambertian part and an optional specular lobe."""

    name: str
    diffuse: float
    specular: float = 0.0  # lobe peak at normal incidence, relative to the door
    slope_rms_rad: float = 0.05  # RMS facet slope m of the lobe
    source: str = ""

    def reflectivity(self, incidence_rad: np.ndarray) -> np.ndarray:
        """Relative returned power at each beam's angle of incidence (radians from the normal)."""
        cos = np.cos(incidence_rad)
        rho = self.diffuse * np.clip(cos, 0.0, None)
        if self.specular > 0.0:
            tan2 = np.tan(np.where(cos > 0.0, incidence_rad, 0.0)) ** 2
            lobe = np.exp(-tan2 / self.slope_rms_rad**2)
            rho = rho + np.where(cos > 0.0, self.specular * lobe, 0.0)
        return rho

    def reflectivity_forward(self, cos: np.ndarray, tan: np.ndarray) -> np.ndarray:
        """``reflectivity`` of beams that all face the surface (cos > 0), from their cos and
        tan: the same values without the masks (the sensor's scan calls it at 10 Hz)."""
        rho = self.diffuse * cos
        if self.specular > 0.0:
            rho = rho + self.specular * np.exp(-tan ** 2 / self.slope_rms_rad**2)
        return rho


@dataclass(frozen=True)
class Mixture:
    """A beam footprint on several materials: (material name, footprint fraction) pairs."""

    name: str
    parts: tuple[tuple[str, float], ...]
    source: str = ""

    def reflectivity(self, incidence_rad: np.ndarray) -> np.ndarray:
        return sum(w * MATERIALS[m].reflectivity(incidence_rad) for m, w in self.parts)

    def reflectivity_forward(self, cos: np.ndarray, tan: np.ndarray) -> np.ndarray:
        return sum(w * MATERIALS[m].reflectivity_forward(cos, tan) for m, w in self.parts)


MATERIALS: dict[str, Material | Mixture] = {
    m.name: m
    for m in (
        Material("wooden_door", 1.0, source="the calibration target of Tables 5.1 and 5.2"),
        Material("white_paper", 0.80 / DOOR_REMISSION,
                 source="SICK Table 3: matte white paper 80 %"),
        # A matte white painted wall: SICK's matte white paper (80 %) is the nearest measured
        # matte white; its plaster (100 %) bounds it from above (the corridor's sensitivity
        # rows run both that and the 65 % once chosen from 5.3.2's outcome).
        Material("white_wall", 0.80 / DOOR_REMISSION,
                 source="SICK Table 3: matte white paper 80 % (plaster 100 %)"),
        # The bin of 5.3.2, "matte silver metal": a matte steel surface off its glint, USGS
        # splib05a GDS334 (galvanized sheet metal, about 12 %). A bin is curved, so its glint
        # reaches few beams; it is left out.
        Material("matte_metal", 0.12 / DOOR_REMISSION,
                 source="USGS splib05a GDS334: galvanized sheet metal off its glint, about 12 %"),
        # Shiny stainless steel returns 120 to 150 % at normal incidence (SICK), in a lobe of
        # m = 0.05 (3 degrees). Its diffuse haze has no measured source here: 26 % of SICK's
        # white was chosen (issue 12) from 5.3.2's "little responses"; the corridor's
        # sensitivity rows show what it decides.
        Material("smooth_metal", 0.26 / DOOR_REMISSION, specular=(1.35 - 0.26) / DOOR_REMISSION,
                 slope_rms_rad=0.05,
                 source="SICK Table 3: shiny stainless 120 to 150 % at normal incidence; haze "
                        "26 % chosen"),
    )
}
MATERIALS["wood_wall_mix"] = Mixture(
    "wood_wall_mix", (("wooden_door", 0.5), ("white_wall", 0.5)),
    source="thesis 5.3.2: the beam's height is at the junction of wood board and white wall")


@dataclass(frozen=True)
class Scaled:
    """A material with k times its returned power (``material*k``)."""

    base: Material | Mixture
    factor: float

    @property
    def name(self) -> str:
        return f"{self.base.name}*{self.factor:g}"

    def reflectivity(self, incidence_rad: np.ndarray) -> np.ndarray:
        return self.factor * self.base.reflectivity(incidence_rad)

    def reflectivity_forward(self, cos: np.ndarray, tan: np.ndarray) -> np.ndarray:
        return self.factor * self.base.reflectivity_forward(cos, tan)


MAX_SCALE = 10.0


def material(name: str) -> Material | Mixture | Scaled:
    """Look a material up by name (``name*k`` scales it), with the valid names in the error."""
    base, star, k = name.partition("*")
    try:
        m = MATERIALS[base]
    except KeyError:
        valid = ", ".join(MATERIALS)
        raise ValueError(f"unknown target {base!r}; valid targets: {valid}") from None
    if not star:
        return m
    try:
        factor = float(k)
    except ValueError:
        factor = float("nan")
    if not 0.0 <= factor <= MAX_SCALE:  # also rejects NaN
        raise ValueError(f"target {name!r}: the scale after '*' must be a number in [0, "
                         f"{MAX_SCALE:g}]")
    return Scaled(m, factor)
