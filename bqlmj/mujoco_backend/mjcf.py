"""The MJCF models a MuJoCo backend steps: loaded and checked against the task's mapping, compiled
once per process, their physics-only copies, the files a model reads, a variant's model, and their
digests."""

from __future__ import annotations

import os
import sys
from pathlib import Path
from typing import TYPE_CHECKING, Any

import mujoco
import numpy as np

from bqlmj.mujoco_backend.stages import can_collide, steps_agree
from bqlmj.physics import model_path

if TYPE_CHECKING:
    from bqlmj.tasks.spec import MuJoCoMap, TaskSpec
    from bqlmj.variants import Variant


def _mujoco(spec: TaskSpec) -> MuJoCoMap:
    """The MuJoCo mapping of ``spec`` (a ``tasks.TaskSpec``: a name is resolved at the edge, by
    the caller), which must have one."""
    if isinstance(spec, str):
        raise TypeError(f"pass the task's spec (bqlmj.tasks.get({spec!r})), not its name")
    if spec.physics.mujoco is None:
        raise ValueError(f"the {spec.name} has no MuJoCo model")
    return spec.physics.mujoco


BIG_MODEL = 20_000_000  # bytes: a model this large takes seconds to compile, and says so


def load_model(
    task: TaskSpec, path: str | os.PathLike | None = None, timestep: float | None = None, text: str | None = None
) -> mujoco.MjModel:
    """The task's MJCF model (``task``: a name or a ``TaskSpec``; ``text``: the MJCF itself,
    instead of a file); ValueError naming the problem if it is missing or unfit
    (``timestep``: the one the task needs, by default its spec's)."""
    spec, m = task, _mujoco(task)
    path = Path(path) if path is not None else model_path(m.model)
    where = "MJCF model " + ("text" if text is not None else str(path))
    if text is None and not path.is_file():
        raise ValueError(f"{where} does not exist")
    if text is None and path.stat().st_size > BIG_MODEL:
        print(
            f"bqlmj: loading {where} ({path.stat().st_size / 1e6:.0f} MB): MuJoCo compiles it in every process "
            "that steps it",
            file=sys.stderr,
            flush=True,
        )
    model = _compile(path, text, where)
    for kind, names in m.required.items():
        objtype = getattr(mujoco.mjtObj, f"mjOBJ_{kind.upper()}")
        for n in names:
            if mujoco.mj_name2id(model, objtype, n) < 0:
                raise ValueError(f"{where} has no {kind} named {n!r}, which the {spec.name} needs")
    if model.nq != len(m.required["joint"]) or model.nu != 1:
        raise ValueError(f"{where} must have exactly the joints {m.required['joint']} and one actuator")
    timestep = m.timestep if timestep is None else timestep
    if model.opt.timestep != timestep:
        raise ValueError(f"{where} has timestep {model.opt.timestep}; the {spec.name} needs {timestep}")
    return model


_MODELS: dict[
    Any, Any
] = {}  # what a model was compiled from -> the MjModel: compiled once per process (MjData are per use)


def _compile(path: Path, text: str | None, where: str) -> mujoco.MjModel:
    """The MjModel of an MJCF file (and the files it includes, as they are now) or text, compiled
    once per process: every backend, recording and digest of a sweep shares it (nothing in
    bqlmj writes into a model; each makes its own MjData)."""
    import hashlib

    key: tuple[Any, ...]
    if text is not None:
        key = ("text", hashlib.sha256(text.encode()).hexdigest())
    else:
        files = [f for f in model_files(path) if f.is_file()]
        key = ("file", str(path.resolve()), tuple((str(f), f.stat().st_mtime_ns, f.stat().st_size) for f in files))
    model = _MODELS.get(key)
    if model is None:
        try:
            model = (
                mujoco.MjModel.from_xml_string(text) if text is not None else mujoco.MjModel.from_xml_path(str(path))
            )
        except ValueError as e:
            raise ValueError(f"{where} does not load: {str(e).splitlines()[0]}") from None
        _MODELS[key] = model
    return model


# Inertial and joint fields the physics reads from the bodies, which a physics-only copy must carry unchanged.
INERTIA = ("body_mass", "body_inertia", "body_ipos", "body_iquat", "body_pos", "body_quat", "dof_M0", "dof_invweight0")
DRAWN = ("geoms", "cameras", "lights")  # what a physics-only copy leaves out of the model's spec


