"""SNAC regulator online: critic evaluator, trained-artifact loading, Eqs. 13-15.

A trained critic maps the normalised state X (Eq. 5) to the costate lambda.
With the discrete cost of Sec. III.A (the sampling period inside the sum), the
network's output lambda_{k+1} is directly the continuous-time costate of
Eqs. 13-15 (to O(dt): 1 % at dt = 0.01 s, docs/snac.md), so online the
optimal control is

.. math::

    U = -R_c^{-1} G(X)^T \\lambda(X)                                       \\quad (14)

denormalised by Eq. 9. Training (torch) lives in :mod:`controllers.snac_training`;
this module has no torch import, so that the closed loop, SNAC-NDI and the
harness load a critic with numpy only.

Artifacts: ``<key>.npz`` (weights) beside ``<key>.json`` (metadata), where the
key names the aircraft, the hash of its data and the hash of the training
settings (:func:`artifact_key`). They are looked up in the user cache
(``$HARNESS_CACHE_DIR``, default ``~/.cache/snac-ndi-harness``) and then in the
artifacts shipped with the package (``controllers/artifacts``). A file that
does not match (aircraft hash, settings, format, weight shapes, checksum) is
refused with the reason; none is ever used silently.
"""
from __future__ import annotations

import ast
import hashlib
import io
import json
import math
import sys
import threading
import tokenize
import zipfile
from functools import lru_cache
from pathlib import Path
from typing import Annotated

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, model_validator

from aircraft_models.affine import AffineModel, linearise
from aircraft_models.aircraft import AircraftData
from aircraft_models.cache import CACHE_ENV, user_cache_root
from aircraft_models.jit import kernel
from aircraft_models.normalisation import Normalisation
from aircraft_models.states import Controls, Observation

from .base import QC_PAPER, RC_PAPER, ControllerSettings, Reference

__all__ = ["CACHE_ENV", "Critic", "CriticArtifactError", "CriticNotFoundError", "FINGERPRINT_SOURCES", "FORMAT_VERSION",
           "LQRController", "MAX_METADATA_BYTES", "NORMALISATION_KEYS", "REQUIRED_KEYS", "SHIPPED_DIR",
           "SNACController", "SNACSettings", "TRIM_KEYS", "TRIM_MATCH_RTOL", "artifact_key", "artifact_payload",
           "cache_dir", "cached_critic", "critic_kernel", "critic_scratch", "critic_provenance", "critic_settings",
           "design_trim_metadata", "eq14", "load_critic", "lqr_costate_matrix", "lqr_from_settings",
           "model_fingerprint", "optimal_control", "read_artifact", "search_dirs", "snac_from_settings"]

#: version of the artifact layout; bump when the npz/json content changes meaning
FORMAT_VERSION = 1
SHIPPED_DIR = Path(__file__).parent / "artifacts"
#: how close (relative) a model's trim must be to the one a critic was trained about
TRIM_MATCH_RTOL = 1e-6
#: held while a critic is read or the equations fingerprinted. Both parse with :mod:`ast` (the fingerprint
#: its sources, ``np.load`` every .npy header), and CPython 3.11's AST constructor keeps its recursion depth
#: in interpreter-wide state: two threads parsing at once raise "SystemError: AST constructor recursion
#: depth mismatch". A campaign's batched samples build their controllers in threads (harness.fastloop).
_READ_LOCK = threading.RLock()


