"""armcal: calibration of articulated-arm coordinate measuring machines (Rust engine).

Angles cross the boundary in degrees (as in armcal's files) unless a name says ``_rad``;
lengths are in mm. Errors: :class:`ArmcalError` (a ``ValueError``: bad input, the CLI's exit
code 2) and :class:`ArmcalComputationError` (a ``RuntimeError``: a computation failed, exit
code 1), with the CLI's messages.
"""

from os import PathLike
from typing import Any, Mapping, Optional, Sequence, TypedDict, Union

import numpy as np
import numpy.typing as npt

__version__: str
PAPER_SPHERE_DIAMETER_MM: float
"""The paper's standard sphere, mm (5/8 inch): ``verify``'s default diameter."""

StrPath = Union[str, PathLike]
ArrayLike = npt.ArrayLike
F64Array = npt.NDArray[np.float64]

class ArmcalError(ValueError):
    """Bad input: a file, a value or an option (the CLI's exit code 2)."""

class ArmcalComputationError(RuntimeError):
    """A computation failed: no convergence, undetermined, implausible or non-finite (the
    CLI's exit code 1)."""

class LinkDict(TypedDict):
    theta_offset_deg: float
    d_mm: float
    b_mm: float
    a_mm: float
    alpha_deg: float
    dalpha_deg: float
    min_deg: float
    max_deg: float

class PoseDict(TypedDict):
    translation_mm: list[float]
    rotation_deg: list[float]

class Machine:
    """An arm: links (DH-like parameters with Hayati twists), probe and base pose."""

    @staticmethod
    def from_toml(path: StrPath) -> "Machine":
        """Read a machine file (TOML); ArmcalError names the file, line and column."""
    @staticmethod
    def from_urdf(
        path: StrPath, base: str, tip: str, ball_diameter_mm: float = 0.0
    ) -> "Machine":
        """Import the serial chain from link ``base`` to link ``tip`` of a URDF file."""
    def to_toml(self, path: StrPath) -> None:
        """Write the machine file (TOML), atomically."""
    def export_urdf(
        self, original: StrPath, base: str, tip: str, path: StrPath
    ) -> list[dict[str, Any]]:
        """Write this machine back into the URDF it was imported from (``armcal export
        urdf``): only the joint origins of the chain ``base`` -> ``tip`` rewritten; returns
        the rewritten origins (joint, line, role, old/new xyz_m and rpy_rad as written,
        moved_mm, turned_deg). ArmcalError for a machine of another chain."""
    def toml(self) -> str:
        """The machine file's text (TOML)."""
    @property
    def name(self) -> str: ...
    @property
    def dof(self) -> int:
        """Number of joints (6 or 7)."""
    @property
    def links(self) -> list[LinkDict]:
        """The links, base to tip."""
    @property
    def tip_mm(self) -> list[float]:
        """The probe-ball centre in the last link's frame, mm."""
    @property
    def ball_diameter_mm(self) -> float: ...
    @property
    def base(self) -> PoseDict:
        """The base pose (x-y-z fixed-axis rotation, degrees)."""
    def fk(self, q_deg: ArrayLike) -> F64Array:
        """Probe-ball centres, mm, of joint angles in degrees: ``(n, dof)`` -> ``(n, 3)``,
        one pose ``(dof,)`` -> ``(3,)``. The CLI's joint-angle rule: an angle not finite or
        beyond one turn (360 deg) either way raises ``ArmcalError`` naming ``<q_deg>``, the
        line (pose i: i + 2) and the column; one outside the declared range is accepted. Releases the GIL and
        runs in parallel from 10 000 poses on; the figures are ``armcal fk``'s to the bit."""
    def jacobian(self, q_deg: ArrayLike) -> F64Array:
        """The ``(3, dof)`` Jacobian of the probe-ball centre (mm) with respect to the joint
        angles (rad) at one pose given in degrees."""

