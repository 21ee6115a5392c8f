"""Noise levels and converter resolutions of a digital implementation, in physical units.

:class:`NoiseSpec` holds the noise as one-sided amplitude spectral densities (``rad/sqrt(Hz)``,
``m/sqrt(Hz)``, ``1/sqrt(Hz)``, ``N m/sqrt(Hz)``) and the converter resolutions (bits over a
symmetric range). A white density ``S`` sampled at ``f_s`` behind an ideal anti-alias filter at
``f_s / 2`` gives the per-sample standard deviation ``sigma = S sqrt(f_s / 2)``; a quantiser of
step ``Delta = 2 range / 2^bits`` adds the variance ``Delta^2 / 12`` (additive white model, valid
when the signal spans many steps). The driver noise is band-limited to ``f_s / 2`` and held with
the command, which at low frequency has the same density as a white torque noise. The defaults
(:data:`DEFAULT_NOISE`) and their sources are in ``docs/implement.md``.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import asdict, dataclass, fields, replace

import numpy as np

from microbeam.errors import ParameterError
from microbeam.implement.sensors import SENSORS

__all__ = ["DEFAULT_NOISE", "DEFAULT_TORQUE_RANGE", "NoiseSpec", "quantisation_step"]

#: Default DAC range [N m]: an electrostatic side-drive actuator at hub size, +-100 pN m at 100 V.
DEFAULT_TORQUE_RANGE = 100e-12


def quantisation_step(full_range: float, bits: int | None) -> float:
    """Step ``2 range / 2^bits`` of a converter over ``+-range`` (0 without quantisation).

    Parameters
    ----------
    full_range : float
        The converter spans ``+-full_range`` [unit].
    bits : int or None
        Resolution (None: no quantisation).

    Returns
    -------
    float
        The step [unit].
    """
    return 0.0 if bits is None else 2.0 * full_range / 2.0**bits


def _white_variance(density: float, rate_hz: float) -> float:
    """Per-sample variance ``S^2 f_s / 2`` of white noise of density S sampled at f_s."""
    return density**2 * rate_hz / 2


def _quantisation_variance(step: float) -> float:
    """Variance ``Delta^2 / 12`` of the rounding to a step Delta (additive white model)."""
    return step**2 / 12


_KEYS = {
    "hub": "hub",
    "tip": "tip",
    "root-strain": "root_strain",
    "torque": "torque",
    "adc": "adc_bits",
    "dac": "dac_bits",
    "hub-range": "hub_range",
    "tip-range": "tip_range",
    "root-strain-range": "root_strain_range",
    "torque-range": "torque_range",
}


def _field(sensor: str) -> str:
    """The :class:`NoiseSpec` field of a sensor's noise density (``root-strain``: ``root_strain``)."""
    return sensor.replace("-", "_")