class SNACSettings(BaseModel):
    """Everything that defines a trained critic besides the aircraft data.

    Frozen and hashed: a changed value gives a new artifact key. Defaults are the
    paper's (Sec. III.A, V) where it gives one; the rest are documented in docs/snac.md.
    """

    model_config = ConfigDict(frozen=True, extra="forbid")

    dt_s: Annotated[float, Field(gt=0, le=0.1, description="sampling period of Eq. 10, s")] = 0.01
    qc: tuple[float, float, float, float] = Field(QC_PAPER, description="diag Qc of Eq. 13")
    rc: tuple[float, float] = Field(RC_PAPER, description="diag Rc of Eq. 13")
    hidden_layers: tuple[int, ...] = Field(
        (4, 6, 6), description="tanh layers of each of the four subnetworks; the paper's 4-6-6-1 with a "
                               "tanh 'input layer' of four neurons (MATLAB newff reading)")
    stage_step: Annotated[float, Field(gt=0, le=1)] = Field(0.05, description="C_i = stage_step * i")
    domain: Annotated[float, Field(gt=0, le=2)] = Field(1.0, description="C_I: last telescopic set |X|_inf <= C_I")
    samples_per_stage: Annotated[int, Field(ge=16)] = 1024
    holdout_samples: Annotated[int, Field(ge=16)] = 256
    target_steps: Annotated[int, Field(ge=1)] = Field(
        100, description="applications of Eq. 12 along the critic's own trajectory per target (1 = paper)")
    max_iterations: Annotated[int, Field(ge=1)] = Field(40, description="target/fit cycles allowed per stage")
    tolerance: Annotated[float, Field(gt=0)] = Field(
        1e-2, description="converged when the estimated relative fixed-point error on the held-out set is below")
    weight_floor: Annotated[float, Field(gt=0)] = Field(
        0.01, description="fits weight a sample by 1/max(|X|_inf, weight_floor)^2 (relative accuracy)")
    fit_iterations: Annotated[int, Field(ge=1)] = Field(60, description="L-BFGS iterations per fit")
    pretrain_iterations: Annotated[int, Field(ge=1)] = Field(400, description="L-BFGS iterations fitting LQR")
    pretrain_tolerance: Annotated[float, Field(gt=0)] = Field(
        2e-2, description="largest relative RMS error of the pre-trained critic against the LQR costate")
    seed: int = 0

    @model_validator(mode="after")
    def _check(self) -> "SNACSettings":
        if any(q < 0 for q in self.qc) or not any(q > 0 for q in self.qc):
            raise ValueError("qc must be non-negative and not all zero")
        if any(r <= 0 for r in self.rc):
            raise ValueError("rc must be positive")
        if not self.hidden_layers or any(n < 1 for n in self.hidden_layers):
            raise ValueError("hidden_layers needs at least one layer of at least one neuron")
        if self.stage_step > self.domain:
            raise ValueError("stage_step is larger than the domain")
        return self

    @property
    def stages(self) -> tuple[float, ...]:
        """C_1 < C_2 < ... < C_I = domain (Sec. III.A: C_i = 0.05 i, C_I = 1)."""
        n = int(math.floor(self.domain / self.stage_step + 1e-9))
        c = [round(self.stage_step * i, 12) for i in range(1, n + 1)]
        if c[-1] < self.domain - 1e-12:
            c.append(self.domain)
        return tuple(c)

    def content_hash(self) -> str:
        """Stable hash of the settings (keys sorted): trained critics key on it."""
        blob = json.dumps(self.model_dump(mode="json"), sort_keys=True).encode()
        return hashlib.sha256(blob).hexdigest()[:16]



def critic_settings(aircraft: AircraftData) -> SNACSettings:
    """The training settings of ``aircraft``'s critic: the defaults, with the aircraft's own Eq. 13 weights
    where its data give them (``critic_weights``; docs/snac.md, The c172p critic's weights)."""
    w = aircraft.critic_weights
    return SNACSettings() if w is None else SNACSettings(qc=w.qc, rc=w.rc)


# -- the linearised design (pre-training target and the LQR baseline; A, B from affine.linearise) --

def lqr_costate_matrix(A: np.ndarray, B: np.ndarray, qc, rc) -> np.ndarray:
    """P of the continuous algebraic Riccati equation: the LQR costate is lambda = P X."""
    from scipy.linalg import solve_continuous_are  # here: a flight with a trained critic needs no scipy.linalg

    return solve_continuous_are(A, B, np.diag(qc), np.diag(rc))


# -- the critic evaluator ----------------------------------------------------------------

class CriticArtifactError(ValueError):
    """A critic artifact that cannot be used (corrupt, mismatched, unconverged); names the reason."""


class CriticNotFoundError(FileNotFoundError):
    """No trained critic matches the aircraft data and settings; says how to train one."""


def _weight_shapes(hidden: tuple[int, ...]) -> dict[str, tuple[int, ...]]:
    sizes = (4, *hidden, 1)
    shapes: dict[str, tuple[int, ...]] = {"scale": (4,), "in_scale": (4,)}
    for i, (n_in, n_out) in enumerate(zip(sizes[:-1], sizes[1:])):
        shapes[f"W{i}"] = (4, n_in, n_out)
        shapes[f"b{i}"] = (4, n_out)
    return shapes


def _block_diag(blocks: list[np.ndarray]) -> np.ndarray:
    """The blocks on the diagonal of a zero matrix (scipy.linalg's ``block_diag``, without importing scipy)."""
    out = np.zeros((sum(b.shape[0] for b in blocks), sum(b.shape[1] for b in blocks)))
    r = c = 0
    for b in blocks:
        out[r:r + b.shape[0], c:c + b.shape[1]] = b
        r, c = r + b.shape[0], c + b.shape[1]
    return out


