"""findfoot: FIND foot models, meshes and measurements on numpy arrays.

The Python face of the ``find`` suite (the ``find-*`` command-line tools): the same library,
called in-process. Lengths are metres; the canonical frame is +X heel to toe, +Z up (the
FIND template's). Every function's options default to the matching tool's flags, so a call
gives what the tool gives on the same input.

    import findfoot as ff
    scan = ff.read_mesh("scan.ply", units="mm")          # a millimetre scan, read in metres
    sliced = ff.slice(scan, height=0.08)                  # canonical frame, cut 8 cm up, capped
    template = ff.resample(ff.read_mesh("template.ply"), faces=5000).mesh
    reg = ff.register(template, sliced.mesh)              # 9 parameters, FIND's order
    model = ff.Model("model/")                            # find-train train / import-onnx
    fit = model.fit_scan(template, sliced.mesh)           # codes + registration
    print(ff.measure(fit.mesh)["foot_length_mm"])

Errors are :class:`FindError` (a ``ValueError``) naming the place and the fix, or
``OSError`` for the file system. The manual is ``docs/python.md`` in the repository.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Dict, List, Optional, Sequence, Tuple, Union
import sys as _sys
import warnings as _warnings

import numpy as np

from . import _findfoot as _native
from ._findfoot import FindError, Mesh, __version__

# The option defaults of register, Model.fit_scan and Model.fit_images: the library's own
# (what the tools' flags default to), read once from the native module.
_DEFAULTS: Dict[str, Dict[str, Any]] = json.loads(_native.defaults())

__all__ = [
    "FindError",
    "Mesh",
    "Model",
    "Registration",
    "Resampled",
    "Sliced",
    "ScanFit",
    "ImageFit",
    "__version__",
    "apply_registration",
    "evaluate",
    "from_trimesh",
    "measure",
    "procedural_foot",
    "procedural_scan",
    "read_mesh",
    "read_mesh_bytes",
    "register",
    "resample",
    "scale_to_foot_length",
    "slice",
    "to_trimesh",
    "write_mesh",
]


def __dir__() -> List[str]:
    """``dir(findfoot)``: the API (``__all__``), not the modules it is written with."""
    return sorted(__all__)

PathLike = Union[str, "Path"]


def _renamed(old: str, old_value: Any, new: str, new_value: Any, how: str = "") -> Any:
    """A keyword renamed to its flag's name: the old one still taken, with a warning (``how``
    says how the new one differs, when it does)."""
    if old_value is None:
        return new_value
    _warnings.warn(
        f"{old}= is now {new}= (the tool's flag's name{how}); {old}= will be removed",
        DeprecationWarning,
        stacklevel=3,
    )
    return old_value


def _metres(mesh: Mesh, units: str) -> Mesh:
    """``mesh`` in metres for ``units=`` (the library itself refuses, naming the mesh's role,
    a mesh that cannot be metres when ``units="auto"``)."""
    return mesh if units == "auto" else mesh.in_metres(units)


def read_mesh(path: PathLike, *, format: Optional[str] = None, units: str = "auto", strict: bool = False) -> Mesh:
    """Reads an OBJ (with its MTL and texture), PLY (ASCII or binary, with colours, UVs,
    texture, keypoints and custom attributes) or STL (binary or ASCII) file.

    ``format`` overrides the extension (``"obj"``, ``"ply"``, ``"stl"``). ``units`` is what
    the coordinates are in: ``"auto"`` (metres, refused with the units it looks like when
    the mesh is larger than a foot can be), ``"m"``, ``"cm"`` or ``"mm"`` (scaled into
    metres). Problems in attributes (a missing texture, bad UV indices) drop the attribute
    with a ``UserWarning``, or raise :class:`FindError` with ``strict=True``; bad geometry
    always raises.
    """
    return _native.read_mesh(str(path), format=format, units=units, strict=strict)


def read_mesh_bytes(data: bytes, format: str, *, units: str = "auto", strict: bool = False) -> Mesh:
    """Reads a mesh from the bytes of an OBJ, PLY or STL file (``format`` names which; an OBJ
    so read has no folder to find its MTL in). ``units`` and ``strict`` as in :func:`read_mesh`.
    ``Mesh.to_bytes(format)`` is the other way."""
    return _native.read_mesh_bytes(bytes(data), format, units=units, strict=strict)


def write_mesh(
    mesh: Mesh, path: PathLike, *, format: Optional[str] = None, ascii: bool = False, sidecars: bool = False
) -> List[Path]:
    """Writes a mesh as OBJ (with MTL and PNG when textured), PLY (binary little-endian,
    or text with ``ascii=True``; texture as ``STEM.png``) or binary STL, atomically: the
    file appears whole or not at all. With ``sidecars=True``, also ``STEM.NAME.npy`` per face
    mask and ``STEM.keypoints.csv`` (what ``--sidecars`` writes). Returns the paths written
    (the mesh first; the MTL and texture files are beside it).
    """
    return [Path(p) for p in _native.write_mesh(mesh, str(path), format=format, ascii=ascii, sidecars=sidecars)]


@dataclass
class Resampled:
    """A resampled mesh and where each of its vertices lies on the input: vertex ``i`` is
    ``sum_k map_barycentric[i, k] * input.vertices[input.faces[map_faces[i], k]]``."""

    mesh: Mesh
    map_faces: np.ndarray
    map_barycentric: np.ndarray


def resample(
    mesh: Mesh,
    faces: Optional[int] = None,
    *,
    method: str = "auto",
    iterations: Optional[int] = None,
    preserve_boundary: bool = False,
    boundary_weight: float = 1.0,
    preserve_normal: bool = False,
    optimal_placement: bool = True,
    planar_quadric: bool = False,
    planar_weight: float = 0.001,
    quality_threshold: float = 0.3,
    exact: bool = True,
) -> Resampled:
    """Brings a mesh to about ``faces`` faces (``find-template-resample``): ``method="auto"``
    decimates (quadric edge collapse, MeshLab's options and defaults) or subdivides past the
    target and decimates back; ``"qem"`` only decimates; ``"loop"`` / ``"midpoint"``
    subdivide ``iterations`` times or until at least ``faces``. Colours, UVs (seams kept),
    face masks and labels and keypoints are carried across.
    """
    m, f, b = _native.resample(
        mesh,
        faces,
        method,
        iterations,
        preserve_boundary,
        boundary_weight,
        preserve_normal,
        optimal_placement,
        planar_quadric,
        planar_weight,
        quality_threshold,
        exact,
    )
    return Resampled(m, f, b)


@dataclass
class Sliced:
    """A sliced foot: the canonical, cut and capped mesh (``cap`` face mask) and how it was
    made. ``matrix`` (4×4, column vectors) maps input to canonical coordinates."""

    mesh: Mesh
    matrix: np.ndarray
    ankle_length: float
    #: How it was sliced: the object ``find-slice --transform`` writes as its JSON sidecar
    #: (``plane``, ``cut_plane``, ``height``, ``convention``, ``side``, ``transform``, …), less
    #: ``input``.
    info: Dict[str, Any] = field(default_factory=dict)


def slice(
    mesh: Mesh,
    *,
    height: Optional[float] = None,
    at_plane: bool = False,
    from_: str = "heel",
    plane: Optional[Tuple[Sequence[float], Sequence[float]]] = None,
    tolerance: float = 1e-7,
    refine: bool = False,
    keep_all: bool = False,
    units: str = "auto",
) -> Sliced:
    """Slices a raw foot scan (``find-slice``): fits the slice plane to its longest open
    boundary (or to the ``cap`` faces of a closed mesh; or takes ``plane=(point, normal)``,
    normal away from the foot), moves it into the canonical frame, cuts it ``height`` metres
    above its heel (``from_="lowest"``: above its lowest point, for a leg square to the sole; or at
    the plane itself with ``at_plane=True``), caps the cut and keeps the largest component.
    ``height=None`` is ``find-slice``'s default: 0.08, or the scan's own top where it ends
    lower (``info["lowered_from"]`` then holds 0.08); a height given is refused when the scan
    ends under it.
    """
    mesh = _metres(mesh, units)
    m, native = _native.slice_mesh(mesh, height, at_plane, from_, plane, tolerance, refine, keep_all)
    info = json.loads(native["report"])
    return Sliced(m, native["matrix"], info["ankle_length"], info)


@dataclass
class Registration:
    """A 9-DoF registration (``find-register``): ``params`` float32 in FIND's order
    ``tx ty tz rx ry rz sx sy sz`` (metres, XYZ Euler radians, scales) and ``convention``
    (``"row"``: FIND's ``p' = ((p * s) @ R) + t``); ``registered`` is the template moved."""

    params: np.ndarray
    convention: str
    chamfer_mm: float
    chamfer_squared_mm2: float
    iterations: int
    registered: Mesh


def register(
    template: Mesh,
    scan: Mesh,
    *,
    steps: int = _DEFAULTS["register"]["steps"],
    lr: Optional[float] = None,
    samples: int = _DEFAULTS["register"]["samples"],
    distance: str = _DEFAULTS["register"]["distance"],
    trim: float = _DEFAULTS["register"]["trim"],
    init: bool = _DEFAULTS["register"]["init"],
    init_candidates: int = _DEFAULTS["register"]["init_candidates"],
    init_steps: int = _DEFAULTS["register"]["init_steps"],
    optimiser: str = _DEFAULTS["register"]["optimiser"],
    momentum: float = _DEFAULTS["register"]["momentum"],
    seed: int = _DEFAULTS["register"]["seed"],
    convention: str = _DEFAULTS["register"]["convention"],
    max_distance_mm: Optional[float] = None,
    params: Optional[Sequence[float]] = None,
    warmup_samples: int = _DEFAULTS["register"]["warmup_samples"],
    warmup: float = _DEFAULTS["register"]["warmup"],
    whole: bool = _DEFAULTS["register"]["whole"],
    units: str = "auto",
    candidates: Optional[int] = None,
    max_mean_distance: Optional[float] = None,
    start: Optional[Sequence[float]] = None,
) -> Registration:
    """Registers ``template`` to ``scan`` by chamfer over translation, rotation and
    anisotropic scale (``find-register``, the same defaults): a robust start from principal
    axes and flips (``init``), then Adam with cosine decay (``lr`` by default Adam's 0.005, or
    1e-5 with ``optimiser="sgd"``, as the tool's). ``trim`` drops that fraction of
    the largest distances (partial scans); ``params`` (9 values) starts from them instead of
    the initialisation; ``max_distance_mm``: the final mean distance above which it fails (by
    default 2 % of the template's bounding-box diagonal).
    ``warmup_samples`` per side are drawn for the candidates' refinement and the first
    ``warmup`` of the steps (0: ``samples`` throughout). Only where the scan has surface is
    compared (its ``cap`` and ``fill`` faces, the template's cap and the rims of its openings
    left out) unless ``whole``. Raises :class:`FindError` when the result is still far from
    the scan. (Old names, still taken: ``candidates=`` for ``init_candidates=``, ``start=``
    for ``params=``, ``max_mean_distance=`` in metres for ``max_distance_mm=``.)
    """
    init_candidates = _renamed("candidates", candidates, "init_candidates", init_candidates)
    params = _renamed("start", start, "params", params)
    if max_mean_distance is not None:
        max_distance_mm = _renamed(
            "max_mean_distance", max_mean_distance * 1e3, "max_distance_mm", None, ", in millimetres"
        )
    d = _native.register_mesh(
        template,
        _metres(scan, units),
        steps,
        lr,
        samples,
        distance,
        trim,
        init,
        init_candidates,
        init_steps,
        optimiser,
        momentum,
        seed,
        convention,
        None if max_distance_mm is None else max_distance_mm / 1e3,
        None if params is None else [float(v) for v in params],
        warmup_samples,
        warmup,
        whole,
    )
    return Registration(**d)


def apply_registration(mesh: Mesh, params: Sequence[float], *, convention: str = "row") -> Mesh:
    """The 9 registration parameters (FIND's order) applied to a mesh."""
    return _native.apply_registration(mesh, [float(v) for v in params], convention)


def evaluate(
    pred: Mesh,
    truth: Mesh,
    *,
    samples: int = 10_000,
    seed: int = 0,
    z_cutoff: Optional[float] = None,
    views: int = 50,
    view_size: int = 128,
    view_distance: float = 0.3,
    sigma: float = 1e-4,
    keypoints: Optional[Sequence[str]] = None,
    pred_keypoints: Optional[Dict[str, Sequence[float]]] = None,
    truth_keypoints: Optional[Dict[str, Sequence[float]]] = None,
    mask: bool = True,
    units: str = "auto",
    pred_units: str = "auto",
) -> Dict[str, Any]:
    """The metrics of ``find-eval`` for one prediction against its truth (both metres, one
    frame): point-to-surface distances both ways (mean, RMS, median, p95, max, mm), FIND's
    squared chamfer (mm²) and its z-cutoff variant, keypoint distances (the meshes' own
    keypoints, or positions given by name), soft and hard silhouette IoU over ``views``
    cameras (cap faces left out unless ``mask=False``). Returns a dict.
    """
    text = _native.evaluate(
        _metres(pred, pred_units),
        _metres(truth, units),
        samples,
        seed,
        z_cutoff,
        views,
        view_size,
        view_distance,
        sigma,
        None if keypoints is None else list(keypoints),
        _positions(pred_keypoints),
        _positions(truth_keypoints),
        mask,
    )
    return json.loads(text)


def _positions(k: Optional[Dict[str, Sequence[float]]]) -> Optional[Dict[str, List[float]]]:
    if k is None:
        return None
    return {str(name): [float(v) for v in np.asarray(p, dtype=float).ravel()] for name, p in k.items()}


def measure(
    mesh: Mesh, *, side: str = "auto", sole_plane: str = "auto", loading: str = "auto", units: str = "auto"
) -> Dict[str, Any]:
    """Foot measurements for shoe fitting (``find-measure``): foot and ball length, ball
    and heel breadth, ball and instep girth, instep and arch height, arch height index,
    ankle width, toe tips and shape, shoe sizes (Mondopoint, EU, UK, US, breadth class),
    landmarks, girth loops and the foot frame, in a dict (millimetres; positions in metres).
    ``side``: ``"auto"``, ``"left"``, ``"right"``; ``sole_plane``: ``"auto"`` (levelled
    along the foot) or ``"z0"``; ``loading``: ``"auto"`` (standing when the sole is pressed flat or unseen), ``"unloaded"`` or ``"standing"``.
    """
    return json.loads(_native.measure(_metres(mesh, units), side, sole_plane, loading))


def scale_to_foot_length(mesh: Mesh, length_mm: float) -> Tuple[Mesh, float]:
    """A mesh in unknown units (phone photogrammetry, structure from motion) scaled so that
    its foot measures ``length_mm`` millimetres, heel to the longest toe, as :func:`measure`
    measures it (the tools' ``--foot-length``); returns the scaled copy and the factor (the
    mesh's units in metres)."""
    return _native.scale_to_foot_length(mesh, float(length_mm))


def procedural_foot(faces: int = 20000) -> Mesh:
    """The built-in procedural foot (``find-shapes foot -n FACES``): closed, in the
    canonical frame, with vertex colours, UVs, keypoints and its ``cap`` and ``sole`` face
    masks."""
    return _native.procedural_foot(faces)


def procedural_scan(faces: int = 20000, *, seed: int = 0) -> Tuple[Mesh, np.ndarray]:
    """The procedural foot as a raw scan (``find-shapes scan``): open at the ankle, turned
    and moved at random from ``seed``; with the 4×4 matrix (column vectors) that placed it."""
    return _native.procedural_scan(faces, seed)


@dataclass
class ScanFit:
    """A model fitted to a scan: the mesh (on the scan, with vertex colours), the same mesh
    in the scan's canonical frame (``canonical``, what ``measure`` takes), the codes, the
    registration (9 float32, row convention, in the scan's centred canonical frame:
    ``centre`` is added after it), the side it was fitted as, how the scan was read
    (``notes``), the mean surface distance after registration, after fitting the codes and
    after the detail stage (``refined_mm``), and the model's own foot before that stage in
    the canonical frame (``model_canonical``; None without the stage)."""

    mesh: Mesh
    shape: np.ndarray
    pose: np.ndarray
    texture: np.ndarray
    registration: np.ndarray
    centre: List[float]
    canonical: Mesh
    right: bool
    notes: List[str]
    registered_mm: float
    fitted_mm: float
    refined_mm: Optional[float]
    fitted_faces: int
    model_canonical: Optional[Mesh]
    seconds: float
    log: List[Dict[str, float]]


@dataclass
class ImageFit:
    """A model fitted to silhouettes: the mesh in the cameras' frame, the codes, the
    registration from the template's frame (9 float32, row convention), per-view hard and
    soft IoU, the loss terms at the start and the end, every step, and the fitted
    silhouettes (one (H, W) bool array per camera)."""

    mesh: Mesh
    shape: np.ndarray
    pose: np.ndarray
    texture: np.ndarray
    registration: np.ndarray
    views: List[Dict[str, float]]
    first: Dict[str, float]
    last: Dict[str, float]
    log: List[Dict[str, float]]
    seconds: float
    silhouettes: List[np.ndarray]


class Model:
    """A trained FIND model: a folder written by ``find-train train`` or ``find-train
    import-onnx`` (config.json, weights.safetensors, template.json, and the codes or
    latents.json). The network runs on the CPU."""

    def __init__(self, path: PathLike):
        self._m = _native.Model(str(path))

    def __repr__(self) -> str:
        return repr(self._m)

    @property
    def path(self) -> Path:
        """The model folder."""
        return Path(self._m.path)

    @property
    def code_sizes(self) -> Dict[str, int]:
        """Code lengths: ``{"shape": n, "pose": n, "texture": n}`` (pose 0 for a T-pose-only model)."""
        return dict(self._m.code_sizes)

    @property
    def scans(self) -> List[str]:
        """The training scans whose codes the folder holds (empty for an imported network)."""
        return list(self._m.scans)

    def mean_codes(self) -> Dict[str, np.ndarray]:
        """The mean code of each kind (``shape``, ``pose``, ``texture``), float32."""
        return dict(self._m.mean_codes())

    def code_distribution(self) -> Dict[str, Dict[str, np.ndarray]]:
        """Each kind's code distribution: ``mean``, principal ``directions`` (k, n) and
        their ``stddev`` (k,). A code at σ offsets ``a``: ``mean + a @ (stddev[:, None] * directions)``."""
        return {k: dict(v) for k, v in self._m.code_distribution().items()}

    def scan_codes(self, name: str) -> Dict[str, np.ndarray]:
        """A training scan's codes and registration (``find-train sample --scan``)."""
        return dict(self._m.scan_codes(name))

    def sample(
        self,
        template: Mesh,
        shape: Optional[np.ndarray] = None,
        pose: Optional[np.ndarray] = None,
        texture: Optional[np.ndarray] = None,
        *,
        scan: Optional[str] = None,
    ) -> Mesh:
        """The template deformed by the network at the codes (the mean code for each one
        left out), with the network's vertex colours and the template's keypoints and face
        masks, in the template's frame (``find-train sample``). ``scan="0001-A"``: a training
        scan's codes, placed on that scan."""
        return self._m.sample(template, shape, pose, texture, scan)

    def fit_scan(
        self,
        template: Mesh,
        scan: Mesh,
        *,
        steps: int = _DEFAULTS["fit_scan"]["steps"],
        lr: float = _DEFAULTS["fit_scan"]["lr"],
        samples: int = _DEFAULTS["fit_scan"]["samples"],
        register_steps: int = _DEFAULTS["fit_scan"]["register_steps"],
        register_init: bool = _DEFAULTS["fit_scan"]["register_init"],
        side: str = _DEFAULTS["fit_scan"]["side"],
        right: bool = False,
        weight_smooth: float = _DEFAULTS["fit_scan"]["weight_smooth"],
        trim: float = _DEFAULTS["fit_scan"]["trim"],
        weight_prior: float = _DEFAULTS["fit_scan"]["weight_prior"],
        seed: int = _DEFAULTS["fit_scan"]["seed"],
        locate: bool = _DEFAULTS["fit_scan"]["locate"],
        whole: bool = _DEFAULTS["fit_scan"]["whole"],
        fit_faces: int = _DEFAULTS["fit_scan"]["fit_faces"],
        refine: int = _DEFAULTS["fit_scan"]["refine"],
        units: str = "auto",
        progress: Union[Progress, None, bool] = None,
        smooth: Optional[float] = None,
        partial: Optional[bool] = None,
    ) -> ScanFit:
        """Fits the model (frozen) to a scan in metres, anywhere and in any scanner's
        convention (``find-fit scan``, the same defaults): the foot placed by its geometry
        (``locate``), its side read from it (``side="auto"``; ``"left"``, ``"right"``, or
        ``right=True``), registration, then the codes by chamfer with Adam, compared only
        where the scan has surface (unless ``whole``). ``trim`` for a partial scan, with
        ``weight_prior`` (e.g. 0.01) to keep the codes of what the scan lacks among the
        trained feet. The codes are fitted on a ``fit_faces``-face decimation of a finer
        template and the network evaluated at its own vertices; ``refine`` iterations of the
        detail stage then deform that foot onto the scan where it has surface (0: the model's
        foot alone, which is ``model_canonical`` otherwise). ``progress(stage, done, total)``
        is called as the fit goes (``"register"`` 0/1 and 1/1, then ``"codes"`` step by step,
        at most every 0.1 s and at the last step); by default a line on stderr when it is a
        terminal, ``False`` for none. An exception it raises is raised when the fit ends.
        (Old names, still taken: ``smooth=`` for ``weight_smooth=``, ``partial=`` for ``not
        whole``.)"""
        weight_smooth = _renamed("smooth", smooth, "weight_smooth", weight_smooth)
        if partial is not None:
            whole = not _renamed("partial", partial, "whole", None, ", its opposite")
        d = self._m.fit_scan(
            template, _metres(scan, units), steps, lr, samples, register_steps, register_init, "right" if right else side, weight_smooth,
            trim, weight_prior, seed, locate, not whole, fit_faces, refine, _progress(progress, "fit_scan"),
        )
        d["log"] = json.loads(d["log"])
        return ScanFit(**d)

    def fit_images(
        self,
        template: Mesh,
        cameras: Union[PathLike, Sequence[Dict[str, Any]], str],
        masks: Sequence[np.ndarray],
        *,
        images: Optional[Sequence[np.ndarray]] = None,
        steps: int = _DEFAULTS["fit_images"]["steps"],
        register_steps: int = _DEFAULTS["fit_images"]["register_steps"],
        lr: float = _DEFAULTS["fit_images"]["lr"],
        lr_registration: float = _DEFAULTS["fit_images"]["lr_registration"],
        sigma: float = _DEFAULTS["fit_images"]["sigma"],
        sigma_end: float = _DEFAULTS["fit_images"]["sigma_end"],
        weight_silhouette: float = _DEFAULTS["fit_images"]["weight_silhouette"],
        weight_rgb: float = _DEFAULTS["fit_images"]["weight_rgb"],
        weight_prior: float = _DEFAULTS["fit_images"]["weight_prior"],
        starts: int = _DEFAULTS["fit_images"]["starts"],
        registration: Optional[Sequence[float]] = None,
        fix_scale: bool = _DEFAULTS["fit_images"]["fix_scale"],
        fix_registration: bool = _DEFAULTS["fit_images"]["fix_registration"],
        right: bool = _DEFAULTS["fit_images"]["right"],
        coarse: Union[str, int] = _DEFAULTS["fit_images"]["coarse"],
        fit_faces: int = _DEFAULTS["fit_images"]["fit_faces"],
        progress: Union[Progress, None, bool] = None,
        lr_codes: Optional[float] = None,
        start: Optional[Sequence[float]] = None,
    ) -> ImageFit:
        """Fits the model (frozen) to multi-view silhouettes (``find-fit images``, the same
        defaults): ``cameras`` is a camera JSON file, its text, or the list of dicts
        ``find-render`` writes; ``masks`` one (H, W) array per camera (bool, uint8 with
        foreground > 127, or floats > 0.5); ``images`` optional (H, W, 3) RGB for the colour
        term. The registration starts from a search over orientations unless ``registration``
        (9 values, find-register's order, as ``--registration``'s file holds).
        ``coarse``: ``"auto"`` (most steps at 64–128 px a side, the last tenth at the masks'
        size) or a factor (1: every step at the masks' size); ``fit_faces``: a finer
        template is fitted on its decimation to about that many faces (0: as it is).
        ``progress(stage, done, total)``: ``"search"`` 1/1 once the start search is done, then
        ``"fit"`` step by step (every start's registration steps counted), as for
        :meth:`fit_scan`. (Old names, still taken: ``lr_codes=`` for ``lr=``, the codes' rate,
        ``start=`` for ``registration=``.)"""
        lr = _renamed("lr_codes", lr_codes, "lr", lr)
        registration = _renamed("start", start, "registration", registration)
        d = self._m.fit_images(
            template,
            _cameras_text(cameras),
            list(masks),
            None if images is None else list(images),
            steps,
            register_steps,
            lr,
            lr_registration,
            sigma,
            sigma_end,
            weight_silhouette,
            weight_rgb,
            weight_prior,
            starts,
            None if registration is None else [float(v) for v in registration],
            fix_scale,
            fix_registration,
            right,
            str(coarse),
            int(fit_faces),
            _progress(progress, "fit_images"),
        )
        for k in ("views", "first", "last", "log"):
            d[k] = json.loads(d[k])
        return ImageFit(**d)


#: A fit's progress callback: ``progress(stage, done, total)``.
Progress = Callable[[str, int, int], None]


def _progress(progress: Optional[Progress], what: str) -> Optional[Progress]:
    """The callback a fit reports to: the caller's, or, when there is none and stderr is a
    terminal, a line on stderr redrawn in place (as the tools' progress; nothing when stderr
    is a file or a pipe). ``progress=False`` is silent everywhere."""
    if progress is False:
        return None
    if progress is not None:
        return progress
    if not (hasattr(_sys.stderr, "isatty") and _sys.stderr.isatty()):
        return None

    def line(stage: str, done: int, total: int) -> None:
        end = "\n" if done >= total and stage in ("codes", "fit") else ""
        _sys.stderr.write(f"\rfindfoot: {what}: {stage} {done}/{total}\x1b[K{end}")
        _sys.stderr.flush()

    return line


def _cameras_text(cameras: Any) -> str:
    if isinstance(cameras, (list, tuple)):
        return json.dumps(list(cameras))
    if isinstance(cameras, Path) or (isinstance(cameras, str) and not cameras.lstrip().startswith("[")):
        return Path(cameras).read_text()
    return str(cameras)


def to_trimesh(mesh: Mesh):
    """The mesh as a ``trimesh.Trimesh`` (``process=False``: vertices and faces as they
    are), with vertex colours, keypoints in ``metadata["keypoints"]`` and face attributes in
    ``face_attributes``. Needs trimesh."""
    import trimesh

    kwargs = {}
    if mesh.colors is not None:
        rgb = np.round(mesh.colors * 255.0).astype(np.uint8)
        kwargs["vertex_colors"] = np.concatenate([rgb, np.full((len(rgb), 1), 255, np.uint8)], axis=1)
    t = trimesh.Trimesh(
        vertices=mesh.vertices,
        faces=mesh.faces,
        vertex_normals=mesh.normals,
        process=False,
        face_attributes=mesh.face_attributes,
        vertex_attributes=mesh.vertex_attributes,
        **kwargs,
    )
    t.metadata["keypoints"] = dict(mesh.keypoints)
    return t


#: Face attributes trimesh's readers add for themselves, left out by :func:`from_trimesh`.
_TRIMESH_BOOKKEEPING = frozenset({"stl"})


def from_trimesh(t) -> Mesh:
    """A ``trimesh.Trimesh`` as a Mesh: vertices, faces, vertex colours (when its visual
    holds them), keypoints from ``metadata["keypoints"]`` and its face attributes (but
    trimesh's own ``stl`` attribute word)."""
    colors = None
    visual = getattr(t, "visual", None)
    if visual is not None and getattr(visual, "kind", None) == "vertex":
        colors = np.asarray(visual.vertex_colors)[:, :3]
    m = Mesh(np.asarray(t.vertices, dtype=np.float64), np.asarray(t.faces, dtype=np.int64), colors=colors)
    for name, values in getattr(t, "face_attributes", {}).items():
        # trimesh's own bookkeeping is not the mesh's: its STL reader keeps each facet's
        # 2-byte attribute word as `stl`.
        if name in _TRIMESH_BOOKKEEPING:
            continue
        m.set_face_attribute(name, np.asarray(values))
    k = t.metadata.get("keypoints") if hasattr(t, "metadata") else None
    if k:
        m.keypoints = {str(name): int(i) for name, i in k.items()}
    return m