class FitResult:
    """A least-squares fit. Every shape has the attributes below; the shape's own are
    listed per fit function (``std_*`` are None where the fit cannot determine them)."""

    shape: str
    n_points: int
    rms_mm: float
    form_mm: float
    residuals_mm: F64Array
    centre_mm: F64Array
    diameter_mm: float
    normal: F64Array
    point_mm: F64Array
    direction: F64Array
    std_centre_mm: Optional[F64Array]
    std_diameter_mm: Optional[float]
    std_offset_mm: Union[None, float, F64Array]
    std_tilt_rad: Optional[F64Array]
    std_tilt_deg: Optional[F64Array]
    def as_dict(self) -> dict[str, Any]: ...

def fit_sphere(points: ArrayLike) -> FitResult:
    """Sphere through ``(n, 3)`` points, mm: centre_mm, diameter_mm, std_centre_mm,
    std_diameter_mm. Coordinates follow a point file's rule (finite, within 1e6 mm):
    others raise ``ArmcalError`` naming ``<points>``, the line (point i: i + 2) and the
    column."""

def fit_plane(points: ArrayLike) -> FitResult:
    """Plane: point_mm, normal, std_offset_mm (float), std_tilt_rad (2), std_tilt_deg (2)."""

def fit_line(points: ArrayLike) -> FitResult:
    """Line: point_mm, direction, std_offset_mm (2), std_tilt_rad (2), std_tilt_deg (2)."""

def fit_circle(points: ArrayLike) -> FitResult:
    """Circle (plane first, then the circle in it): centre_mm, normal, diameter_mm,
    std_centre_mm, std_diameter_mm."""

class MonteCarloDict(TypedDict):
    std: float
    lo95: float
    hi95: float

class ParamDict(TypedDict):
    """One unknown, as in the result JSON of ``armcal identify`` (the same keys and values).
    ``name`` ends in the unit of ``nominal``, ``value``, ``change``, ``std``, ``prior_std``
    and ``monte_carlo`` (``_mm`` or ``_rad``, as in the JSON); angles also in degrees, as
    every interface speaks them: ``nominal_deg``, ``value_deg``, ``change_deg``,
    ``std_deg``, ``prior_std_deg`` (None for lengths)."""
    name: str
    group: str
    unit: str
    nominal: float
    value: float
    change: float
    std: Optional[float]
    held: bool
    monte_carlo: Optional[MonteCarloDict]
    nominal_deg: Optional[float]
    value_deg: Optional[float]
    change_deg: Optional[float]
    std_deg: Optional[float]
    prior_std: Optional[float]
    prior_std_deg: Optional[float]

class GroupDict(TypedDict):
    name: str
    rows: int
    rms_mm: float
    max_mm: float

class Identification:
    """The result of :func:`identify`. Parameter values are in mm or rad (see the name)."""

    @property
    def params(self) -> list[ParamDict]: ...
    @property
    def unidentifiable(self) -> list[str]:
        """Combinations of parameters the data do not determine, in words."""
    @property
    def machine(self) -> Machine:
        """The corrected machine."""
    @property
    def residual_rms_mm(self) -> float: ...
    @property
    def condition_number(self) -> float: ...
    @property
    def observability_index(self) -> float: ...
    @property
    def singular_values(self) -> F64Array: ...
    @property
    def target_centres_mm(self) -> dict[str, F64Array]: ...
    @property
    def residuals_by_target(self) -> list[GroupDict]: ...
    @property
    def residuals_by_kind(self) -> list[GroupDict]: ...
    @property
    def solver(self) -> dict[str, Any]: ...
    @property
    def warnings(self) -> list[str]: ...
    def to_json(self) -> str:
        """The result file ``armcal identify --output`` writes."""