class Critic:
    """The trained critic lambda(X) in numpy: four subnetworks fused into one network.

    The subnetworks' layers are stacked (first layer) and block-diagonal (the
    rest), the input and output scales and the zero-at-trim shift are folded
    into the first and last layers, and each layer's bias is an extra column fed
    by a constant 1, so a call is one ``dot`` and one ``tanh`` per layer. Read-only after
    construction: one instance serves every controller and thread of a process.
    Agrees with :class:`controllers.snac_training.CriticNet` to round-off.
    """

    def __init__(self, weights: dict[str, np.ndarray], settings: SNACSettings, metadata: dict | None = None) -> None:
        self.settings = settings
        self.qc: tuple[float, float, float, float] = settings.qc
        self.rc: tuple[float, float] = settings.rc
        self.dt: float = settings.dt_s
        self.metadata: dict = metadata or {}
        #: where the critic was read from (file, sha256s); empty for one built in memory
        self.source: dict = {}
        n_layers = len(settings.hidden_layers) + 1
        W = [np.asarray(weights[f"W{i}"], float) for i in range(n_layers)]
        b = [np.asarray(weights[f"b{i}"], float) for i in range(n_layers)]
        scale, in_scale = np.asarray(weights["scale"], float), np.asarray(weights["in_scale"], float)
        mats = []  # (n_out, n_in + 1): [W^T | b]
        for i in range(n_layers):
            if i == 0:
                Wt = np.concatenate([W[0][k].T for k in range(4)]) / in_scale[None, :]
            else:
                Wt = _block_diag([W[i][k].T for k in range(4)])
            mats.append(np.hstack([Wt, np.concatenate(b[i])[:, None]]))
        mats[-1] = mats[-1] * scale[:, None]
        self._mats = [np.ascontiguousarray(m) for m in mats]
        self._pack()
        self._mats[-1][:, -1] -= self.costate(0.0, 0.0, 0.0, 0.0)  # lambda(0) = 0 exactly
        self._pack()
        self._batch = [(np.ascontiguousarray(m[:, :-1].T), m[:, -1].copy()) for m in self._mats]

    def _pack(self) -> None:
        """The fused layers in the four subnetworks' lockstep layout of :func:`critic_kernel`: per layer,
        weights [neuron][input][subnetwork] then biases [neuron][subnetwork], one after the other in
        ``flat``; ``shapes`` holds each layer's (neurons, inputs) of one subnetwork."""
        flat, shapes = [], []
        n_in = 4
        for i, M in enumerate(self._mats):
            n_out = M.shape[0] // 4  # rows: subnetwork s, neuron n at s * n_out + n
            rows = M.reshape(4, n_out, -1)
            # the first layer's inputs are the four states, shared; later layers are block-diagonal
            W = np.stack([rows[k, :, :n_in] if i == 0 else rows[k, :, k * n_in:(k + 1) * n_in] for k in range(4)],
                         axis=-1)
            flat += [W.ravel(), rows[:, :, -1].T.ravel()]
            shapes.append((n_out, n_in))
            n_in = n_out
        self.flat = np.concatenate(flat)
        self.shapes = np.array(shapes, dtype=np.int64)
        self.n_layers = len(self._mats)

    def costate(self, x1: float, x2: float, x3: float, x4: float) -> tuple[float, float, float, float]:
        """lambda(X) for one normalised state: the fast path the closed loop calls every step."""
        return critic_kernel(self.flat, self.shapes, x1, x2, x3, x4)

    def costate_batch(self, X: np.ndarray) -> np.ndarray:
        """lambda for states ``X`` (n, 4) -> (n, 4)."""
        X = np.asarray(X, float)
        if X.ndim != 2 or X.shape[1] != 4:
            raise ValueError(f"costate_batch needs an (n, 4) array, got shape {X.shape}")
        h = X
        for Wt, b in self._batch[:-1]:
            h = np.tanh(h @ Wt + b)
        Wt, b = self._batch[-1]
        return h @ Wt + b


#: index steps as unsigned integers: numba wraps a signed index around (a negative one counts from the end)
#: at every access, an unsigned one it takes as it is, and the critic's forward pass is mostly indexing
_U0, _U1, _U2, _U3, _U4 = (np.uint64(i) for i in range(5))


@kernel
def critic_scratch(shapes):
    """The room :func:`critic_kernel` works in for a critic of layer ``shapes``: two layers of four subnetworks."""
    width = 4
    for i in range(shapes.shape[0]):
        width = max(width, shapes[i, 0])
    return 8 * width


