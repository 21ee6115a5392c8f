"""What model a :class:`~microbeam.model.assembly.HubBeamModel` is: the :class:`ModelSpec` value.

A model of the hub-beam system (eqs. 1-4) is chosen by five independent choices, each one a value
of its own type so that "paper" the theory, "paper" the kinetics and "paper" the tuning family
(:class:`microbeam.control.tune.space.GainSpace`) are three different things:

* :class:`Theory` - the potential energy (eq. 1 and its size-dependent relatives,
  :mod:`microbeam.model.theories`);
* :class:`Kinetics` - the kinetic energy (eq. 2, conventional, full kinematics,
  :mod:`microbeam.model.kinetics`);
* :class:`Nonlinearity` - the geometric nonlinearity of the beam (stretching of eq. 1,
  inextensible, linear);
* :class:`Clamp` - the clamp condition of the assumed-mode basis (:mod:`microbeam.model.basis`);
* ``n_modes`` - the number N of assumed modes of eq. (3).

Each choice is a :class:`enum.StrEnum`: its members compare equal to their names, print as their
names and are JSON strings, so files and the command line keep their spelling. :meth:`Choice.parse`
is the one reader of a name: an unknown name, an empty string or a value that is not a string is
refused with a one-line error listing the valid names (never silently a default).
:class:`ModelSpec` validates its fields once, at construction; everything that builds a model
takes it (``HubBeamModel.from_device(device, spec)``, ``Plant.from_device(device, spec)``).
The loose form of the signatures before it (``from_device(device, 3, "classical", kinetics="full")``)
is still read, through the one adapter :func:`as_model_spec`.
"""

from __future__ import annotations

import enum
from dataclasses import dataclass, fields, replace
from typing import Any, Self

from microbeam.errors import ParameterError, check_field_names
from microbeam.model.modes import check_n_modes

__all__ = ["Choice", "Clamp", "Kinetics", "ModelSpec", "Nonlinearity", "Theory", "as_model_spec"]


class Choice(enum.StrEnum):
    """A named choice among a fixed set (the base of :class:`Theory`, :class:`Kinetics`, ...).

    The messages name a subclass by its noun and plural (``"theory"``, ``"theories"``; module ``_WORDS``).
    """

    def __repr__(self) -> str:
        """The name's repr (``'full'``), as messages quote a value the user wrote."""
        return repr(self.value)

    @classmethod
    def names(cls) -> tuple[str, ...]:
        """The valid names, in their order of definition."""
        return tuple(m.value for m in cls)

    @classmethod
    def parse(cls, value: Any, key: str | None = None) -> Self:
        """The member named ``value``, or a one-line :class:`~microbeam.errors.ParameterError`.

        Parameters
        ----------
        value : str or Choice
            A name (``"full"``) or a member.
        key : str, optional
            Where the value was written, for the message: a flag (``"--kinetics"``) or a file key
            (``"plant.kinetics"``); default the noun (``"kinetics"``).

        Returns
        -------
        Choice
            The member.

        Raises
        ------
        ParameterError
            ``value`` is not a string, is empty, or names no member; the message lists the valid names
            (``Unknown kinetics 'fast'; valid kinetics are ...`` for a flag or no key,
            ``plant.kinetics = 'fast' is unknown; valid kinetics are ...`` for a file key).
        """
        if isinstance(value, cls):
            return value
        if key is None or key.startswith("-"):  # a flag's message is the library's (docs/cli.md table)
            where = f"{cls._noun()} {value!r}"
            unknown = f"Unknown {where}"
        else:
            where = f"{key} = {value!r}"
            unknown = f"{where} is unknown"
        valid = f"valid {cls._plural()} are {', '.join(cls.names())}"
        if not isinstance(value, str):
            raise ParameterError(f"{where} is not a name but of type {type(value).__name__}; {valid}.")
        try:
            return cls(value)
        except ValueError:
            raise ParameterError(f"{unknown}; {valid}.") from None

    @classmethod
    def _noun(cls) -> str:
        return _WORDS.get(cls.__name__, (cls.__name__.lower(),))[0]

    @classmethod
    def _plural(cls) -> str:
        words = _WORDS.get(cls.__name__, ())
        return words[1] if len(words) > 1 else cls._noun() + "s"


class Theory(Choice):
    """Theory: the potential-energy formulation (eq. 1 and its size-dependent relatives)."""

    PAPER = "paper"
    CLASSICAL = "classical"
    COUPLE_STRESS = "couple-stress"
    STRAIN_GRADIENT = "strain-gradient"


class Kinetics(Choice):
    """Kinetics: the kinetic energy (eq. 2; conventional; full kinematics of the rotating beam)."""

    PAPER = "paper"
    CONVENTIONAL = "conventional"
    FULL = "full"


class Nonlinearity(Choice):
    """Nonlinearity: the geometric nonlinearity (stretching of eq. 1, inextensible, linear)."""

    STRETCHING = "stretching"
    INEXTENSIBLE = "inextensible"
    LINEAR = "linear"


class Clamp(Choice):
    """Clamp: the clamp condition of the assumed-mode basis (natural, or kong for strain gradients)."""

    NATURAL = "natural"
    KONG = "kong"


#: Class name -> (noun, plural) of the messages of :meth:`Choice.parse`.
_WORDS = {"Theory": ("theory", "theories"), "Kinetics": ("kinetics", "kinetics"),
          "Nonlinearity": ("nonlinearity", "nonlinearities"), "Clamp": ("clamp", "clamps")}