ArtefactsLike = Union[StrPath, Mapping[str, Any]]
"""A path to an artefacts TOML, or a dict of the same structure: ``nest`` and ``sphere``
(lists of dicts of ``name``, ``diameter_mm`` (spheres), optional ``position_mm``), ``length``
(list of dicts of ``between`` (two names), ``length_mm``, ``std_mm``), ``instrument`` (dict
of ``frame``). Values may be numpy numbers and arrays; None leaves a key out."""

Columns = Union[Mapping[str, Sequence[Any]], Any]
"""A pandas DataFrame or a dict of columns (name -> sequence), named as the CSV's columns;
NaN is an empty cell, a whole float is written as an integer."""

def artefacts_toml(artefacts: Mapping[str, Any]) -> str:
    """The TOML text an artefacts dict is read as: functions taking the dict read this text
    as the file ``<artefacts>``, so the lines their messages name are this text's lines.
    Not checked here."""

def identify(
    machine: Machine,
    data: Union[StrPath, Columns],
    artefacts: ArtefactsLike,
    params: str = "all",
    instrument_noise_mm: Optional[float] = None,
    encoder_noise_arcsec: Optional[float] = None,
    monte_carlo: int = 0,
    seed: int = 1,
    robust: bool = False,
    prior_scale: Optional[float] = None,
) -> Identification:
    """Identify every geometric parameter (``armcal identify``).

    ``data``: a path to an identification CSV, or a pandas DataFrame / dict of columns with
    the CSV's names (kind, target, theta1_deg..thetaN_deg, x_mm, y_mm, z_mm; NaN = empty
    cell); its errors name ``<data>`` and the line the row would have in a file (header =
    line 1). ``artefacts``: the artefacts TOML or a dict of its tables (bit-identical
    results). ``params``: ``all`` or a selection such as
    ``dalpha,link3.a,probe``. ``monte_carlo`` trials need the noise model; without one each
    data kind's noise is estimated from its residuals. ``robust``: down-weight rows beyond
    the screening threshold (Huber) instead of refusing them; ``prior_scale``: fix the
    scale of the prior's tolerances (else estimated from the data). The CLI's rules apply:
    ``instrument_noise_mm`` from 0 to 10, ``encoder_noise_arcsec`` from 0 to 3600,
    ``monte_carlo`` and ``seed`` whole numbers >= 0; anything else raises ``ArmcalError``
    with the CLI's message."""

def design(
    machine: Machine,
    artefacts: ArtefactsLike,
    postures: Optional[int] = None,
    task: Union[str, tuple[str, float], None] = None,
    seed: int = 1,
    candidates: int = 2000,
    instrument_noise_mm: float = 0.005,
    encoder_noise_arcsec: float = 2.0,
    positions_known: bool = False,
    target_std_mm: Optional[float] = None,
    max_postures: int = 300,
    layouts: int = 8,
) -> dict[str, Any]:
    """What to measure (``armcal design``): the postures that identify ``machine`` best
    for the task, and where the artefacts give no positions, where to put them.

    ``task``: ``"point"`` (default) or ``("length", L_mm)``. ``postures``: how many (1 to
    5000, default 60); or ``target_std_mm``: until the task's predicted standard uncertainty
    is this, within ``max_postures``. ``candidates``: postures per target to choose from (4
    to 50000); ``layouts``: candidate placements scored when positions are missing (1 to
    64). Returns a dict: ``curve_mm`` (the task's predicted standard uncertainty after k
    designed postures; index 0 before any), ``random_curve_mm`` (the same for random
    operator-like postures), ``postures_deg`` (n x dof, in the order chosen), ``targets``
    (each posture's target), ``unseen`` (words), ``pool_sizes``, ``point_std_max_mm``,
    ``length_500_std_max_mm`` and ``placement`` (None, or a dict of ``layout``, ``why``,
    ``artefacts_toml`` and ``layouts``). The figures are those of ``armcal design`` with the
    same options, to the bit; an option the CLI refuses raises ``ArmcalError``."""