@kernel
def critic_kernel(flat, shapes, x1, x2, x3, x4, buf=None):
    """The critic's forward pass lambda(X) (:class:`Critic`): the four subnetworks in lockstep, one
    accumulator each, in the layout of :meth:`Critic._pack`; tanh on every layer but the last. Each
    neuron sums its inputs in order, then its bias, as the fused network does (the same numbers);
    four independent sums a step instead of one long chain: 40% faster. A layer's tanh is one loop over
    its outputs, which the compiler vectorises (:func:`_tanh` calls no library function). ``buf``: room of
    :func:`critic_scratch` floats to work in (one for both calls of a SNAC-NDI step), or None: allocated here."""
    # a layer's input in one half, its output in the other: [neuron][subnetwork]
    size = critic_scratch(shapes)
    buf = np.empty(size) if buf is None else buf
    h, o = _U0, np.uint64(size // 2)
    for s in range(4):
        buf[s], buf[4 + s], buf[8 + s], buf[12 + s] = x1, x2, x3, x4
    at = _U0
    last = shapes.shape[0] - 1
    for i in range(shapes.shape[0]):
        n_out, n_in = np.uint64(shapes[i, 0]), np.uint64(shapes[i, 1])
        bias = at + n_out * n_in * _U4
        for n in range(n_out):
            a0 = a1 = a2 = a3 = 0.0
            w = at + n * n_in * _U4
            for j in range(n_in):
                q = h + _U4 * j
                a0 += flat[w] * buf[q]
                a1 += flat[w + _U1] * buf[q + _U1]
                a2 += flat[w + _U2] * buf[q + _U2]
                a3 += flat[w + _U3] * buf[q + _U3]
                w += _U4
            b = bias + _U4 * n
            p = o + _U4 * n
            buf[p], buf[p + _U1] = a0 + flat[b], a1 + flat[b + _U1]
            buf[p + _U2], buf[p + _U3] = a2 + flat[b + _U2], a3 + flat[b + _U3]
        if i < last:
            for k in range(o, o + _U4 * n_out):
                buf[k] = _tanh(buf[k])
        at = bias + _U4 * n_out
        h, o = o, h
    return buf[h], buf[h + _U1], buf[h + _U2], buf[h + _U3]


# exp(x) = 2^k exp(r), x = k ln 2 + r, |r| <= ln(2)/2, after fdlibm's e_exp.c (Sun Microsystems, 1993): ln 2 in
# two parts (k ln2_hi exact), and the Remez coefficients of its rational form exp(r) = 1 + r + r c / (2 - c),
# c = r - r^2 (P1 + r^2 (P2 + ... + r^2 P5)), within one ulp
_LN2_HI, _LN2_LO, _INV_LN2 = 6.93147180369123816490e-01, 1.90821492927058770002e-10, 1.44269504088896338700e+00
_P1, _P2, _P3 = 1.66666666666666019037e-01, -2.77777777770155933842e-03, 6.61375632143793436117e-05
_P4, _P5 = -1.65339022054652515390e-06, 4.13813679705723846039e-08
_ROUND = 6755399441055744.0  # 1.5 * 2^52: y + _ROUND rounds y to an integer, kept in the low bits of the sum
_ROUND_BITS = int(np.float64(_ROUND).view(np.int64))


@kernel
def _tanh(a: float) -> float:
    """tanh(a) as 1 - 2 / (exp(2a) + 1), exp as fdlibm takes it (above) with its one division folded into
    this one: within 4e-16 of libm's tanh (absolute, as with libm's exp in the same formula), exactly +-1
    beyond |a| = 20 and NaN for NaN. No library call, so that a loop over a layer's outputs runs four lanes
    at a time: the critic's 64 tanh a call were two thirds of its time."""
    x = 2.0 * min(max(a, -20.0), 20.0)  # no inf - inf below (NaN stays NaN)
    t = x * _INV_LN2 + _ROUND
    k = t - _ROUND  # the integer nearest x / ln 2
    r = (x - k * _LN2_HI) - k * _LN2_LO
    z = r * r
    z2 = z * z  # the polynomial in z by Estrin's scheme: a shorter chain than Horner's, the same accuracy
    c = r - z * ((_P1 + z * _P2) + z2 * ((_P3 + z * _P4) + z2 * _P5))
    # 2^k from its bits (|k| <= 58: a normal number)
    bits = np.float64(t).view(np.int64) - _ROUND_BITS
    scale = np.int64((bits + 1023) << 52).view(np.float64)
    d = 2.0 - c  # exp(2a) = scale (2 + 2r - c) / d
    th = 1.0 - 2.0 * d / (scale * (2.0 + 2.0 * r - c) + d)
    return 1.0 if a > 20.0 else (-1.0 if a < -20.0 else th)  # selects, not branches: the loop vectorises


def optimal_control(critic: Critic, model: AffineModel, x) -> tuple[float, float]:
    """Eq. 14: U = -Rc^-1 G(X)^T lambda(X), normalised (u1 elevator, u2 thrust), X = ``x``."""
    _, G = model.fg(x[0], x[1], x[2], x[3])
    return eq14(G, critic.costate(x[0], x[1], x[2], x[3]), critic.rc)


@kernel
def eq14(G, lam, rc) -> tuple[float, float]:
    """U = -Rc^-1 G^T lambda for diagonal Rc, scalars (the fast path of Eq. 14)."""
    u1 = -(G[0][0] * lam[0] + G[1][0] * lam[1] + G[2][0] * lam[2] + G[3][0] * lam[3]) / rc[0]
    u2 = -(G[0][1] * lam[0] + G[1][1] * lam[1] + G[2][1] * lam[2] + G[3][1] * lam[3]) / rc[1]
    return u1, u2


# -- the fingerprint of the equations a critic was trained on ---------------------------------

_ROOT = Path(__file__).resolve().parent.parent
#: the code that defines what a critic learns: Eqs. 6-7 (F, G and the atmosphere they use) and
#: the training equations, Eqs. 10-12, with the closed loop that applies them. (file, definitions: a
#: function, a class or Class.method; () = the whole file). Narrow on purpose: a new method beside
#: these does not make the shipped critics stale, a change of one of these does.
FINGERPRINT_SOURCES: tuple[tuple[str, tuple[str, ...]], ...] = (
    ("aircraft_models/affine.py", ("AffineModel.__init__", "AffineModel.fg", "AffineModel.xdot", "fg_terms")),
    ("aircraft_models/atmosphere.py", ()),
    ("controllers/snac_training.py", ("_fg", "step", "optimal_control", "step_jacobian_vjp", "rollout",
                                      "costate_targets")),
)


def _code_text(path: Path, names: tuple[str, ...]) -> str:
    """The code of ``names`` in ``path`` (every top-level definition if empty), without docstrings,
    comments, blank lines or indentation: a change of the code changes it, a reworded comment not.

    Plain source text, not an AST dump, so that it is the same on every Python version."""
    src = path.read_text(encoding="utf-8")
    lines = src.splitlines()
    drop: set[int] = set()  # 0-based docstring lines
    cut: dict[int, int] = {}  # comment start column per 0-based line
    for tok in tokenize.generate_tokens(io.StringIO(src).readline):
        if tok.type == tokenize.COMMENT:
            cut[tok.start[0] - 1] = tok.start[1]
    tree = ast.parse(src)
    for node in ast.walk(tree):
        if isinstance(node, (ast.Module, ast.ClassDef, ast.FunctionDef, ast.AsyncFunctionDef)):
            body = node.body
            first = body[0] if body else None
            if isinstance(first, ast.Expr) and isinstance(first.value, ast.Constant) \
                    and isinstance(first.value.value, str):
                drop.update(range(body[0].lineno - 1, body[0].end_lineno))
    if names:
        defs = (ast.FunctionDef, ast.ClassDef)
        found = {n.name: n for n in tree.body if isinstance(n, defs)}
        for cls in [n for n in tree.body if isinstance(n, ast.ClassDef)]:
            found.update({f"{cls.name}.{m.name}": m for m in cls.body if isinstance(m, defs)})
        missing = [n for n in names if n not in found]
        if missing:
            raise CriticArtifactError(f"{path}: the fingerprinted functions {missing} are gone")
        spans = [range(found[n].lineno - 1 - len(found[n].decorator_list), found[n].end_lineno) for n in names]
    else:
        spans = [range(len(lines))]
    out = []
    for span in spans:
        for i in span:
            if i in drop:
                continue
            text = lines[i][:cut[i]] if i in cut else lines[i]
            if text.strip():
                out.append(text.strip())
    return "\n".join(out)


@lru_cache(maxsize=1)
def model_fingerprint() -> str:
    """sha256 (16 hex) of the code of Eqs. 6-7, 10-12 (:data:`FINGERPRINT_SOURCES`).

    Recorded in every artifact; a critic trained on other equations is refused. Kept in the user cache by the
    files' bytes (and this module's, which reads them): parsing them is about 60 ms of each run's start."""
    from aircraft_models.cache import cached_json, files_hash

    def compute() -> str:
        h = hashlib.sha256()
        for rel, names in FINGERPRINT_SOURCES:
            h.update(rel.encode() + b"\0" + _code_text(_ROOT / rel, names).encode() + b"\0")
        return h.hexdigest()[:16]

    files = [_ROOT / rel for rel, _ in FINGERPRINT_SOURCES] + [Path(__file__)]
    with _READ_LOCK:  # lru_cache does not serialise a first call made from several threads
        return cached_json("critic-fingerprint", {"sources": files_hash(files), "python": sys.version}, compute)


# -- artifacts -----------------------------------------------------------------------------

#: metadata keys a usable artifact must have; a missing one is a refused artifact, not a skipped check
REQUIRED_KEYS = ("format_version", "key", "aircraft", "aircraft_hash", "settings", "settings_hash", "converged",
                 "weights_sha256", "weight_shapes", "trim", "normalisation", "model_fingerprint")
TRIM_KEYS = ("U_fps", "W_fps", "Q_rad_s", "theta_rad", "elevator_rad", "thrust_lbf", "altitude_ft")
#: what the six scales of ``normalisation`` are (Eqs. 3-5: x_scale then u_scale), for messages
NORMALISATION_KEYS = ("U_fps", "W_fps", "Q_rad_s", "theta_rad", "elevator_rad", "thrust_lbf")
#: a critic's metadata is a few kilobytes; a larger file is not one
MAX_METADATA_BYTES = 4 * 2**20


def _real(v: object) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)


