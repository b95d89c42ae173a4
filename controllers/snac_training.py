"""Offline SNAC critic training in torch: Sec. III.A, Eqs. 8-12.

Discrete-time problem (normalised variables of Eq. 8, sampling period dt):

.. math::

    X_{k+1} = X_k + \\Delta t\\,(F(X_k) + G(X_k) U_k)                          \\quad (10)

    J_d = \\tfrac12 \\sum_k (X_k^T Q_c X_k + U_k^T R_c U_k)\\,\\Delta t

    U_k = -R_c^{-1} G(X_k)^T \\lambda_{k+1}                                    \\quad (11)

    \\lambda_k = Q_c X_k \\Delta t + (\\partial X_{k+1}/\\partial X_k)^T \\lambda_{k+1}  \\quad (12)

The critic maps X_k to lambda_{k+1}. Its targets come from Eqs. 10-12
with the critic itself supplying lambda at the next state (Fig. 1). One
application of Eq. 12 advances the fixed-point iteration by one sampling
period, so the slowest closed-loop mode (about 0.15 /s here) would need
thousands of cycles; ``target_steps`` = n applies Eq. 12 n times backwards
along the critic's own closed-loop trajectory from X_k (n = 1 is the paper's
Fig. 1). T^n has the same fixed point as T; it only converges in fewer cycles.

F and G come from :meth:`aircraft_models.affine.AffineModel.fg` with torch's
namespace: there is one implementation of Eq. 6. The Jacobian of Eq. 12 is
by autograd with U_k held (Eq. 12 is the partial derivative; the stationarity
condition Eq. 11 removes the dU/dX term).

Procedure: pre-train on the LQR costate of the linearised discrete problem,
then telescopic training on S_i = {|X|_inf <= C_i}, C_i = 0.05 i up to 1.
Each stage repeats (targets, L-BFGS fit) until the convergence test of
:func:`_train_stage` passes on a held-out set, else it raises
:class:`TrainingError`. Everything runs in float64 on one CPU thread with
fixed seeds, deterministic algorithms: bit-identical when rerun on one machine; across machines
(CPU vector kernels, BLAS) the weights differ and docs/snac.md gives the measured spread of what
the critic computes, which is what tests/test_snac.py promises.
"""
from __future__ import annotations

import math
import platform
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from types import SimpleNamespace

import numpy as np
from scipy.linalg import solve_discrete_are

try:
    import torch
except ModuleNotFoundError as exc:  # the default install leaves torch out: only training needs it
    raise ModuleNotFoundError(f"controllers.snac_training trains with torch, which is not installed ({exc}): "
                              "pip install 'snac-ndi-harness[train]'", name=exc.name) from exc

from aircraft_models.affine import AffineModel, about_trim, linearise
from aircraft_models.aircraft import AircraftData
from aircraft_models.normalisation import Normalisation
from aircraft_models.trim import TrimError, trim_level_flight

from .snac import FORMAT_VERSION, SNACSettings, critic_settings, lqr_costate_matrix

__all__ = ["CriticNet", "DTYPE", "LinearDesign", "StageRecord", "TORCH", "TrainedCritic", "TrainingError",
           "costate_targets", "linear_design", "optimal_control", "rollout", "sample_set", "step", "step_jacobian",
           "step_jacobian_vjp", "train_critic", "trajectory_states"]

TORCH = SimpleNamespace(sin=torch.sin, cos=torch.cos, atan2=torch.atan2, sqrt=torch.sqrt)
DTYPE = torch.float64


class TrainingError(ValueError):
    """Training did not converge, or the aircraft data give no usable problem; nothing is written."""


# -- Eqs. 10-12 ----------------------------------------------------------------------