class Calibration:
    """The result of :func:`calibrate`: the six perpendicularity errors da1..da6."""

    method: str
    delta_alpha_rad: list[float]
    delta_alpha_std_rad: Optional[list[float]]
    delta_alpha_deg: list[float]
    delta_alpha_arcsec: list[float]
    delta_alpha_correlation: Optional[list[list[float]]]
    residual_rms_mm: float
    n_points: int
    condition_number: Optional[float]
    chi2_per_dof: Optional[float]
    base_translation_mm: list[float]
    base_rotation_deg: list[float]
    warnings: list[str]
    machine: Machine
    nominal_name: str
    """The name of the nominal machine it was made for (``verify`` checks it)."""

def calibrate(
    machine: Machine,
    measurements: StrPath,
    method: str = "model",
    instrument_noise_mm: Optional[float] = None,
    encoder_noise_arcsec: Optional[float] = None,
) -> Calibration:
    """The paper's calibration (``armcal calibrate``) from a measurement CSV: ``model``
    (exact nonlinear least squares, optionally weighted) or ``paper`` (its formulas)."""

class SphereDict(TypedDict):
    diameter_mm: float
    centres_diameter_mm: float
    error_mm: float
    relative_error_pct: float
    centre_mm: list[float]
    form_mm: Optional[float]
    std_diameter_mm: Optional[float]

class VerifyDict(TypedDict):
    nominal_diameter_mm: float
    ball_diameter_mm: float
    n_points: int
    nominal: SphereDict
    corrected: Optional[SphereDict]

def verify(
    machine: Machine,
    points: Union[StrPath, ArrayLike, Columns],
    diameter_mm: float = ...,
    calibration: Union[None, StrPath, Calibration] = None,
    force: bool = False,
) -> VerifyDict:
    """The paper's verification on a standard sphere (``armcal verify --json``, the same
    dict to the bit): the points' joint angles through the nominal model and, with
    ``calibration``, the corrected one; a least-squares sphere to each, less the probe ball.

    ``points``: a path to the joint-angle log (CSV, theta1_deg..), a DataFrame / dict of its
    columns, or an ``(n, dof)`` array of degrees, read as the file ``<points>`` (row i =
    line i + 2: a NaN, an angle out of range, a wrong joint count raise the file's message).
    ``diameter_mm``: the artefact's certified diameter (default
    :data:`PAPER_SPHERE_DIAMETER_MM`). ``calibration``: None, a calibration result (JSON of
    ``armcal calibrate --output``) or a :class:`Calibration`; made for this machine's name,
    unless ``force``. Raises ArmcalComputationError when the centres' sphere is not larger
    than the probe ball."""

def standards_test(
    machine: Machine,
    log: Union[StrPath, Columns],
    artefacts: ArtefactsLike,
    suite: str,
    spec: Union[None, StrPath, Mapping[str, float]] = None,
) -> dict[str, Any]:
    """The ISO 10360-12 or ASME B89.4.22 figures of a test log (``armcal test SUITE
    --json``: the same dict to the bit; docs/standards.md).

    ``log``: a path to the log (CSV: test, position, articulation, target,
    theta1_deg..thetaN_deg) or a DataFrame / dict of its columns (read as ``<log>``).
    ``artefacts``: the spheres and calibrated lengths, a path or a dict. ``suite``:
    ``iso10360-12`` or ``b89.4.22``. ``spec``: limits in mm by figure name, a TOML path or a
    dict (``{"p_form_mm": 0.02}``), adds ``spec`` (limit_mm, pass per figure).

    Keys: ``machine``, ``suite``, the figures with data (``p_size_mm``, ``p_form_mm``,
    ``l_dia_mm``, ``e_uni_mm``; ``spat_max_mm``, ``spat_2sigma_mm``,
    ``effective_diameter_mm``, ``volumetric_max_mm``, ``volumetric_2sigma_mm``),
    ``per_position`` (per test: lists of dicts) and ``spec``."""