def design_trim_metadata(aircraft: AircraftData) -> tuple[dict[str, float], list[float]]:
    """The trim and the normalisation scales a critic of ``aircraft`` is trained about, recomputed from the
    aircraft data as they are now (what :func:`controllers.snac_training.train_critic` records)."""
    from aircraft_models.trim import trim_level_flight

    cond = aircraft.design_condition
    trim = trim_level_flight(aircraft, cond.airspeed_fps, cond.altitude_ft)
    norm = Normalisation.from_data(trim, aircraft.normalisation)
    st, u = trim.state, trim.controls
    values = (st.U, st.W, st.Q, st.theta, u.elevator, u.thrust, trim.altitude_ft)
    return dict(zip(TRIM_KEYS, map(float, values))), [float(x) for x in (*norm.x_scale, *norm.u_scale)]

def cache_dir() -> Path:
    """Where newly trained critics go: ``$HARNESS_CACHE_DIR/snac`` or ``~/.cache/snac-ndi-harness/snac``."""
    return user_cache_root() / "snac"


def search_dirs() -> list[Path]:
    """The user cache first, then the artifacts shipped with the package."""
    return [cache_dir(), SHIPPED_DIR]


def artifact_key(aircraft: AircraftData, settings: SNACSettings) -> str:
    """File stem of a critic: aircraft name, data hash, settings hash and format version.

    A changed aircraft file or setting gives a new key, never a stale critic.
    """
    return f"snac-{aircraft.name}-{aircraft.content_hash()}-{settings.content_hash()}-v{FORMAT_VERSION}"


