"""The :class:`Design` value type: 17 continuous variables and a combination.

A design is immutable and validated when it is made: a wrong vector length,
a value out of bounds, NaN or inf, an unknown combination index, or an
invalid (N_k, K_cls) raise :class:`~tnmjx.errors.DesignError` naming the
field and its allowed range.
"""

from __future__ import annotations

import dataclasses
import json
from typing import Any

import numpy as np

from tnmjx.design import catalogue, variables
from tnmjx.errors import DesignError


@dataclasses.dataclass(frozen=True)
class Design:
    """One tether-net design.

    Attributes:
        x: the 17 continuous variables, in :data:`tnmjx.design.variables.NAMES`
            order, as a tuple of floats (SI units).
        combination: 1-based index of the thruster x material x shape
            combination (1..180, :func:`tnmjx.design.catalogue.combinations`).
        bounds_exempt: names of continuous variables allowed outside the
            optimization bounds.  Empty for every design an optimizer makes;
            the study's baseline needs ``{"L_ct"}`` (see :func:`baseline`).
    """

    x: tuple[float, ...]
    combination: int
    bounds_exempt: frozenset[str] = frozenset()

    def __post_init__(self):
        exempt = frozenset(self.bounds_exempt)
        for name in exempt:
            if name not in variables.INDEX:
                raise DesignError("bounds_exempt", f"unknown variable {name!r}", ", ".join(variables.NAMES))
        arr = variables.validate_vector(self.x, exempt=exempt)
        catalogue.combination(self.combination)  # raises for an unknown index
        object.__setattr__(self, "x", tuple(float(v) for v in arr))
        object.__setattr__(self, "combination", int(self.combination))
        object.__setattr__(self, "bounds_exempt", exempt)

    # -- constructors -------------------------------------------------------
    @classmethod
    def from_parts(
        cls,
        *,
        dx=(0.0, 0.0, 0.0, 0.0),
        dy=(0.0, 0.0, 0.0, 0.0),
        v=(0.0, 0.0, 0.0, 0.0),
        m_MU: float,
        r_thread: float,
        r_corner: float,
        L_net: float,
        L_ct: float,
        thruster: int,
        material: int,
        N_k: int,
        K_cls: int,
        bounds_exempt=frozenset(),
    ) -> Design:
        """Build a design from named parts (keyword-only)."""
        for name, group in (("dx", dx), ("dy", dy), ("v", v)):
            if np.shape(group) != (4,):
                raise DesignError(name, f"wrong shape {np.shape(group)}", "4 values, one per MU")
        x = (*dx, *dy, *v, m_MU, r_thread, r_corner, L_net, L_ct)
        index = catalogue.combination_index(thruster, material, N_k, K_cls)
        return cls(tuple(x), index, frozenset(bounds_exempt))

    # -- views ---------------------------------------------------------------
    @property
    def vector(self) -> np.ndarray:
        """The continuous variables as a (17,) float array."""
        return np.array(self.x)

    def __getitem__(self, name: str) -> float:
        """A continuous variable by name, e.g. ``design["L_net"]``."""
        try:
            return self.x[variables.INDEX[name]]
        except KeyError:
            raise KeyError(f"unknown variable {name!r}; known: {', '.join(variables.NAMES)}") from None

    @property
    def dx(self) -> np.ndarray:
        return np.array(self.x[0:4])

    @property
    def dy(self) -> np.ndarray:
        return np.array(self.x[4:8])

    @property
    def v(self) -> np.ndarray:
        return np.array(self.x[8:12])

    @property
    def combo(self) -> catalogue.Combination:
        return catalogue.combination(self.combination)

    @property
    def thruster(self) -> catalogue.Thruster:
        return self.combo.thruster

    @property
    def material(self) -> catalogue.Material:
        return self.combo.material

    @property
    def shape(self) -> catalogue.NetShape:
        return self.combo.shape

    @property
    def features(self) -> np.ndarray:
        """Node features Z of the combination, (7,) float."""
        return self.combo.features

    def replace(self, **changes) -> Design:
        """A copy with named continuous variables (``L_net=23``) or ``combination`` changed."""
        x = list(self.x)
        combination = changes.pop("combination", self.combination)
        exempt = changes.pop("bounds_exempt", self.bounds_exempt)
        for name, value in changes.items():
            if name not in variables.INDEX:
                raise DesignError(name, "unknown design variable", ", ".join(variables.NAMES))
            x[variables.INDEX[name]] = value
        return Design(tuple(x), combination, frozenset(exempt))

    # -- serialisation -------------------------------------------------------
    def to_dict(self) -> dict[str, Any]:
        """A JSON-ready dict with named variables and the combination spelled out."""
        c = self.combo
        return {
            "continuous": dict(zip(variables.NAMES, self.x, strict=True)),
            "combination": self.combination,
            "thruster": c.thruster.number,
            "material": c.material.number,
            "N_k": c.shape.n_k,
            "K_cls": c.shape.k_cls,
            "bounds_exempt": sorted(self.bounds_exempt),
        }

    def to_json(self) -> str:
        return json.dumps(self.to_dict(), indent=2, sort_keys=False)

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> Design:
        """Inverse of :meth:`to_dict`.

        The combination is given either by ``combination`` or by
        ``thruster``, ``material``, ``N_k`` and ``K_cls``; when both are given
        they must agree.
        """
        if not isinstance(data, dict):
            raise DesignError("design", f"expected a JSON object, got {type(data).__name__}")
        cont = data.get("continuous")
        if not isinstance(cont, dict):
            raise DesignError("continuous", "missing or not an object", ", ".join(variables.NAMES))
        unknown = set(cont) - set(variables.NAMES)
        if unknown:
            raise DesignError(sorted(unknown)[0], "unknown design variable", ", ".join(variables.NAMES))
        missing = [n for n in variables.NAMES if n not in cont]
        if missing:
            raise DesignError(missing[0], "missing", variables.CONTINUOUS[variables.INDEX[missing[0]]].allowed)
        x = []
        for n in variables.NAMES:
            value = cont[n]
            if isinstance(value, bool) or not isinstance(value, (int, float)):
                raise DesignError(n, f"not a number: {value!r}", variables.CONTINUOUS[variables.INDEX[n]].allowed)
            x.append(float(value))
        parts = [k for k in ("thruster", "material", "N_k", "K_cls") if k in data]
        index = data.get("combination")
        if parts:
            if len(parts) != 4:
                missing = [k for k in ("thruster", "material", "N_k", "K_cls") if k not in data][0]
                raise DesignError(missing, "missing (give all of thruster, material, N_k, K_cls, or combination)")
            from_parts = catalogue.combination_index(data["thruster"], data["material"], data["N_k"], data["K_cls"])
            if index is not None and index != from_parts:
                raise DesignError(
                    "combination",
                    f"index {index!r} disagrees with thruster/material/N_k/K_cls (index {from_parts})",
                )
            index = from_parts
        if index is None:
            raise DesignError("combination", "missing", f"integers 1..{catalogue.N_COMBINATIONS}")
        return cls(tuple(x), index, frozenset(data.get("bounds_exempt", ())))

    @classmethod
    def from_json(cls, text: str) -> Design:
        try:
            data = json.loads(text)
        except json.JSONDecodeError as exc:
            raise DesignError("design", f"malformed JSON ({exc})") from None
        return cls.from_dict(data)


def baseline() -> Design:
    """The study's baseline design (SPEC section 6).

    dx = dy = v = 0; m_MU = 2.0 kg; r_thread = r_corner = 1.0 mm;
    L_net = 22.0 m; L_ct = 2.414 m; thruster 1; material 1; N_k = 11;
    K_cls = 1.

    Its corner-thread length, 2.414 m, lies outside the optimization bounds
    [0.5, 2] m of SPEC section 6 (the study's earlier work used it before
    the bounds were set), so the baseline carries ``bounds_exempt={"L_ct"}``.
    """
    return Design.from_parts(
        m_MU=2.0,
        r_thread=0.0010,
        r_corner=0.0010,
        L_net=22.0,
        L_ct=2.414,
        thruster=1,
        material=1,
        N_k=11,
        K_cls=1,
        bounds_exempt={"L_ct"},
    )
