"""The plant being simulated: its own object, separate from the model a controller was designed on.

Robustness is the study of the difference between the two (DESIGN.md): a
:class:`Plant` carries its own device (possibly perturbed), mode count and
theory, and records how it departs from the nominal device.
"""

from __future__ import annotations

from dataclasses import dataclass

from microbeam.model import HubBeamModel
from microbeam.params import TABLE1, Device

__all__ = ["Plant"]


@dataclass(frozen=True)
class Plant:
    """A simulated plant: a :class:`HubBeamModel` plus the perturbations that produced it.

    Attributes
    ----------
    model : HubBeamModel
        The plant's own Rayleigh–Ritz model (eqs. 1–4).
    nominal : Device
        The nominal device the perturbations are relative to.
    perturbation : tuple of (str, float)
        Relative changes ``(name, delta)`` applied (eq. 28: p = p0 (1 + delta)).
    """

    model: HubBeamModel
    nominal: Device
    perturbation: tuple[tuple[str, float], ...] = ()

    @classmethod
    def from_device(
        cls, device: Device = TABLE1, n_modes: int = 1, theory: str = "paper"
    ) -> Plant:
        """Nominal plant of a device.

        Parameters
        ----------
        device : Device
            Device (SI).
        n_modes : int
            Modes N of the plant.
        theory : str
            Potential-energy formulation.

        Returns
        -------
        Plant
            The plant.
        """
        return cls(model=HubBeamModel.from_device(device, n_modes, theory), nominal=device)

    @classmethod
    def from_model(cls, model: HubBeamModel) -> Plant:
        """Plant identical to a (design) model.

        Parameters
        ----------
        model : HubBeamModel
            The model.

        Returns
        -------
        Plant
            The nominal plant of that model.
        """
        return cls(model=model, nominal=model.device)

    def perturbed(self, name: str, delta: float) -> Plant:
        """Re-derive the plant with ``name`` changed by the relative amount ``delta``.

        Parameters
        ----------
        name : str
            A field of :data:`microbeam.params.PARAMETER_NAMES`.
        delta : float
            Relative change of the *nominal* value, p = p0 (1 + delta).

        Returns
        -------
        Plant
            The perturbed plant (same N and theory).
        """
        self.nominal.perturbed(name, delta)  # validates the name and the value
        base = dict(self.perturbation)
        base[name] = float(delta)
        device = self.nominal.replace(
            **{n: getattr(self.nominal, n) * (1.0 + d) for n, d in base.items()}
        )
        return Plant(
            model=self.model.with_device(device),
            nominal=self.nominal,
            perturbation=tuple(sorted(base.items())),
        )

    @property
    def device(self) -> Device:
        """The plant's (perturbed) device."""
        return self.model.device

    @property
    def n_modes(self) -> int:
        """Modes N of the plant."""
        return self.model.n_modes

    def describe(self) -> dict:
        """JSON-friendly description (for dataset attributes)."""
        return {
            "device": self.device.to_dict(),
            "n_modes": self.n_modes,
            "theory": self.model.theory,
            "perturbation": dict(self.perturbation),
        }