def _npz_bytes(weights: dict[str, np.ndarray]) -> bytes:
    buf = io.BytesIO()
    np.savez(buf, **{k: np.asarray(v, dtype=np.float64) for k, v in sorted(weights.items())})  # type: ignore[arg-type]
    return buf.getvalue()


def artifact_payload(weights: dict[str, np.ndarray], aircraft: AircraftData, settings: SNACSettings,
                     metadata: dict) -> tuple[bytes, str]:
    """The two files of an artifact, as (npz bytes, json text); writing them is the caller's job."""
    npz = _npz_bytes(weights)
    doc = {
        "format_version": FORMAT_VERSION,
        "key": artifact_key(aircraft, settings),
        "aircraft": aircraft.name,
        "aircraft_hash": aircraft.content_hash(),
        "settings": settings.model_dump(mode="json"),
        "settings_hash": settings.content_hash(),
        "weights_sha256": hashlib.sha256(npz).hexdigest(),
        "weight_shapes": {k: list(v.shape) for k, v in sorted(weights.items())},
        "model_fingerprint": model_fingerprint(),
        **metadata,
    }
    return npz, json.dumps(doc, indent=1, sort_keys=True, allow_nan=False) + "\n"


def read_artifact(json_path: Path, aircraft: AircraftData, settings: SNACSettings) -> Critic:
    """Load and verify one artifact; :class:`CriticArtifactError` gives the first mismatch."""
    with _READ_LOCK:
        return _read_artifact(json_path, aircraft, settings)