def physics_only(model: mujoco.MjModel, path: Path | None, text: str | None) -> mujoco.MjModel | None:
    """A copy of ``model`` (compiled from ``path`` or ``text``) without its geoms, cameras and
    lights, made through ``mujoco.MjSpec`` once per process, if the physics does not read them: no
    contact can exist and the bodies' masses and inertias come out the same (``<inertial>``, not
    the geoms). mj_kinematics then places no geom each step (18% of a learning step's profile).
    Checked at load: ``VERIFY_STATES`` random states' mj_step, bit for bit, against the model's. None
    where the copy would differ; the model itself then steps. Drawing and recording read the model."""
    if can_collide(model) or model.nsite or model.ntendon or model.nsensor or model.nflex:
        return None  # geoms the physics may read (contacts, or sites and wraps placed with them)
    key = ("physics-only", id(model))
    if key not in _MODELS:
        spec = mujoco.MjSpec.from_string(text) if text is not None else mujoco.MjSpec.from_file(str(path))
        for kind in DRAWN:
            for element in list(getattr(spec, kind)):
                spec.delete(element)
        try:
            copy = spec.compile()
        except ValueError:  # e.g. a body whose mass came from its geoms has none left
            copy = None
        same = copy is not None and all(np.array_equal(getattr(copy, f), getattr(model, f)) for f in INERTIA)
        _MODELS[key] = (model, copy if same and _same_steps(copy, model) else None)  # model held: its id stays its own
    return _MODELS[key][1]


def _same_steps(a: mujoco.MjModel, b: mujoco.MjModel) -> bool:
    """Whether mj_step on ``a`` and ``b`` gives the same state bit for bit, from random states."""
    if (a.nq, a.nv, a.nu) != (b.nq, b.nv, b.nu):
        return False
    da, db = mujoco.MjData(a), mujoco.MjData(b)
    fields = ("qpos", "qvel", "qacc", "time")
    return steps_agree((da, lambda: mujoco.mj_step(a, da)), (db, lambda: mujoco.mj_step(b, db)), fields)


def variant_model(task: TaskSpec, model_file: str | None = None, variant: Variant | None = None) -> Path:
    """The model file a run reads: ``model_file``, else the physics ``variant``'s (a
    ``bqlmj.variants.Variant``, or None), else the task's own."""
    spec, m = task, _mujoco(task)
    if model_file:
        return Path(model_file)
    own = variant.file(spec.name) if variant is not None else None
    return model_path(own or m.model)


def model_files(path: Path) -> list[Path]:
    """The MJCF file and every file it ``<include>``s, recursively (paths as MuJoCo
    resolves them: relative to the main file's folder)."""
    import xml.etree.ElementTree as ET

    root_dir, seen, todo = path.parent, [], [path]
    while todo:
        f = todo.pop(0)
        if f in seen:
            continue
        seen.append(f)
        try:
            tree = ET.parse(f)
        except (ET.ParseError, OSError):
            continue  # MuJoCo has already accepted or rejected the model; hash what can be read
        todo += [root_dir / inc.attrib["file"] for inc in tree.iter("include") if inc.get("file")]
    return seen


def model_digest(
    task: TaskSpec, path: str | os.PathLike[str] | None = None, variant: Variant | None = None
) -> dict[str, Any]:
    """sha256 of every file the model reads and of the model as MuJoCo compiled it (MJB)."""
    import hashlib

    spec = task
    _mujoco(spec)
    path = Path(path) if path is not None else variant_model(spec, None, variant)
    model = load_model(spec, path, model_timestep(spec, variant))
    buf = np.zeros(mujoco.mj_sizeModel(model), dtype=np.uint8)
    mujoco.mj_saveModel(model, None, buf)
    files = [f for f in model_files(path) if f.is_file()]
    return {
        "files": {os.path.relpath(f, path.parent): hashlib.sha256(f.read_bytes()).hexdigest() for f in files},
        "compiled": hashlib.sha256(buf.tobytes()).hexdigest(),
    }


def model_timestep(spec: TaskSpec, variant: Variant | None = None, params: Any = None) -> float:
    """The model timestep a run needs: the control step, over the ``variant``'s sub-steps."""
    dt = getattr(params, "dt", None) or _mujoco(spec).timestep
    return dt / variant.substeps if variant is not None else dt
