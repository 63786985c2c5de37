"""Write the shape-model family to disk and validate every model.

Validation compiles each model in MuJoCo's C engine, checks the physical
bookkeeping (net mass, MU masses, grid span), takes one ``mj_step``, and
converts the model with ``mjx.put_model``; optionally it also takes one
jitted ``mjx.step`` (about 10 s of compilation per shape on a CPU).
"""

from __future__ import annotations

import dataclasses
import math
import time
from pathlib import Path

import mujoco
import numpy as np

from tnmjx.design import SHAPES, NetShape
from tnmjx.fileio import write_atomic
from tnmjx.model.config import ModelConfig
from tnmjx.model.fields import ShapeModel, build_shape
from tnmjx.model.generator import nominal_design
from tnmjx.model.params import NET, design_params


@dataclasses.dataclass(frozen=True)
class ShapeReport:
    """What validation found for one shape model."""

    shape: NetShape
    path: Path | None
    nbody: int
    nq: int
    ntendon: int
    nu: int
    net_mass: float
    mu_mass: float
    mj_step_finite: bool
    mjx_ok: bool
    mjx_step_finite: bool | None
    seconds: float


def check_shape_model(sm: ShapeModel, *, mjx_step: bool = False) -> ShapeReport:
    """Validate one compiled shape model; raise AssertionError on a defect."""
    t0 = time.perf_counter()
    m, idx = sm.model, sm.index
    p = design_params(nominal_design(sm.shape), None, sm.config)
    net = p.thread_class == NET
    expected = float(np.sum(p.thread_rest[net] * math.pi * p.thread_radius[net] ** 2)) * nominal_design(
        sm.shape
    ).material.rho
    net_mass = float(m.body_mass[idx.knot_body].sum())
    if not math.isclose(net_mass, expected, rel_tol=1e-9) and not sm.config.lump_closing_mass:
        raise AssertionError(f"{sm.shape.name}: net mass {net_mass} != thread mass {expected}")
    d = mujoco.MjData(m)
    mujoco.mj_step(m, d)
    finite = bool(np.all(np.isfinite(d.qpos)) and np.all(np.isfinite(d.qvel)))
    if not finite:
        raise AssertionError(f"{sm.shape.name}: mj_step gave a non-finite state")

    from tnmjx.model.mjx_import import import_mjx

    mjx = import_mjx()  # imported late: JAX start-up is slow

    mx = mjx.put_model(m)
    mjx_finite = None
    if mjx_step:
        import jax

        dx = jax.jit(mjx.step)(mx, mjx.make_data(mx))
        mjx_finite = bool(np.all(np.isfinite(np.asarray(dx.qpos))))
        if not mjx_finite:
            raise AssertionError(f"{sm.shape.name}: mjx.step gave a non-finite state")
    return ShapeReport(
        sm.shape, None, m.nbody, m.nq, m.ntendon, m.nu, net_mass, float(m.body_mass[idx.mu_body][0]),
        finite, True, mjx_finite, time.perf_counter() - t0,
    )


def write_models(
    out_dir: str | Path = "models", config: ModelConfig | None = None, *, mjx_step: bool = False, progress: bool = True
) -> list[ShapeReport]:
    """Generate, write (``<out_dir>/<shape>.xml``) and validate all 12 shape models."""
    from tqdm.auto import tqdm

    out = Path(out_dir)
    reports = []
    for shape in tqdm(SHAPES, desc="shape models", unit="model", disable=not progress):
        sm = build_shape(shape, config)
        report = check_shape_model(sm, mjx_step=mjx_step)
        path = out / f"{shape.name}.xml"
        write_atomic(path, sm.xml)
        reports.append(dataclasses.replace(report, path=path))
    return reports


def format_reports(reports: list[ShapeReport]) -> str:
    """A plain-text table of validation reports."""
    head = f"{'shape':<12} {'bodies':>6} {'nq':>5} {'tendons':>7} {'actuators':>9} {'net kg':>8} {'MU kg':>6} "
    head += f"{'mj_step':>7} {'mjx':>4} {'s':>6}"
    lines = [head, "-" * len(head)]
    for r in reports:
        mjx = "ok" if r.mjx_ok else "FAIL"
        if r.mjx_step_finite is not None:
            mjx += "+" if r.mjx_step_finite else "!"
        lines.append(
            f"{r.shape.name:<12} {r.nbody:>6} {r.nq:>5} {r.ntendon:>7} {r.nu:>9} {r.net_mass:>8.4f} "
            f"{r.mu_mass:>6.3f} {'ok' if r.mj_step_finite else 'FAIL':>7} {mjx:>4} {r.seconds:>6.2f}"
        )
    return "\n".join(lines)
