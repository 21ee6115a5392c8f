"""The plant being simulated: its own object, separate from the model a controller was designed on.

Robustness is the study of the difference between the two: a :class:`Plant` carries its
own device (possibly perturbed, possibly a batch of devices), mode count and theory, and
records how it departs from the nominal device. :meth:`Plant.with_changes` is the one
constructor of perturbed plants in the package (single runs, critical-perturbation
searches, Monte Carlo, maps, spillover and sweeps all use it).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from microbeam.batch import Batched
from microbeam.errors import ParameterError
from microbeam.model.assembly import DEFAULT_SPEC, HubBeamModel
from microbeam.model.params import TABLE1, Device, check_relative_change
from microbeam.model.spec import ModelSpec, as_model_spec
from microbeam.model.theories import LENGTH_SCALES

__all__ = ["Plant", "check_uncertain_parameter"]


@dataclass(frozen=True, eq=False)
class Plant(Batched):
    """A simulated plant: a :class:`HubBeamModel` plus the perturbations that produced it.

    Attributes
    ----------
    model : HubBeamModel
        The plant's own Rayleigh–Ritz model (eqs. 1–4), possibly a batch.
    nominal : Device
        The nominal device the perturbations are relative to.
    perturbation : tuple of (str, float or numpy.ndarray)
        Relative changes ``(name, delta)`` applied (eq. 28: p = p0 (1 + delta)), sorted by name.
    """

    model: HubBeamModel
    nominal: Device
    perturbation: tuple[tuple[str, float | np.ndarray], ...] = ()

    _shared_fields = ("nominal",)

    @classmethod
    def from_device(cls, device: Device = TABLE1, spec: ModelSpec | int = DEFAULT_SPEC,
                    theory: str | None = None, *, n_modes: int | None = None, kinetics: str | None = None,
                    nonlinearity: str | None = None, clamp: str | None = None) -> Plant:
        """Nominal plant of a device.

        Parameters
        ----------
        device : Device
            Device (SI).
        spec : ModelSpec
            The plant's modes N, theory, kinetics, nonlinearity and clamp (default the paper's
            one-mode model).
        theory, n_modes, kinetics, nonlinearity, clamp : optional
            The loose form of the signature before :class:`ModelSpec`, read by
            :func:`~microbeam.model.spec.as_model_spec` (an integer ``spec`` is N).

        Returns
        -------
        Plant
            The plant.
        """
        spec = as_model_spec(spec, theory, n_modes=n_modes, kinetics=kinetics, nonlinearity=nonlinearity,
                             clamp=clamp)
        return cls(model=HubBeamModel.from_device(device, spec), nominal=device)

    @classmethod
    def from_model(cls, model: HubBeamModel, n_modes: int | None = None) -> Plant:
        """Plant identical to a (design) model, optionally with another mode count.

        Parameters
        ----------
        model : HubBeamModel
            The model.
        n_modes : int, optional
            Modes N of the plant (default the model's; more modes study spillover).

        Returns
        -------
        Plant
            The nominal plant of that model.
        """
        if n_modes is not None and n_modes != model.n_modes:
            model = model.rebuild(n_modes=n_modes)
        return cls(model=model, nominal=model.device)

    def with_changes(self, changes: Mapping[str, ArrayLike]) -> Plant:
        """Re-derive the plant with parameters changed relatively to the *nominal* device (eq. 28).

        Changes accumulate with the plant's existing perturbation (a name given again
        replaces its earlier value). An array of changes gives a batch of plants.

        Parameters
        ----------
        changes : mapping of str to float or array_like
            Parameter name (:data:`~microbeam.model.params.PARAMETER_NAMES`) -> relative change [-].

        Returns
        -------
        Plant
            The perturbed plant (same N and theory).
        """
        merged = dict(self.perturbation)
        for name, delta in changes.items():
            merged[name] = check_relative_change(name, delta)
        merged = {k: v for k, v in merged.items() if np.any(np.asarray(v) != 0.0)}
        device = self.nominal.with_changes(merged)
        return Plant(
            model=self.model.rebuild(device),
            nominal=self.nominal,
            perturbation=tuple(sorted(merged.items())),
        )

    def perturbed(self, name: str, delta: ArrayLike) -> Plant:
        """The plant with one parameter changed: ``with_changes({name: delta})``.

        Parameters
        ----------
        name : str
            A field of :data:`microbeam.model.params.PARAMETER_NAMES`.
        delta : float or array_like
            Relative change of the *nominal* value, p = p0 (1 + delta).

        Returns
        -------
        Plant
            The perturbed plant (same N and theory).
        """
        return self.with_changes({name: delta})

    def with_modes(self, n_modes: int) -> Plant:
        """The same plant (device and perturbation) with another mode count N.

        Parameters
        ----------
        n_modes : int
            Modes N.

        Returns
        -------
        Plant
            The re-derived plant.
        """
        if n_modes == self.n_modes:
            return self
        return Plant(model=self.model.rebuild(n_modes=n_modes),
                     nominal=self.nominal, perturbation=self.perturbation)

    @property
    def device(self) -> Device:
        """The plant's (perturbed) device."""
        return self.model.device

    @property
    def n_modes(self) -> int:
        """Modes N of the plant."""
        return self.model.n_modes

    @property
    def spec(self) -> ModelSpec:
        """The plant's model spec (modes, theory, kinetics, nonlinearity, clamp)."""
        return self.model.spec

    @property
    def batch_shape(self) -> tuple[int, ...]:
        """Batch shape of the plant's model (``()`` for one plant)."""
        return self.model.batch_shape

    def describe(self) -> dict:
        """JSON-friendly description (for dataset attributes)."""
        return {
            "device": self.device.to_dict(),
            "n_modes": self.n_modes,
            "theory": str(self.model.theory),
            "kinetics": str(self.model.kinetics),
            "nonlinearity": str(self.model.nonlinearity),
            "perturbation": {k: v.tolist() if isinstance(v, np.ndarray) else v for k, v in self.perturbation},
        }