@dataclass(frozen=True)
class NoiseSpec:
    """Noise densities and converter resolutions of a digital implementation (SI).

    Parameters
    ----------
    hub, tip, root_strain : float
        Sensor noise densities [rad/sqrt(Hz)], [m/sqrt(Hz)], [1/sqrt(Hz)] (0: noiseless).
    torque : float
        Actuator (driver) noise density [N m/sqrt(Hz)], band-limited to ``f_s / 2`` and held
        over the period like the command.
    adc_bits, dac_bits : int or None
        Resolution of the sensor ADCs and of the torque DAC (None: no quantisation).
    hub_range, tip_range, root_strain_range : float
        ADC ranges ``+-range`` [rad], [m], [-]; a reading outside is clipped.
    torque_range : float or None
        DAC range ``+-range`` [N m]; None: ``tau_max`` of the implementation, else
        :data:`DEFAULT_TORQUE_RANGE`.
    """

    hub: float = 0.0
    tip: float = 0.0
    root_strain: float = 0.0
    torque: float = 0.0
    adc_bits: int | None = None
    dac_bits: int | None = None
    hub_range: float = SENSORS["hub"].full_range
    tip_range: float = SENSORS["tip"].full_range
    root_strain_range: float = SENSORS["root-strain"].full_range
    torque_range: float | None = None

    def __post_init__(self) -> None:
        for f in fields(self):
            v = getattr(self, f.name)
            if f.name.endswith("_bits"):
                if v is not None and (
                    isinstance(v, bool) or not isinstance(v, int | np.integer) or not 1 <= v <= 32
                ):
                    raise ParameterError(
                        f"NoiseSpec.{f.name} = {v!r} must be a whole number of bits in "
                        "[1, 32] (or None: no quantisation); e.g. adc=18."
                    )
                continue
            if v is None:
                continue
            if (
                isinstance(v, bool)
                or not isinstance(v, int | float | np.floating)
                or not math.isfinite(v)
                or v < 0
                or (f.name.endswith("range") and v == 0)
            ):
                rule = "> 0" if f.name.endswith("range") else ">= 0"
                raise ParameterError(f"NoiseSpec.{f.name} = {v!r} must be a finite number {rule} (SI units).")

    @classmethod
    def parse(cls, spec: str) -> NoiseSpec:
        """Read ``"default"``, ``"none"`` or ``key=value`` pairs separated by commas.

        Keys: ``hub``, ``tip``, ``root-strain``, ``torque`` (densities, SI per sqrt(Hz)),
        ``adc``, ``dac`` (bits), ``hub-range``, ``tip-range``, ``root-strain-range``,
        ``torque-range`` (SI). ``default`` sets :data:`DEFAULT_NOISE` and later keys change
        it: ``"default,torque=0"``.

        Parameters
        ----------
        spec : str
            The specification.

        Returns
        -------
        NoiseSpec
            The noise levels.
        """
        out = cls()
        items = [s.strip() for s in str(spec).split(",") if s.strip()]
        if not items:
            raise ParameterError(f"noise spec {spec!r} is empty; use e.g. 'default' or 'hub=1e-7,tip=1e-13'.")
        for item in items:
            if item in ("default", "none"):
                out = DEFAULT_NOISE if item == "default" else cls()
                continue
            key, sep, value = item.partition("=")
            key = key.strip()
            if not sep or key not in _KEYS:
                raise ParameterError(
                    f"noise spec item {item!r} is not KEY=VALUE with KEY in {', '.join(_KEYS)} "
                    "(or 'default', 'none'); e.g. 'hub=1e-7,tip=1e-13,torque=1e-16'."
                )
            try:
                num = float(value)
            except ValueError:
                raise ParameterError(
                    f"noise spec item {item!r}: {value.strip()!r} is not a number."
                ) from None
            field_ = _KEYS[key]
            if not math.isfinite(num):
                raise ParameterError(f"noise spec item {item!r}: {value.strip()!r} is not finite; give a "
                                     f"finite number.")
            if field_.endswith("_bits"):
                if num != int(num) or num < 0:
                    raise ParameterError(f"noise spec item {item!r}: bits must be a whole number >= 0 "
                                         f"({key}=0: no quantisation), e.g. {key}=18.")
                num = int(num) if num > 0 else None
            out = replace(out, **{field_: num})
        return out

    @property
    def reads_sensors(self) -> bool:
        """Whether any sensor noise density is positive or an ADC resolution is set."""
        return self.adc_bits is not None or any(self.sensor_density(s) > 0 for s in SENSORS)

    @property
    def silent(self) -> bool:
        """Whether nothing is noisy or quantised."""
        return not self.reads_sensors and self.torque == 0.0 and self.dac_bits is None

    def sensor_density(self, name: str) -> float:
        """Noise density of one sensor [unit/sqrt(Hz)].

        Parameters
        ----------
        name : str
            Sensor name.

        Returns
        -------
        float
            The density.
        """
        return float(getattr(self, _field(name)))

    def sensor_range(self, name: str) -> float:
        """ADC range ``+-range`` of one sensor [unit].

        Parameters
        ----------
        name : str
            Sensor name.

        Returns
        -------
        float
            The range.
        """
        return float(getattr(self, _field(name) + "_range"))

    def adc_step(self, name: str) -> float:
        """Quantisation step of one sensor's ADC [unit] (0: no quantisation).

        Parameters
        ----------
        name : str
            Sensor name.

        Returns
        -------
        float
            ``2 range / 2^bits``.
        """
        return quantisation_step(self.sensor_range(name), self.adc_bits)

    def dac_step(self, tau_max: float | None) -> float:
        """Quantisation step of the torque DAC [N m] (0: no quantisation).

        Parameters
        ----------
        tau_max : float or None
            Saturation of the implementation [N m] (the DAC range when ``torque_range`` is None).

        Returns
        -------
        float
            ``2 range / 2^bits``.
        """
        return quantisation_step(self.dac_range(tau_max), self.dac_bits)

    def dac_range(self, tau_max: float | None) -> float:
        """DAC range [N m]: ``torque_range``, else ``tau_max``, else :data:`DEFAULT_TORQUE_RANGE`.

        Parameters
        ----------
        tau_max : float or None
            Saturation of the implementation [N m].

        Returns
        -------
        float
            The range.
        """
        if self.torque_range is not None:
            return float(self.torque_range)
        return float(tau_max) if tau_max is not None else DEFAULT_TORQUE_RANGE

    def sensor_variances(self, names: Sequence[str], rate_hz: float) -> np.ndarray:
        """Per-sample variances of the sensors ``names``: ``S^2 f_s / 2 + Delta^2 / 12`` (SI).

        Parameters
        ----------
        names : sequence of str
            Sensor names.
        rate_hz : float
            Sample rate f_s [Hz].

        Returns
        -------
        numpy.ndarray
            ``(n_y,)`` [unit^2].
        """
        return np.array(
            [_white_variance(self.sensor_density(s), rate_hz) + _quantisation_variance(self.adc_step(s))
             for s in names]
        )

    def torque_variances(self, rate_hz: float, tau_max: float | None) -> tuple[float, float]:
        """Per-sample variances of the DAC quantisation ``Delta^2/12`` and of the driver ``S^2 f_s/2``.

        Parameters
        ----------
        rate_hz : float
            Sample rate f_s [Hz].
        tau_max : float or None
            Saturation [N m] (sets the DAC range unless ``torque_range`` is given).

        Returns
        -------
        tuple of float
            ``(dac, driver)`` [N^2 m^2].
        """
        return _quantisation_variance(self.dac_step(tau_max)), _white_variance(self.torque, rate_hz)

    def filled(self, names: Sequence[str]) -> NoiseSpec:
        """The same spec with zero densities of ``names`` and of the torque set to the defaults.

        A Kalman filter needs a positive noise model for every sensor it reads and for the
        process (the torque); this is the model it is designed on.

        Parameters
        ----------
        names : sequence of str
            Sensors read.

        Returns
        -------
        NoiseSpec
            The design noise model.
        """
        change = {
            _field(n): DEFAULT_NOISE.sensor_density(n)
            for n in names
            if self.sensor_density(n) == 0.0
        }
        if self.torque == 0.0:
            change["torque"] = DEFAULT_NOISE.torque
        return replace(self, **change)

    def to_dict(self) -> dict:
        """JSON-friendly dict (SI; densities per sqrt(Hz))."""
        return asdict(self)


#: Recommended noise levels (docs/implement.md): optical lever at the tip (1e-13 m/sqrt(Hz)),
#: piezoresistive root gauge (5e-10 /sqrt(Hz)), capacitive hub-angle comb (1e-7 rad/sqrt(Hz)),
#: driver noise 1e-16 N m/sqrt(Hz), 18-bit ADCs, 16-bit DAC.
DEFAULT_NOISE = NoiseSpec(hub=1e-7, tip=1e-13, root_strain=5e-10, torque=1e-16, adc_bits=18, dac_bits=16)
