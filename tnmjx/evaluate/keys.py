"""Canonical keys of evaluations.

An evaluation is identified by the sha256 of a canonical JSON text of

- the design: :meth:`Design.to_dict` (floats written by ``repr``, which
  round-trips a float64 exactly; -0.0 is written as 0.0);
- the scenario: :meth:`Scenario.to_dict`;
- the settings: the simulator's engine (``"auto"`` resolved to the engine it picks here), ``dataclasses.asdict`` of the
  mission and model configs, :meth:`Fidelity.to_dict`, and a model version
  (tnmjx's and MuJoCo's versions).  Settings that cannot change an outcome
  (C-engine threads, trajectory frame rate) are left out.

each with sorted keys::

    key = sha256(design_json + "\\n" + scenario_json + "\\n" + settings_digest)

where ``settings_digest`` is the sha256 hex digest of the settings JSON, so the
settings are serialised once per evaluation call, not once per design.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json

import mujoco

import tnmjx
from tnmjx.design import Design, Scenario


def model_version() -> str:
    """The version string that enters every key: ``"tnmjx <v>; mujoco <v>"``."""
    return f"tnmjx {tnmjx.__version__}; mujoco {mujoco.__version__}"


def _clean(obj):
    """Make a JSON-ready tree canonical: -0.0 -> 0.0, tuples -> lists, sets -> sorted lists."""
    if isinstance(obj, float):
        return obj + 0.0
    if isinstance(obj, dict):
        return {str(k): _clean(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_clean(v) for v in obj]
    if isinstance(obj, (set, frozenset)):
        return sorted(_clean(v) for v in obj)
    return obj


def canonical_json(obj) -> str:
    """Compact JSON with sorted keys, after :func:`_clean`."""
    return json.dumps(_clean(obj), sort_keys=True, separators=(",", ":"), allow_nan=True)


def resolve(sim_config):
    """The config with ``engine="auto"`` replaced by the engine it picks on this machine.

    Keys name the engine that really runs: an ``"auto"`` config gives the C
    engine's outcomes on a CPU and MJX's on a GPU, which must not share a key.
    """
    resolved = getattr(sim_config, "resolved", None)
    return sim_config if resolved is None else resolved()


def settings_dict(sim_config) -> dict:
    """What of a :class:`~tnmjx.sim.SimConfig` decides an outcome, plus the model version (engine resolved)."""
    sim_config = resolve(sim_config)
    return {
        "engine": sim_config.engine,
        "mission": dataclasses.asdict(sim_config.mission),
        "fidelity": sim_config.fidelity.to_dict(),
        "model": dataclasses.asdict(sim_config.model),
        "version": model_version(),
    }


def settings_json(sim_config) -> str:
    return canonical_json(settings_dict(sim_config))


def digest(text: str) -> str:
    return hashlib.sha256(text.encode()).hexdigest()


def design_json(design: Design) -> str:
    return canonical_json(design.to_dict())


def scenario_json(scenario: Scenario) -> str:
    return canonical_json(scenario.to_dict())


def evaluation_key(design_text: str, scenario_text: str, settings_digest: str) -> str:
    """The key of one evaluation from its three canonical parts (see the module doc)."""
    return digest(f"{design_text}\n{scenario_text}\n{settings_digest}")


def key_of(design: Design, scenario: Scenario, sim_config) -> str:
    """The key of evaluating ``design`` in ``scenario`` under ``sim_config`` (one-off convenience)."""
    return evaluation_key(design_json(design), scenario_json(scenario), digest(settings_json(sim_config)))