def _fg(model: AffineModel, X: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """F (n, 4) and G (n, 4, 2) of Eq. 7 for a batch, from the single Eq. 6 implementation."""
    F, G = model.fg(X[:, 0], X[:, 1], X[:, 2], X[:, 3], TORCH)
    return torch.stack(F, dim=1), torch.stack([torch.stack(row, dim=1) for row in G], dim=1)


def step(model: AffineModel, X: torch.Tensor, U: torch.Tensor, dt: float) -> torch.Tensor:
    """Eq. 10: X_{k+1} = X_k + dt (F(X_k) + G(X_k) U_k), batched (n, 4), (n, 2)."""
    F, G = _fg(model, X)
    return X + dt * (F + torch.einsum("nij,nj->ni", G, U))


def optimal_control(model: AffineModel, X: torch.Tensor, lam_next: torch.Tensor,
                    rc: torch.Tensor) -> torch.Tensor:
    """Eq. 11: U_k = -Rc^-1 G(X_k)^T lambda_{k+1}, with ``rc`` the diagonal of Rc."""
    _, G = _fg(model, X)
    return -torch.einsum("nij,ni->nj", G, lam_next) / rc


def step_jacobian_vjp(model: AffineModel, X: torch.Tensor, U: torch.Tensor, lam: torch.Tensor,
                      dt: float) -> torch.Tensor:
    """(dX_{k+1}/dX_k)^T lambda of Eq. 12, U_k held, one backward pass for the batch.

    Each sample's X_{k+1} depends only on its own X_k, so the vector-Jacobian
    product of the batch is the per-sample product.
    """
    with torch.enable_grad():
        Xg = X.detach().requires_grad_(True)
        Xn = step(model, Xg, U.detach(), dt)
        (g,) = torch.autograd.grad(Xn, Xg, grad_outputs=lam.detach())
    return g


def step_jacobian(model: AffineModel, X: torch.Tensor, U: torch.Tensor, dt: float) -> torch.Tensor:
    """The full dX_{k+1}/dX_k (n, 4, 4), U held: four vector-Jacobian products (for tests)."""
    rows = [step_jacobian_vjp(model, X, U, torch.eye(4, dtype=X.dtype)[i].expand_as(X), dt) for i in range(4)]
    return torch.stack(rows, dim=1)


# -- the critic: four subnetworks -----------------------------------------------------

class CriticNet(torch.nn.Module):
    """Four independent subnetworks 4 -> hidden... -> 1, one per costate (Sec. III.A).

    tanh on every hidden layer (the first is the paper's four-neuron tanh
    "input layer"), linear output. The four are evaluated as one batched matmul
    per layer. The output is scaled by ``scale`` (the LQR costate's range, so
    that each subnetwork fits an O(1) signal) and shifted so that the costate is
    exactly zero at trim: lambda(X) = scale * (N(X) - N(0)). The shift keeps the
    trim an equilibrium of the closed loop (U = 0 at X = 0).
    """

    scale: torch.Tensor  # buffers (register_buffer), declared for the type checker
    in_scale: torch.Tensor

    def __init__(self, hidden: tuple[int, ...], scale: np.ndarray, in_scale: np.ndarray,
                 generator: torch.Generator) -> None:
        super().__init__()
        sizes = (4, *hidden, 1)
        self.weights = torch.nn.ParameterList()
        self.biases = torch.nn.ParameterList()
        for n_in, n_out in zip(sizes[:-1], sizes[1:]):
            bound = math.sqrt(6.0 / (n_in + n_out))  # Glorot-uniform, good for tanh
            w = (torch.rand(4, n_in, n_out, generator=generator, dtype=DTYPE) * 2 - 1) * bound
            self.weights.append(torch.nn.Parameter(w))
            self.biases.append(torch.nn.Parameter(torch.zeros(4, 1, n_out, dtype=DTYPE)))
        self.register_buffer("scale", torch.as_tensor(scale, dtype=DTYPE))
        self.register_buffer("in_scale", torch.as_tensor(in_scale, dtype=DTYPE))

    def raw(self, X: torch.Tensor) -> torch.Tensor:
        """N(X): (n, 4) -> (n, 4), unscaled, unshifted."""
        h = (X / self.in_scale).unsqueeze(0).expand(4, -1, -1)
        last = len(self.weights) - 1
        for i, (w, b) in enumerate(zip(self.weights, self.biases)):
            h = torch.baddbmm(b, h, w)
            if i < last:
                h = torch.tanh(h)
        return h.squeeze(-1).T

    def normalised(self, X: torch.Tensor) -> torch.Tensor:
        """lambda / scale = N(X) - N(0)."""
        return self.raw(X) - self.raw(torch.zeros(1, 4, dtype=X.dtype))

    def forward(self, X: torch.Tensor) -> torch.Tensor:
        """The costate lambda_{k+1} for the state X_k."""
        return self.normalised(X) * self.scale

    @classmethod
    def from_weights(cls, weights: dict[str, np.ndarray], hidden: tuple[int, ...]) -> "CriticNet":
        """The network of an :meth:`export` (e.g. a loaded artifact)."""
        net = cls(hidden, weights["scale"], weights["in_scale"], torch.Generator().manual_seed(0))
        with torch.no_grad():
            for i, (w, b) in enumerate(zip(net.weights, net.biases)):
                w.copy_(torch.as_tensor(weights[f"W{i}"]))
                b.copy_(torch.as_tensor(weights[f"b{i}"]).unsqueeze(1))
        return net

    def export(self) -> dict[str, np.ndarray]:
        """Weights as numpy arrays: ``W0..`` (4, n_in, n_out), ``b0..`` (4, n_out), ``scale``, ``in_scale`` (4,)."""
        out = {"scale": self.scale.detach().numpy().copy(), "in_scale": self.in_scale.detach().numpy().copy()}
        for i, (w, b) in enumerate(zip(self.weights, self.biases)):
            out[f"W{i}"] = w.detach().numpy().copy()
            out[f"b{i}"] = b.detach().squeeze(1).numpy().copy()
        return out


# -- data -------------------------------------------------------------------------------

def sample_set(rng: np.random.Generator, n: int, c: float) -> torch.Tensor:
    """n states of S = {|X|_inf <= c}, uniform in the inf-norm radius (then uniform on the box
    of that radius), so that points near the origin are as dense as the rim (Sec. III.A)."""
    r = c * rng.random(n)
    X = rng.uniform(-1.0, 1.0, (n, 4)) * r[:, None]
    return torch.as_tensor(X, dtype=DTYPE)


@dataclass(frozen=True)
class LinearDesign:
    """The linearised problem about trim: continuous and discrete LQR, output scaling."""

    A: np.ndarray
    B: np.ndarray
    P: np.ndarray  # continuous ARE: lambda = P X (Eq. 14's costate, linear)
    target_gain: np.ndarray  # lambda_{k+1} = target_gain X_k of the discrete problem (Eqs. 10-12)
    closed_loop: np.ndarray  # X_{k+1} = closed_loop X_k under discrete LQR
    scale: np.ndarray  # range of each LQR costate on the unit box: the subnetworks' output scale
    in_scale: np.ndarray  # reach of each state on LQR trajectories from the unit box: the input scale


def linear_design(model: AffineModel, settings: SNACSettings) -> LinearDesign:
    """LQR of the linearised Eq. 10 with the cost of Eq. 10's sum (Qc dt, Rc dt).

    Eq. 11 with lambda_{k+1} = Pd X_{k+1} is the discrete LQR law, so the
    critic's linear fixed point is lambda_{k+1} = Pd (Ad - Bd Kd) X_k.
    """
    A, B = linearise(model)
    dt = settings.dt_s
    Qc, Rc = np.diag(settings.qc), np.diag(settings.rc)
    if not (np.all(np.isfinite(A)) and np.all(np.isfinite(B))):
        raise TrainingError("the linearised model is not finite: check the aircraft data and trim")
    try:
        P = lqr_costate_matrix(A, B, settings.qc, settings.rc)
        Ad, Bd = np.eye(4) + dt * A, dt * B
        Pd = solve_discrete_are(Ad, Bd, Qc * dt, Rc * dt)
    except (np.linalg.LinAlgError, ValueError) as exc:
        raise TrainingError(f"no LQR solution about trim (is the model stabilisable?): {exc}") from None
    Kd = np.linalg.solve(Rc * dt + Bd.T @ Pd @ Bd, Bd.T @ Pd @ Ad)
    M = Ad - Bd @ Kd
    if np.max(np.abs(np.linalg.eigvals(M))) >= 1.0:
        raise TrainingError("the discrete LQR closed loop is not stable; reduce dt_s")
    target = Pd @ M
    return LinearDesign(A, B, P, target, M, np.abs(target).sum(axis=1), _reach(M, settings.domain))


def _reach(M: np.ndarray, c: float, steps: int = 20000) -> np.ndarray:
    """max |x_i| / c over the linear closed loop X_{k+1} = M X_k from the 16 corners of the box
    |X|_inf <= c, floored at 1: with Table 2's Q_max, x3 reaches about 17 c."""
    X = c * np.array(np.meshgrid(*[[-1.0, 1.0]] * 4)).reshape(4, -1)
    reach = np.abs(X).max(axis=1)
    for _ in range(steps):
        X = M @ X
        reach = np.maximum(reach, np.abs(X).max(axis=1))
        if np.abs(X).max() < 1e-3 * c:
            break
    return np.maximum(reach / c, 1.0)


# -- fitting ------------------------------------------------------------------------------

def _weights(X: torch.Tensor, c_min: float) -> torch.Tensor:
    """Relative weighting: a sample's squared error divided by its radius squared (floored at
    ``c_min``), so the critic is as accurate near trim, relative to the costate, as at the rim."""
    r = X.abs().amax(dim=1).clamp_min(c_min)
    w = 1.0 / (r * r)
    return (w / w.mean()).unsqueeze(1)


def _fit(net: CriticNet, X: torch.Tensor, target_n: torch.Tensor, w: torch.Tensor, iterations: int) -> float:
    """Weighted least squares of N(X) - N(0) on ``target_n`` (= lambda / scale), by L-BFGS."""
    opt = torch.optim.LBFGS(net.parameters(), lr=1.0, max_iter=iterations, history_size=20,
                            tolerance_grad=1e-12, tolerance_change=1e-14, line_search_fn="strong_wolfe")

    def closure():
        opt.zero_grad()
        loss = (w * (net.normalised(X) - target_n) ** 2).mean()
        loss.backward()
        return loss

    opt.step(closure)
    with torch.no_grad():
        loss = float((w * (net.normalised(X) - target_n) ** 2).mean())
    if not math.isfinite(loss):
        raise TrainingError("the critic fit diverged (non-finite loss)")
    return loss


@torch.no_grad()
def rollout(net: CriticNet, model: AffineModel, X: torch.Tensor, settings: SNACSettings
            ) -> tuple[list[torch.Tensor], list[torch.Tensor]]:
    """The critic's closed loop from X_k: U_j by Eq. 11, X_{j+1} by Eq. 10, n steps.

    Returns the states X_k ... X_{k+n} and the controls U_k ... U_{k+n}.
    """
    dt, n = settings.dt_s, settings.target_steps
    rc = torch.as_tensor(settings.rc, dtype=DTYPE)
    traj, controls = [X], []
    for _ in range(n):
        x = traj[-1]
        controls.append(optimal_control(model, x, net(x), rc))
        traj.append(step(model, x, controls[-1], dt))
    controls.append(optimal_control(model, traj[n], net(traj[n]), rc))
    return traj, controls


@torch.no_grad()
def costate_targets(net: CriticNet, model: AffineModel, X: torch.Tensor, settings: SNACSettings,
                    ) -> tuple[torch.Tensor, list[torch.Tensor]]:
    """Targets lambda^t_{k+1} for inputs X_k (Fig. 1), and the trajectory they came from.

    Along the critic's closed loop from X_k (:func:`rollout`), start from the
    critic's lambda_{k+n+1} = N(X_{k+n}) and apply Eq. 12 backwards down to
    lambda_{k+1}. With n = ``target_steps`` = 1 this is the paper's target
    lambda_{k+1} = Qc X_{k+1} dt + (dX_{k+2}/dX_{k+1})^T N(X_{k+1}).
    """
    dt, n = settings.dt_s, settings.target_steps
    qc = torch.as_tensor(settings.qc, dtype=DTYPE)
    traj, controls = rollout(net, model, X, settings)
    lam = net(traj[n])  # lambda_{k+n+1}
    for j in range(n, 0, -1):  # lambda_{k+j} from lambda_{k+j+1}
        lam = qc * traj[j] * dt + step_jacobian_vjp(model, traj[j], controls[j], lam, dt)
    if not torch.isfinite(lam).all():
        raise TrainingError("costate targets are not finite: the closed loop left the model's domain")
    return lam, traj


def trajectory_states(traj: list[torch.Tensor], steps: torch.Tensor) -> torch.Tensor:
    """State ``steps[i]`` (1...n) of trajectory i of a :func:`rollout`.

    Sec. III.A asks the training set to cover where trajectories from the domain
    lie. Here they leave the box |X|_inf <= C: the paper's Q_max = 0.154 deg/s
    makes x3 reach about 12 C, and a critic fitted on the box alone extrapolates
    there and spoils its own targets.
    """
    return torch.stack(traj, dim=0)[steps, torch.arange(len(steps))]


# -- the procedure ------------------------------------------------------------------------

def _relative_rms(err: torch.Tensor, ref: torch.Tensor, w: torch.Tensor) -> float:
    """sqrt(sum w err^2 / sum w ref^2): the relative, radius-weighted size of ``err``."""
    return float(((w * err * err).sum() / (w * ref * ref).sum()).sqrt())


@dataclass
class StageRecord:
    """One telescopic stage: S_i = {|X|_inf <= c}."""

    c: float
    iterations: int
    fit_loss: float  # weighted MSE on the training set, normalised costates
    bellman_residual: float  # relative RMS of N - T^n N on the held-out set
    target_change: float  # relative RMS change of the held-out targets over the last cycle
    estimated_error: float  # a-posteriori estimate of the distance to the fixed point
    converged: bool
    seconds: float


@dataclass
class TrainedCritic:
    """What training returns: the critic's weights (numpy) and the metadata an artifact records."""

    weights: dict[str, np.ndarray]
    settings: SNACSettings
    aircraft_hash: str
    metadata: dict = field(default_factory=dict)


def train_critic(aircraft: AircraftData, settings: SNACSettings | None = None,
                 progress: Callable[[str, float, int, bool], None] | None = None, threads: int = 1) -> TrainedCritic:
    """Pre-train on LQR, then telescopic training on S_1 ... S_I (Sec. III.A).

    ``progress(stage_label, c, cycle, done)`` is called after the pre-training (cycle 1, done) and after every
    target/fit cycle of a stage, ``done`` once the stage has passed its convergence test: 1 + len(stages)
    calls have ``done`` true when training succeeds, which is what a bar with a time-left estimate counts.
    Raises :class:`TrainingError` if the aircraft gives no usable problem or a
    stage does not pass the convergence test within ``max_iterations`` cycles.
    """
    settings = settings or critic_settings(aircraft)
    t_start = time.perf_counter()
    threads_before, deterministic_before = torch.get_num_threads(), torch.are_deterministic_algorithms_enabled()
    torch.set_num_threads(threads)  # one thread is fastest for these small batches, and reproducible
    torch.use_deterministic_algorithms(True)
    try:
        return _train(aircraft, settings, progress, threads, t_start)
    finally:
        torch.set_num_threads(threads_before)
        torch.use_deterministic_algorithms(deterministic_before)


def _train(aircraft: AircraftData, settings: SNACSettings, progress, threads: int, t_start: float) -> TrainedCritic:
    model = _design_model(aircraft)
    lin = linear_design(model, settings)
    gen = torch.Generator().manual_seed(settings.seed)
    rng = np.random.default_rng(settings.seed)
    net = CriticNet(settings.hidden_layers, lin.scale, lin.in_scale, gen)
    floor = settings.weight_floor

    # pre-training: the discrete LQR costate lambda_{k+1} = Pd M X_k on the whole domain
    gain = torch.as_tensor(lin.target_gain / lin.scale[:, None], dtype=DTYPE)
    X = _with_linear_trajectories(sample_set(rng, settings.samples_per_stage, settings.domain), lin, rng,
                                  settings.target_steps)
    Xh = _with_linear_trajectories(sample_set(rng, settings.holdout_samples, settings.domain), lin, rng,
                                   settings.target_steps)
    fit_loss = _fit(net, X, X @ gain.T, _weights(X, floor), settings.pretrain_iterations)
    with torch.no_grad():
        pre_err = _relative_rms(net.normalised(Xh) - Xh @ gain.T, Xh @ gain.T, _weights(Xh, floor))
    if progress:
        progress("pre-training", settings.domain, 1, True)
    if pre_err > settings.pretrain_tolerance:
        raise TrainingError(f"pre-training did not fit the LQR costate: relative error {pre_err:.2e} > "
                            f"{settings.pretrain_tolerance:.1e}")
    pretrain = {"fit_loss": fit_loss, "holdout_relative_error": pre_err}

    # contraction of T^n on the slowest mode of the linear closed loop (the convergence test's gamma)
    gamma = float(np.max(np.abs(np.linalg.eigvals(lin.closed_loop)))) ** settings.target_steps
    stages = []
    for c in settings.stages:
        stages.append(_train_stage(net, model, settings, rng, c, floor, gamma, progress))
        if not stages[-1].converged:
            s = stages[-1]
            raise TrainingError(
                f"stage |X|_inf <= {c:g} did not converge in {s.iterations} cycles: estimated error "
                f"{s.estimated_error:.2e} > tolerance {settings.tolerance:.1e} (Bellman residual "
                f"{s.bellman_residual:.2e}); raise max_iterations or target_steps")
    weights = net.export()
    metadata = {
        "format_version": FORMAT_VERSION,
        "trim": {"U_fps": model.norm.trim.state.U, "W_fps": model.norm.trim.state.W,
                 "Q_rad_s": model.norm.trim.state.Q, "theta_rad": model.norm.trim.state.theta,
                 "elevator_rad": model.norm.trim.controls.elevator, "thrust_lbf": model.norm.trim.controls.thrust,
                 "altitude_ft": model.norm.trim.altitude_ft},
        "normalisation": [*model.norm.x_scale, *model.norm.u_scale],
        "lqr_P": lin.P.tolist(),
        "contraction_per_cycle": gamma,
        "pretraining": pretrain,
        "stages": [s.__dict__ for s in stages],
        "converged": True,
        "wall_time_s": time.perf_counter() - t_start,
        "seed": settings.seed,
        "threads": threads,
        "machine": platform.machine(),
        # the vector kernels ATen dispatched to (avx512, avx2, default) and MKL: across machines these
        # change the rounding of tanh and of matrix products, which training amplifies (docs/snac.md)
        "cpu_capability": torch.backends.cpu.get_cpu_capability(),
        "mkl": torch.backends.mkl.is_available(),
        "torch": torch.__version__,
        "numpy": np.__version__,
    }
    return TrainedCritic(weights, settings, aircraft.content_hash(), metadata)


def _with_linear_trajectories(X: torch.Tensor, lin: LinearDesign, rng: np.random.Generator,
                              n: int) -> torch.Tensor:
    """X and, for each sample, a state 1...n steps along the discrete LQR closed loop from it
    (the pre-training counterpart of :func:`trajectory_states`)."""
    M = torch.as_tensor(lin.closed_loop, dtype=DTYPE)
    steps = rng.integers(1, n + 1, len(X))
    Y = X.clone()
    out = torch.empty_like(X)
    for k in range(1, n + 1):
        Y = Y @ M.T
        hit = torch.as_tensor(steps == k)
        out[hit] = Y[hit]
    return torch.cat([X, out])


def _design_model(aircraft: AircraftData) -> AffineModel:
    """Eq. 7 about the aircraft's design trim; bad data end here with a TrainingError."""
    cond = aircraft.design_condition
    try:
        trim = trim_level_flight(aircraft, cond.airspeed_fps, cond.altitude_ft)
    except TrimError as exc:
        raise TrainingError(f"cannot train a critic for {aircraft.name}: {exc}") from None
    model = AffineModel(about_trim(aircraft, trim), Normalisation.from_data(trim, aircraft.normalisation))
    F, _ = model.fg(0.0, 0.0, 0.0, 0.0)
    if not all(math.isfinite(f) and abs(f) < 1e-6 for f in F):
        raise TrainingError(f"the model of {aircraft.name} is not at equilibrium at trim: F(0) = {F}")
    return model


def _train_stage(net: CriticNet, model: AffineModel, settings: SNACSettings, rng: np.random.Generator,
                 c: float, floor: float, gamma: float, progress) -> StageRecord:
    """Target/fit cycles on S = {|X|_inf <= c} until the held-out targets stop changing.

    Convergence test, on a held-out set drawn like the training set: delta, the
    radius-weighted relative RMS change of the held-out targets over one cycle.
    A cycle contracts errors by at most gamma = rho(M)^n (the slowest mode of the
    linear closed loop over n steps), so the distance to the fixed point of the
    fitted iteration is at most delta gamma / (1 - gamma); the stage has
    converged when that estimate is below ``tolerance``. The Bellman residual
    |N - T^n N| (what the network cannot represent) is recorded beside it.
    """
    t0 = time.perf_counter()
    X, Xh = sample_set(rng, settings.samples_per_stage, c), sample_set(rng, settings.holdout_samples, c)
    n_x, n_h = len(X), len(Xh)
    wh = _weights(Xh, floor)
    steps = torch.as_tensor(rng.integers(1, settings.target_steps + 1, n_x))
    scale = net.scale
    traj, _ = rollout(net, model, X, settings)
    prev = None
    record = None
    for cycle in range(1, settings.max_iterations + 1):
        # one batch: the box, states along the critic's last trajectories from it, the held-out set
        Xc = torch.cat([X, trajectory_states(traj, steps), Xh])
        target, traj_c = costate_targets(net, model, Xc, settings)
        target = target / scale
        traj = [t[:n_x] for t in traj_c]
        th = target[-n_h:]
        with torch.no_grad():
            residual = _relative_rms(net.normalised(Xh) - th, th, wh)
        change = math.inf if prev is None else _relative_rms(th - prev, th, wh)
        prev = th
        loss = _fit(net, Xc[:-n_h], target[:-n_h], _weights(Xc[:-n_h], floor), settings.fit_iterations)
        est = change * gamma / (1.0 - gamma)
        record = StageRecord(c, cycle, loss, residual, change, est, est <= settings.tolerance,
                             time.perf_counter() - t0)
        if progress:
            progress(f"|X|<={c:.2f}", c, cycle, record.converged)
        if record.converged:
            break
    return record