_CHOICES: dict[str, type[Choice]] = {"theory": Theory, "kinetics": Kinetics, "nonlinearity": Nonlinearity,
                                     "clamp": Clamp}


@dataclass(frozen=True)
class ModelSpec:
    """Which model of the hub-beam system: modes, theory, kinetics, nonlinearity and clamp.

    Strings are accepted and converted to their :class:`Choice`; every field is validated once, here.

    Attributes
    ----------
    n_modes : int
        Number N of clamped-free assumed modes (eq. 3), 1 to
        :data:`~microbeam.model.modes.MAX_MODES`; default 1 (the paper).
    theory : Theory
        Potential energy; default ``paper`` (eq. 1 as written).
    kinetics : Kinetics
        Kinetic energy; default ``paper`` (eq. 2: a constant mass matrix).
    nonlinearity : Nonlinearity
        Geometric nonlinearity; default ``stretching`` (eq. 1).
    clamp : Clamp
        Clamp condition of the basis; default ``natural`` (clamped-free modes).
    """

    n_modes: int = 1
    theory: Theory = Theory.PAPER
    kinetics: Kinetics = Kinetics.PAPER
    nonlinearity: Nonlinearity = Nonlinearity.STRETCHING
    clamp: Clamp = Clamp.NATURAL

    def __post_init__(self) -> None:
        object.__setattr__(self, "n_modes", check_n_modes(self.n_modes))
        for name, kind in _CHOICES.items():
            object.__setattr__(self, name, kind.parse(getattr(self, name)))

    def replace(self, **changes: Any) -> ModelSpec:
        """A copy with some fields changed (validated like the constructor).

        Parameters
        ----------
        **changes
            Field name -> new value (``n_modes``, ``theory``, ``kinetics``, ``nonlinearity``, ``clamp``).

        Returns
        -------
        ModelSpec
            The new spec.
        """
        check_field_names(changes, [f.name for f in fields(self)], "ModelSpec")
        return replace(self, **changes)

    def with_modes(self, n_modes: int) -> ModelSpec:
        """The same spec with N modes.

        Parameters
        ----------
        n_modes : int
            Modes N.

        Returns
        -------
        ModelSpec
            The spec (``self`` if N is unchanged).
        """
        return self if n_modes == self.n_modes else self.replace(n_modes=n_modes)

    @property
    def constant_mass(self) -> bool:
        """Whether the mass matrix is constant (``paper`` kinetics, eq. 2), as the controlled Lagrangian
        of eqs. (5)-(20) needs of its design model."""
        return self.kinetics is Kinetics.PAPER

    def to_dict(self) -> dict[str, Any]:
        """JSON-friendly form ``{"n_modes": N, "theory": ..., "kinetics": ..., ...}`` (names as strings)."""
        return {f.name: (str(v) if isinstance(v := getattr(self, f.name), Choice) else v)
                for f in fields(self)}

    def label(self) -> str:
        """A short description, e.g. ``"N = 4, theory paper, kinetics full, nonlinearity inextensible"``."""
        return (f"N = {self.n_modes}, theory {self.theory}, kinetics {self.kinetics}, "
                f"nonlinearity {self.nonlinearity}" + ("" if self.clamp is Clamp.NATURAL else
                                                       f", clamp {self.clamp}"))


def as_model_spec(spec: ModelSpec | int | None = None, theory: Theory | str | None = None, *,
                  n_modes: int | None = None, kinetics: Kinetics | str | None = None,
                  nonlinearity: Nonlinearity | str | None = None,
                  clamp: Clamp | str | None = None) -> ModelSpec:
    """The :class:`ModelSpec` of a spec and/or loose choices: the thin adapter of the old signatures.

    ``HubBeamModel.from_device(device, 3, "classical", kinetics="full")`` (the signature before
    :class:`ModelSpec`) and ``HubBeamModel.from_device(device, ModelSpec(3, "classical", "full"))``
    name the same model; this function is the one place that turns the first into the second.
    The loose values replace the spec's fields where given.

    Parameters
    ----------
    spec : ModelSpec or int, optional
        A spec, or (old positional form) the number of modes N; default ``ModelSpec()``.
    theory, kinetics, nonlinearity, clamp : str, optional
        Choices that replace the spec's (validated by :meth:`Choice.parse`).
    n_modes : int, optional
        Modes N, replacing the spec's.

    Returns
    -------
    ModelSpec
        The spec (``spec`` itself when nothing replaces a field).

    Raises
    ------
    ParameterError
        ``spec`` is neither a ModelSpec nor an integer, both give N, or a value is invalid.
    """
    if spec is None:
        base = ModelSpec()
    elif isinstance(spec, ModelSpec):
        base = spec
    elif isinstance(spec, int) and not isinstance(spec, bool):
        if n_modes is not None:
            raise ParameterError(f"the number of modes is given twice ({spec} and n_modes={n_modes}); "
                                 f"give it once.")
        base, n_modes = ModelSpec(), spec
    else:
        raise ParameterError(f"spec must be a microbeam ModelSpec (or a number of modes), got "
                             f"{type(spec).__name__}; write ModelSpec(n_modes=..., kinetics=...).")
    changes = {k: v for k, v in (("n_modes", n_modes), ("theory", theory), ("kinetics", kinetics),
                                 ("nonlinearity", nonlinearity), ("clamp", clamp)) if v is not None}
    return base.replace(**changes) if changes else base
