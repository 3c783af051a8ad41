"""What a scenario adds to SUMO (``[sumo]``): its additional files, copied into the run directory,
and its own options, for either experiment."""

from __future__ import annotations

import shutil
from collections.abc import Collection
from pathlib import Path

from controller.config import Scenario
from controller.domain.road import RoadGeometry
from controller.errors import InputError
from controller.run.spec import RunSpec
from controller.sumo.sim import Sim, SimOutputs


def copy_additional(sc: Scenario, run_dir: Path, *, taken: Collection[str] = ()) -> list[Path]:
    """Copy ``sumo.additional_files`` into ``run_dir`` (their outputs, named relative to them, land
    there too); a name the run directory already uses is refused."""
    copies = []
    for i, src in enumerate(sc.additional_paths):
        dst = Path(run_dir) / src.name
        if src.name in taken or dst.exists():
            raise InputError(f"sumo.additional_files[{i}]: {src.name} is a name the run directory already uses")
        shutil.copyfile(src, dst)
        copies.append(dst)
    return copies


def sumo_options(
    sc: Scenario, run_dir: Path, *, own_additional: tuple[Path, ...] = (), replace: dict[str, str | None] | None = None
) -> tuple[dict[str, str | None], list[str]]:
    """The arguments of :meth:`controller.sumo.sim.Sim.set_options`: ``replace`` plus the additional
    files (``own_additional`` first, then the scenario's copies), and ``sumo.options``."""
    files = [*own_additional, *copy_additional(sc, run_dir, taken={p.name for p in own_additional})]
    options = dict(replace or {})
    if files:
        options["additional-files"] = ",".join(str(f) for f in files)
    return options, list(sc.sumo.options)


def make_sim(
    sc: Scenario,
    road: RoadGeometry,
    spec: RunSpec,
    run_dir: Path,
    routes: Path,
    *,
    gui: bool,
    delay_ms: float,
    av_lane_change_s: float | None = None,
    own_additional: tuple[Path, ...] = (),
    replace: dict[str, str | None] | None = None,
) -> Sim:
    """The run's :class:`Sim` (not started) with its outputs in ``run_dir`` and the options of
    :func:`sumo_options`."""
    sim = Sim(
        sc,
        road=road,
        routes=routes,
        outputs=SimOutputs.in_dir(run_dir),
        seed=spec.seed,
        backend=spec.backend,
        gui=gui,
        delay_ms=delay_ms,
        av_lane_change_s=av_lane_change_s,
    )
    return sim.set_options(*sumo_options(sc, run_dir, own_additional=own_additional, replace=replace))