def _read_artifact(json_path: Path, aircraft: AircraftData, settings: SNACSettings) -> Critic:
    def refuse(why: str) -> CriticArtifactError:
        return CriticArtifactError(f"SNAC critic {json_path}: {why}; retrain with "
                                   f"`harness train --aircraft {aircraft.name} --force`")

    try:
        with open(json_path, "rb") as f:
            meta_blob = f.read(MAX_METADATA_BYTES + 1)
    except OSError as exc:
        raise refuse(f"unreadable metadata ({exc.strerror or exc})") from None
    if len(meta_blob) > MAX_METADATA_BYTES:
        raise refuse(f"metadata above {MAX_METADATA_BYTES} bytes")
    try:
        doc = json.loads(meta_blob.decode("utf-8"))
    except (UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise refuse(f"unreadable metadata ({exc})") from None
    except RecursionError:
        raise refuse("unreadable metadata (nested too deeply)") from None
    if not isinstance(doc, dict):
        raise refuse("metadata is not a JSON object")
    missing = [k for k in REQUIRED_KEYS if k not in doc]
    if missing:
        raise refuse(f"metadata lacks {', '.join(missing)}")
    if not isinstance(doc["trim"], dict) or any(k not in doc["trim"] for k in TRIM_KEYS):
        raise refuse(f"metadata trim lacks one of {', '.join(TRIM_KEYS)}")
    bad = [k for k in TRIM_KEYS if not _real(doc["trim"][k])]
    if bad:
        raise refuse(f"metadata trim.{bad[0]} is {doc['trim'][bad[0]]!r}, not a finite number")
    if not isinstance(doc["normalisation"], list) or len(doc["normalisation"]) != 6 \
            or not all(_real(x) and x > 0 for x in doc["normalisation"]):
        raise refuse("metadata normalisation is not the six scales of Eqs. 3-5")
    if type(doc.get("format_version")) is not int or doc["format_version"] != FORMAT_VERSION:  # true == 1
        raise refuse(f"format version {doc.get('format_version')!r}, this code reads {FORMAT_VERSION}")
    if doc.get("aircraft_hash") != aircraft.content_hash():
        raise refuse(f"trained for aircraft data hash {doc.get('aircraft_hash')!r}, but {aircraft.name}'s data "
                     f"hash is {aircraft.content_hash()!r} (the aircraft file changed)")
    if doc.get("settings") != settings.model_dump(mode="json") or doc.get("settings_hash") != settings.content_hash():
        raise refuse("trained with different settings")
    if doc.get("converged") is not True:
        raise refuse("training did not converge")
    if doc["model_fingerprint"] != model_fingerprint():
        raise refuse(f"trained on model equations with fingerprint {doc['model_fingerprint']!r}, but the code of "
                     f"Eqs. 6-7, 10-12 now has {model_fingerprint()!r} (the model code changed)")
    # The metadata is not covered by a checksum (the weights are): what it claims about the design point is
    # recomputed from the aircraft as it is now, so an edited or foreign critic cannot fly about another trim.
    try:
        trim_now, scales_now = design_trim_metadata(aircraft)
    except (ValueError, ArithmeticError) as exc:  # TrimError: the aircraft has no design trim now
        raise refuse(f"its aircraft {aircraft.name} no longer trims at its design condition ({exc})") from None
    for k in TRIM_KEYS:
        if not math.isclose(doc["trim"][k], trim_now[k], rel_tol=TRIM_MATCH_RTOL, abs_tol=1e-9):
            raise refuse(f"metadata trim.{k} is {doc['trim'][k]!r}, but {aircraft.name} trims at {trim_now[k]!r} "
                         "at its design condition now")
    for k, theirs, mine in zip(NORMALISATION_KEYS, doc["normalisation"], scales_now):
        if not math.isclose(theirs, mine, rel_tol=TRIM_MATCH_RTOL):
            raise refuse(f"metadata normalisation {k} is {theirs!r}, but {aircraft.name}'s data give {mine!r} now")
    npz_path = json_path.with_suffix(".npz")
    try:
        blob = npz_path.read_bytes()
    except OSError as exc:
        raise refuse(f"weights file missing or unreadable ({exc.strerror or exc})") from None
    if hashlib.sha256(blob).hexdigest() != doc.get("weights_sha256"):
        raise refuse(f"checksum of {npz_path.name} does not match its metadata (corrupt or edited)")
    try:
        with np.load(io.BytesIO(blob), allow_pickle=False) as z:
            weights = {k: z[k] for k in z.files}
    except (ValueError, OSError, EOFError, KeyError, zipfile.BadZipFile) as exc:
        raise refuse(f"weights unreadable ({exc})") from None
    expected = _weight_shapes(settings.hidden_layers)
    if set(weights) != set(expected):
        raise refuse(f"weights {sorted(weights)} do not match the architecture {sorted(expected)}")
    for k, shape in expected.items():
        if weights[k].shape != shape:
            raise refuse(f"weight {k} has shape {weights[k].shape}, the architecture needs {shape}")
        if not np.all(np.isfinite(weights[k])):
            raise refuse(f"weight {k} is not finite")
    critic = Critic(weights, settings, doc)
    critic.source = {"file": str(json_path), "json_sha256": hashlib.sha256(meta_blob).hexdigest(),
                     "weights_file": str(npz_path), "weights_sha256": doc["weights_sha256"],
                     "model_fingerprint": doc["model_fingerprint"]}
    return critic


def load_critic(aircraft: AircraftData, model: AffineModel | None = None,
                settings: SNACSettings | None = None) -> Critic:
    """The trained critic for ``aircraft`` (its data hash) and ``settings`` (default: :func:`critic_settings`).

    Searches :func:`search_dirs`. With ``model``, also checks that the model's
    trim and normalisation are the ones the critic was trained about. Raises
    :class:`CriticNotFoundError` (run ``harness train``) or :class:`CriticArtifactError`.
    """
    settings = settings or critic_settings(aircraft)
    key = artifact_key(aircraft, settings)
    for d in search_dirs():
        path = d / f"{key}.json"
        if path.exists():
            critic = read_artifact(path, aircraft, settings)
            if model is not None:
                _check_trim(critic, model, path)
            return critic
    others = sorted({p.name for d in search_dirs() if d.is_dir() for p in d.glob(f"snac-{aircraft.name}-*.json")})
    hint = f" (found only critics for other data or settings: {', '.join(others)})" if others else ""
    raise CriticNotFoundError(
        f"no trained SNAC critic for aircraft {aircraft.name!r} (data hash {aircraft.content_hash()}, settings "
        f"hash {settings.content_hash()}) in {', '.join(str(d) for d in search_dirs())}{hint}; run "
        f"`harness train --aircraft {aircraft.name}`")


def _check_trim(critic: Critic, model: AffineModel, where) -> None:
    """Refuse a model about another trim or normalisation than the critic's training."""
    t = critic.metadata.get("trim", {})
    tr = model.norm.trim
    mine = (tr.state.U, tr.state.W, tr.state.Q, tr.state.theta, tr.controls.elevator, tr.controls.thrust,
            tr.altitude_ft)
    theirs = tuple(t.get(k, math.nan) for k in TRIM_KEYS)
    if not all(math.isclose(a, b, rel_tol=TRIM_MATCH_RTOL, abs_tol=1e-9) for a, b in zip(mine, theirs)):
        raise CriticArtifactError(f"SNAC critic {where}: trained about the trim {theirs}, but the controller's "
                                  f"model is about {mine}; SNAC regulates about its design trim only")
    scales = tuple(critic.metadata.get("normalisation", ()))
    if len(scales) != 6 or not np.allclose(scales, (*model.norm.x_scale, *model.norm.u_scale), rtol=TRIM_MATCH_RTOL):
        raise CriticArtifactError(f"SNAC critic {where}: trained with normalisation {scales}, the model's is "
                                  f"{(*model.norm.x_scale, *model.norm.u_scale)}")


# -- controllers ------------------------------------------------------------------------------

class SNACController:
    """The SNAC regulator (Fig. 2): lambda = critic(X), U by Eq. 14, denormalised by Eq. 9.

    A regulator about the critic's design trim: the reference is ignored (SNAC
    has no command input; command following is SNAC-NDI's job). The model is
    the controller's belief; a Cm_alpha estimate failure replaces it (and with it
    G(X) in Eq. 14), the critic stays as trained.
    """

    def __init__(self, critic: Critic, name: str = "snac") -> None:
        self.name = name
        self.critic = critic
        self.telemetry_names = ("lambda1", "lambda2", "lambda3", "lambda4")
        self._model: AffineModel | None = None
        self._lam = (0.0, 0.0, 0.0, 0.0)

    def reset(self, model: AffineModel, observation: Observation) -> None:
        """Start a run with ``model`` (:meth:`Controller.reset`). Refuses a critic trained about another trim."""
        _check_trim(self.critic, model, self.critic.metadata.get("key", "(in memory)"))
        self._model = model
        self._lam = (0.0, 0.0, 0.0, 0.0)

    @property
    def model(self) -> AffineModel:
        """The controllers' model of Eq. 14's G (the one reset with, or a model-error failure's)."""
        assert self._model is not None, "reset first"
        return self._model

    def set_model(self, model: AffineModel) -> None:
        """Use ``model`` from now on (a model-error failure)."""
        self._model = model

    def update(self, t: float, obs: Observation, ref: Reference, dt: float) -> Controls:
        """Eq. 14: the optimal control of the critic's costate at the normalised state (the reference is not used)."""
        model = self._model
        x = model.norm.normalised_state(obs.state)  # about the trim; the reference is not used
        _, G = model.fg(*x)
        self._lam = self.critic.costate(*x)  # kept for telemetry
        return model.norm.physical_controls(*eq14(G, self._lam, self.critic.rc))

    def telemetry(self) -> tuple[float, ...]:
        """The critic's costate lambda (4 values) of the last step."""
        return self._lam


class LQRController:
    """The linear baseline SNAC is judged against: U = -K X, K = Rc^-1 B^T P (continuous ARE of
    the linearised Eq. 7 about trim, the cost of Eq. 13). A regulator; the reference is ignored."""

    def __init__(self, qc: tuple[float, ...] = QC_PAPER, rc: tuple[float, ...] = RC_PAPER,
                 name: str = "lqr") -> None:
        self.name = name
        self.qc, self.rc = tuple(qc), tuple(rc)
        self.telemetry_names = ()
        self._norm: Normalisation | None = None
        self.K: np.ndarray | None = None

    def reset(self, model: AffineModel, observation: Observation) -> None:
        """Start a run with ``model`` (:meth:`Controller.reset`). K is designed here, about its trim."""
        self._norm = model.norm
        A, B = linearise(model)
        self.K = B.T @ lqr_costate_matrix(A, B, self.qc, self.rc) / np.array(self.rc)[:, None]
        self._k = self.K.tolist()

    @property
    def norm(self) -> Normalisation:
        """The normalisation X and U are taken in (the model's it was reset with, or set)."""
        assert self._norm is not None, "reset first"
        return self._norm

    def set_model(self, model: AffineModel) -> None:
        """Use ``model``'s normalisation from now on; the gain stays as designed."""
        self._norm = model.norm  # the gain stays as designed

    def update(self, t: float, obs: Observation, ref: Reference, dt: float) -> Controls:
        """U = -K X, X the normalised deviation from trim (the reference is not used)."""
        x = self._norm.normalised_state(obs.state)
        k1, k2 = self._k
        u1 = -(k1[0] * x[0] + k1[1] * x[1] + k1[2] * x[2] + k1[3] * x[3])
        u2 = -(k2[0] * x[0] + k2[1] * x[1] + k2[2] * x[2] + k2[3] * x[3])
        return self._norm.physical_controls(u1, u2)

    def telemetry(self) -> tuple[float, ...]:
        """Nothing: the LQR logs no telemetry."""
        return ()


_CRITICS: dict[tuple[str, str], Critic] = {}


def cached_critic(aircraft: AircraftData, settings: SNACSettings | None = None) -> Critic:
    """:func:`load_critic`, read once per process for each (aircraft data, settings)."""
    settings = settings or critic_settings(aircraft)
    key = (aircraft.content_hash(), settings.content_hash())
    critic = _CRITICS.get(key)
    if critic is None:
        with _READ_LOCK:  # the other threads wait for the one reading it, then share its critic
            critic = _CRITICS.get(key)
            if critic is None:
                critic = _CRITICS[key] = load_critic(aircraft, settings=settings)
    return critic


def critic_provenance(aircraft: AircraftData, settings: SNACSettings | None = None) -> dict:
    """File, sha256 and equation fingerprint of the critic :func:`load_critic` gives ``aircraft``
    (what a result records), or the reason there is none."""
    try:
        return dict(cached_critic(aircraft, settings).source)
    except (CriticArtifactError, CriticNotFoundError) as exc:
        return {"file": None, "error": str(exc)}


def snac_from_settings(settings: ControllerSettings, adaptation, label: str) -> SNACController:
    """The registry's factory for ``snac`` (a regulator: the registry gives it no corrector)."""
    return SNACController(cached_critic(settings.aircraft), name=label)


def lqr_from_settings(settings: ControllerSettings, adaptation, label: str) -> LQRController:
    """The registry's factory for ``lqr``: the weights SNAC's critic of the same aircraft is trained with."""
    st = critic_settings(settings.aircraft)
    return LQRController(st.qc, st.rc, name=label)