def as_plant(plant: Plant | HubBeamModel) -> Plant:
    """Accept a :class:`Plant` or a bare model (taken as a nominal plant).

    Parameters
    ----------
    plant : Plant or HubBeamModel
        The plant.

    Returns
    -------
    Plant
        The plant.
    """
    if isinstance(plant, Plant):
        return plant
    if isinstance(plant, HubBeamModel):
        return Plant.from_model(plant)
    raise ParameterError(
        f"plant must be a microbeam.Plant or HubBeamModel, got {type(plant).__name__}; "
        f"build one with Plant.from_device(device, ModelSpec(n_modes=...))."
    )


def check_uncertain_parameter(name: str, model: HubBeamModel) -> None:
    """Refuse a parameter whose relative change cannot change the plant.

    Parameters
    ----------
    name : str
        Parameter (:data:`~microbeam.model.params.PARAMETER_NAMES`).
    model : HubBeamModel
        Nominal model (its theory and device decide).

    Raises
    ------
    ParameterError
        Unknown name; a length scale that the model's theory ignores; a parameter whose
        nominal value is 0 (a relative change of 0 is 0).
    """
    check_relative_change(name, 0.0)
    if name == "damping_ratio":
        model.device.with_changes({name: 0.0})  # refuses an undamped device (Device.with_changes)
    uses = {s for scales in LENGTH_SCALES.values() for s in scales}
    if name in uses and name not in LENGTH_SCALES[model.theory]:
        theories = [t for t, s in LENGTH_SCALES.items() if name in s]
        raise ParameterError(
            f"Parameter {name!r} does not enter the {model.theory!r} theory, so perturbing it changes "
            f"nothing; use a theory among {', '.join(theories)} (--theory / [plant] theory)."
        )
    if np.all(np.asarray(getattr(model.device, name)) == 0.0):
        raise ParameterError(
            f"Parameter {name!r} is 0 on the nominal device, so a relative change p0 (1 + delta) "
            f"does nothing; give it a nonzero nominal value (e.g. in the config file)."
        )
