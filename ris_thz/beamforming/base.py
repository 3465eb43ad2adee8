"""Common interface of the classical beamformers: :class:`Beamformer`, the solver registry and :func:`solve`.

Every solver works on a *normalised* copy of the channels (:class:`Problem`): the direct and last-hop links
are scaled by ``sqrt(P_t) / sigma_n`` (and each H_i by its rms, compensated in g), so that internally the
noise power is 1 and the power budget is 1. This keeps the THz scenario (path gains ~1e-8, sigma^2 ~1e-11 W)
well inside complex64 range. SINRs, and hence rates, are invariant under this scaling; :func:`solve` maps the
precoder back (``F = sqrt(P_t) F_normalised``) and recomputes the reported sum rate on the original channels
with :func:`ris_thz.system.sum_rate`.
"""

from __future__ import annotations

import inspect
import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import torch

from ..channel.container import Channels, ChannelSizes
from ..channel.random import make_generator
from ..channel.ris_hardware import IDEAL, RISHardware
from ..runtime import small_solve
from ..system import (cascaded_channel, feasible_phases, network_channel, normalize_power, project_unit_modulus,
                      random_phases, sum_rate)

Tensor = torch.Tensor


@dataclass
class Beamformer:
    """Result of a classical solver for one batch of channels.

    Attributes:
        F: [B, M, K] complex digital precoder in sqrt(W), tr(F F^H) = P_t.
        phases: I complex tensors [B, N_i] (diagonals of Phi_i): the reflection coefficients the RIS realises,
            :func:`ris_thz.system.feasible_phases` with ``channels.ris_hardware`` (|theta| = 1 for the ideal
            element; on the 2^b-level grid for b-bit phases; times beta(phase) for the practical amplitude).
        sum_rate: [B] sum rate in bit/s/Hz of (F, phases) on the given channels (eq. sys_6); for
            ``zf_no_ris`` the rate of the RIS-less system (channel w only).
        history: [T, B] sum rate (bit/s/Hz) per iteration, row 0 = initial point (one row for closed forms).
            For solvers with restarts each entry is the best over the restarts of that channel.
        iterations: iterations run (0 for closed forms).
        solve_time_s: wall-clock seconds for the whole batch.
        name: registry name of the solver.
        info: solver-specific extras (e.g. ``min_sinr`` of method2, ``restarts``).
    """

    F: Tensor
    phases: list[Tensor]
    sum_rate: Tensor
    history: Tensor
    iterations: int
    solve_time_s: float
    name: str
    info: dict = field(default_factory=dict)

    @property
    def time_per_channel_s(self) -> float:
        return self.solve_time_s / max(1, self.F.shape[0])


@dataclass
class Problem(ChannelSizes):
    """Normalised channels (noise 1, power 1) handed to the solver implementations.

    Attributes:
        H: I tensors, ``H[0]`` [B, N_1, M], ``H[i]`` [B, N_{i+1}, N_i] (rms-normalised).
        g: [B, K, N_I] (carries the H rms factors and sqrt(P_t)/sigma_n).
        w: [B, K, M] direct links times sqrt(P_t)/sigma_n.
        generator: torch.Generator for every random draw of the solver.
        hardware: the RIS elements (:class:`~ris_thz.channel.ris_hardware.RISHardware`, from the channels):
            every phase set a solver evaluates or returns is what this hardware realises.
        network: a RIS network's links (:class:`~ris_thz.channel.network.NetworkLinks`, user links times
            sqrt(P_t)/sigma_n), else None (the chain H, g). With a network ``H = []``, ``num_hops`` / ``ris_elements``
            count its R RISs and :meth:`h_eff` is :func:`ris_thz.system.network_channel`.
    """

    H: list[Tensor]
    g: Tensor
    w: Tensor
    generator: torch.Generator
    hardware: RISHardware = IDEAL
    network: object = None

    @property
    def num_hops(self) -> int:
        return len(self.H) if self.network is None else self.network.num_ris

    @property
    def ris_elements(self) -> list[int]:
        return [H_i.shape[1] for H_i in self.H] if self.network is None else list(self.network.ris_elements)

    def feasible(self, phases: Sequence[Tensor]) -> list[Tensor]:
        """What the RIS realises for commanded ``phases`` (:func:`ris_thz.system.feasible_phases`)."""
        return [feasible_phases(t, self.hardware) for t in phases]

    def h_eff(self, phases: Sequence[Tensor]) -> Tensor:
        """Normalised composite channel [B', K, M]; B' may be a multiple of B (restarts), see :meth:`repeat`."""
        if self.network is not None:
            return network_channel(self.network, self.w, phases)
        return cascaded_channel(self.H, self.g, self.w, phases)

    def repeat(self, restarts: int) -> "Problem":
        """Stack ``restarts`` copies along the batch: index r * B + b is restart r of channel b."""
        if restarts == 1:
            return self
        rep = lambda t: t.repeat(restarts, *([1] * (t.ndim - 1)))  # noqa: E731
        return Problem([rep(h) for h in self.H], rep(self.g), rep(self.w), self.generator, self.hardware,
                       None if self.network is None else self.network.repeat(restarts))

    def repeat_interleave(self, copies: int) -> "Problem":
        """Stack ``copies`` copies per channel: index b * copies + j is copy j of channel b."""
        if copies == 1:
            return self
        rep = lambda t: t.repeat_interleave(copies, 0)  # noqa: E731
        return Problem([rep(h) for h in self.H], rep(self.g), rep(self.w), self.generator, self.hardware,
                       None if self.network is None else self.network.repeat_interleave(copies))

    def direct_only(self) -> "Problem":
        """The same problem without RISs (only the direct links w)."""
        return Problem([], self.w.new_zeros(self.batch_size, self.num_users, 0), self.w, self.generator,
                       self.hardware)


# ---- phase initialisation ---------------------------------------------------------------------------
def ones_phases(batch: int, ris_elements: Sequence[int], dtype, device) -> list[Tensor]:
    """Zero phase shift (Phi_i = I) on every element."""
    return [torch.ones(batch, n, dtype=dtype, device=device) for n in ris_elements]


def initial_phases(problem: Problem, phases=None, phase_init: str = "ones", batch: int | None = None) -> list[Tensor]:
    """Phases given by the caller (validated, projected to |theta| = 1) or ``"ones"`` / ``"random"``, as the
    problem's RIS hardware realises them (:meth:`Problem.feasible`; the ideal element: unchanged).

    ``batch`` > B draws independent random phases for every restart (caller-given phases are tiled).
    """
    if not problem.hardware.is_ideal:
        return problem.feasible(_initial_phases(problem, phases, phase_init, batch))
    return _initial_phases(problem, phases, phase_init, batch)


def _initial_phases(problem: Problem, phases, phase_init: str, batch: int | None) -> list[Tensor]:
    B = problem.batch_size
    batch = B if batch is None else batch
    w = problem.w
    if phases is not None:
        phases = list(phases)
        if len(phases) != problem.num_hops:
            raise ValueError(f"phases: expected {problem.num_hops} tensors (one per RIS), got {len(phases)}")
        out = []
        for i, (theta, n) in enumerate(zip(phases, problem.ris_elements)):
            theta = torch.as_tensor(theta, device=w.device)
            if theta.ndim == 1:
                theta = theta.expand(B, -1)
            if tuple(theta.shape) != (B, n):
                raise ValueError(f"phases: phases[{i}] must have shape [{B}, {n}], got {tuple(theta.shape)}")
            theta = project_unit_modulus(theta.to(w.dtype))
            out.append(theta.repeat(batch // B, 1) if batch != B else theta)
        return out
    if phase_init == "ones":
        return ones_phases(batch, problem.ris_elements, w.dtype, w.device)
    if phase_init == "random":
        return random_phases(batch, problem.ris_elements, generator=problem.generator, device=w.device, dtype=w.dtype)
    raise ValueError(f"phase_init: expected 'ones' or 'random', got {phase_init!r}")


def pooled_h_eff(problem: Problem, pool: Sequence[Tensor]) -> Tensor:
    """Composite channels [B, D, K, M] of D candidate phase sets per channel (``pool``: I tensors [B, D, N_i]).

    The cheaper of the two orders of :func:`ris_thz.system.cascaded_channel` with the D candidates stacked into
    one matrix product per hop (their user rows for x <- (x * theta_i) H_i when K <= M, their BS columns for
    R <- theta_i * (H_i R) otherwise), so the channels are never copied per candidate."""
    B, D = pool[0].shape[:2]
    K, M = problem.num_users, problem.num_antennas
    if K <= M:
        x = problem.g.unsqueeze(1)  # [B, 1, K, N_I]
        for H_i, theta_i in zip(reversed(problem.H), reversed(pool)):
            x = ((x * theta_i.unsqueeze(-2)).reshape(B, D * K, -1) @ H_i).view(B, D, K, -1)
        return x + problem.w.unsqueeze(1)
    R = pool[0].unsqueeze(-1) * problem.H[0].unsqueeze(1)  # [B, D, N_1, M]
    for H_i, theta_i in zip(problem.H[1:], pool[1:]):
        cols = R.transpose(1, 2).reshape(B, R.shape[2], D * M)  # [B, N_{i-1}, D * M]
        R = (H_i @ cols).view(B, -1, D, M).transpose(1, 2) * theta_i.unsqueeze(-1)
    x = problem.g @ R.transpose(1, 2).reshape(B, R.shape[2], D * M)  # [B, K, D * M]
    return x.view(B, K, D, M).transpose(1, 2) + problem.w.unsqueeze(1)


def rzf_normalised(h: Tensor) -> Tensor:
    """:func:`~.linear.rzf` at unit noise and power, h^H (h h^H + K I_K)^{-1} = (h^H h + K I_M)^{-1} h^H (push-through
    identity), solved in the smaller of the two sizes (M x M when K > M)."""
    from .linear import rzf  # local import: linear does not depend on base

    K, M = h.shape[-2:]
    if K <= M:
        return rzf(h, 1.0, 1.0)
    eye = torch.eye(M, dtype=h.dtype, device=h.device)
    return normalize_power(small_solve(h.mH @ h + K * eye, h.mH), 1.0)


def sum_rate_normalised(h: Tensor, F: Tensor) -> Tensor:
    """:func:`ris_thz.system.sum_rate` at unit noise, with |x|^2 as re^2 + im^2 (no sqrt): [n]."""
    T = h @ F
    gains = T.real.square() + T.imag.square()
    signal = torch.diagonal(gains, dim1=-2, dim2=-1)
    return torch.log2(1 + signal / (gains.sum(-1) - signal + 1)).sum(-1)


def best_rotations(problem: Problem, pool: Sequence[Tensor], score_of, rotations: int) -> tuple[list[Tensor], Tensor]:
    """Every candidate of ``pool`` (I tensors [B, D, N_i], realised coefficients) turned, hop by hop, by the common
    phase rotation exp(j psi), psi in {2 pi g / G : g = 0 .. G - 1} (G = ``rotations``), whose realisation by the
    RIS (:meth:`Problem.feasible`: each element snapped to its coefficient at the turned phase) scores best with
    ``score_of`` (h [n, K, M] -> sum rate [n]). Returns the turned pool and its scores [B, D].

    Why: with a phase-dependent amplitude (or b-bit phases) turning the whole profile changes every element's
    coefficient at once (the amplitudes the beam pays, its phase against the direct link), a direction that
    AO's element-by-element steps cannot take; from unturned starts AO ended 8-10 % below the manifold ascent
    (one user, N = 256, line of sight, practical amplitude). psi = 0 is one of the candidates, so no start
    scores worse."""
    B, D = pool[0].shape[:2]
    real = problem.w.real.dtype
    pool, best_score = list(pool), None
    for i in range(problem.num_hops):
        best = None
        for g in range(rotations):
            turn = torch.polar(torch.ones((), dtype=real), torch.tensor(2 * math.pi * g / rotations, dtype=real))
            cand = problem.feasible([pool[i] * turn.to(device=pool[i].device, dtype=pool[i].dtype)])[0]
            h = pooled_h_eff(problem, pool[:i] + [cand] + pool[i + 1:])  # [B, D, K, M]
            score = score_of(h.reshape(B * D, *h.shape[2:])).view(B, D)
            if best is None:  # psi = 0
                best, best_score = cand, score
                continue
            better = score > best_score
            best_score = torch.where(better, score, best_score)
            best = torch.where(better.unsqueeze(-1), cand, best)
        pool[i] = best
    return pool, best_score


def multistart_phases(problem: Problem, phases, phase_init: str, restarts: int, screen: int = 1, *,
                      align_rounds: int = 0, scorer: str = "rzf", rotations: int = 16) -> list[Tensor]:
    """Initial phases for ``restarts`` starts, stacked as [restarts * B, N_i] (index r * B + b).

    Start 0 is the caller's ``phases`` / ``phase_init``. The other ``restarts - 1`` are the best of a pool per
    channel: ``screen * (restarts - 1)`` random draws and, where ``screen`` > 1 or ``align_rounds`` > 0,
    theta = 1 and (``align_rounds`` > 0) the K single-user alignment chains of :func:`~.alignment.user_alignment`
    (that many rounds each). A pool larger than ``restarts - 1`` is scored by the sum rate with the precoder
    ``scorer`` (screened multi-start): ``rzf`` (default; near MRT at low SNR and ZF at high SNR, so it ranks
    starts that serve few users fairly, which ZF water-filling does not), ``closed_form`` (ZF water-filling if
    K <= M, else RZF) or ``wmmse<T>`` (T unrolled WMMSE steps, ~7x the cost of RZF).
    ``screen`` = 1 without alignment: plain random restarts. Non-ideal RIS hardware: every pool candidate is first
    turned by the best of ``rotations`` common phase rotations (:func:`best_rotations`; 1 = none).
    """
    from .alignment import user_alignment  # local imports: linear / wmmse / alignment do not depend on base
    from .linear import closed_form_precoder
    from .wmmse import unrolled_iterations, unrolled_wmmse

    if restarts < 1:
        raise ValueError(f"restarts: must be >= 1, got {restarts}")
    if screen < 1:
        raise ValueError(f"screen: must be >= 1, got {screen}")
    if align_rounds < 0:
        raise ValueError(f"align_rounds: must be >= 0, got {align_rounds}")
    if rotations < 1:
        raise ValueError(f"rotations: must be >= 1, got {rotations}")
    B = problem.batch_size
    first = initial_phases(problem, phases, phase_init)
    if restarts == 1 or problem.num_hops == 0:
        return [t.repeat(restarts, 1) for t in first] if restarts > 1 else first
    want = restarts - 1
    pool = [initial_phases(problem, None, "random", batch=B * want * screen)]  # index j * B + b
    if screen > 1 or align_rounds > 0:
        pool.append(ones_phases(B, problem.ris_elements, problem.w.dtype, problem.w.device))
    if align_rounds > 0:
        chains, _ = user_alignment(problem.H, problem.g, problem.w, align_rounds, hardware=problem.hardware)
        pool.append([c.transpose(0, 1).reshape(-1, c.shape[-1]) for c in chains])  # index k * B + b
    extra = [torch.cat(parts) for parts in zip(*pool)]
    if not problem.hardware.is_ideal:  # the alignment chains are continuous: score what the RIS realises
        extra = problem.feasible(extra)
    draws = extra[0].shape[0] // B
    steps = unrolled_iterations(scorer)
    if steps is None and scorer not in ("rzf", "closed_form"):
        raise ValueError(f"scorer: expected 'rzf', 'closed_form' or 'wmmse<T>', got {scorer!r}")

    def score_of(h: Tensor) -> Tensor:  # h [n, K, M] -> sum rate [n] with the scorer's precoder
        if steps is not None:
            F = unrolled_wmmse(h, steps)
        elif scorer == "rzf" or h.shape[-2] > h.shape[-1]:
            F = rzf_normalised(h)
        else:
            F = closed_form_precoder(h, 1.0, 1.0)
        return sum_rate_normalised(h, F)

    score = None
    if not problem.hardware.is_ideal and rotations > 1:  # every candidate turned by its best common rotation
        turned, score = best_rotations(problem, [t.view(draws, B, -1).transpose(0, 1) for t in extra], score_of,
                                       rotations)
        extra, score = [t.transpose(0, 1).reshape(draws * B, -1) for t in turned], score.t()
    if draws > want:
        if score is None:
            h = pooled_h_eff(problem, [t.view(draws, B, -1).transpose(0, 1) for t in extra])  # [B, draws, K, M]
            score = score_of(h.transpose(0, 1).reshape(draws * B, *problem.w.shape[1:])).view(draws, B)
        top = score.topk(want, dim=0).indices  # [restarts - 1, B]
        cols = torch.arange(B, device=top.device)
        extra = [t.view(draws, B, -1)[top, cols].reshape(want * B, -1) for t in extra]
    return [torch.cat([a, b]) for a, b in zip(first, extra)]


# ---- registry ---------------------------------------------------------------------------------------
SolverFn = Callable[..., dict]
_REGISTRY: dict[str, SolverFn] = {}
NETWORK_SOLVERS = {"zf_no_ris"}  # the solvers that take scenario.kind=network channels (the others design a chain)


def register_solver(name: str, network: bool = False) -> Callable[[SolverFn], SolverFn]:
    """Decorator: make ``fn(problem, **options) -> dict`` selectable as ``solve(name, ...)``; ``network=True``: it
    also takes RIS-network channels (``problem.network``, :data:`NETWORK_SOLVERS`).

    ``fn`` returns a dict with ``F`` [B, M, K] (normalised problem, any power; it is rescaled to P_t),
    ``phases`` (I tensors [B, N_i]), optional ``history`` ([T, B] normalised-problem sum rates or None),
    ``iterations``, ``info`` and optionally ``direct_only=True`` (rate evaluated on w alone, I = 0).
    """

    def deco(fn: SolverFn) -> SolverFn:
        if name in _REGISTRY:
            raise ValueError(f"name: solver {name!r} is already registered")
        _REGISTRY[name] = fn
        if network:
            NETWORK_SOLVERS.add(name)
        return fn

    return deco


def available_solvers() -> list[str]:
    """Registry names accepted by :func:`solve`, sorted."""
    return sorted(_REGISTRY)


def solver_options(name: str) -> dict[str, object]:
    """Options (keyword arguments with defaults) of a registered solver."""
    fn = _get(name)
    params = list(inspect.signature(fn).parameters.values())[1:]
    return {p.name: p.default for p in params}


def _get(name: str) -> SolverFn:
    if name not in _REGISTRY:
        raise ValueError(f"name: unknown beamforming solver {name!r}; known solvers: {', '.join(available_solvers())}")
    return _REGISTRY[name]


# ---- validation and normalisation -------------------------------------------------------------------
def _positive_batch(value, name: str, B: int, real, device) -> Tensor:
    t = torch.as_tensor(value, dtype=real, device=device)
    if t.ndim > 1 or (t.ndim == 1 and t.shape[0] not in (1, B)):
        raise ValueError(f"{name}: expected a scalar or shape [{B}], got {tuple(t.shape)}")
    if not bool(torch.isfinite(t).all()) or not bool((t > 0).all()):
        raise ValueError(f"{name}: must be finite and > 0 (W), got {value!r}")
    return t.expand(B) if t.ndim == 0 or t.shape[0] == 1 else t


def normalise(channels: Channels, power, noise_power, generator: torch.Generator) -> tuple[Problem, Tensor]:
    """Problem with unit noise and unit power; returns it and sqrt(P_t) [B] to scale F back."""
    if not isinstance(channels, Channels):
        raise ValueError(f"channels: expected ris_thz.channel.Channels, got {type(channels).__name__}")
    B, w = channels.batch_size, channels.w
    real = w.real.dtype
    P = _positive_batch(power, "power", B, real, w.device)
    noise = channels.noise_tensor() if noise_power is None else noise_power
    noise = _positive_batch(noise, "noise_power", B, real, w.device)
    scale = (P / noise).sqrt().to(w.dtype)  # [B]
    H, lift = [], torch.ones(B, dtype=real, device=w.device)
    for H_i in channels.H:
        rms = H_i.abs().square().mean(dim=(-2, -1)).sqrt()
        rms = torch.where(rms > 0, rms, torch.ones_like(rms))
        H.append(H_i / rms.view(-1, 1, 1).to(H_i.dtype))
        lift = lift * rms
    g = channels.g * (scale * lift.to(w.dtype)).view(-1, 1, 1)
    problem = Problem(H, g, w * scale.view(-1, 1, 1), generator, channels.ris_hardware,
                      None if channels.network is None else channels.network.scale_users(scale))
    return problem, P.sqrt()


def _check_design(design: Channels, channels: Channels) -> Channels:
    """The CSI estimate handed to :func:`solve` (``design_channels``): a Channels of the true channels' sizes."""
    if not isinstance(design, Channels):
        raise ValueError(f"design_channels: expected ris_thz.channel.Channels, got {type(design).__name__}")
    sizes = lambda c: (c.batch_size, c.num_users, c.num_antennas, list(c.ris_elements))  # noqa: E731
    if sizes(design) != sizes(channels):
        raise ValueError(f"design_channels: sizes (B, K, M, N_i) {sizes(design)} differ from the channels' "
                         f"{sizes(channels)}")
    return design


def solve(
    name: str,
    channels: Channels,
    *,
    power,
    noise_power=None,
    generator: torch.Generator | None = None,
    seed: int = 0,
    design_channels: Channels | None = None,
    **options,
) -> Beamformer:
    """Run the classical solver ``name`` on a batch of channels.

    Args:
        name: a registry name, see :func:`available_solvers` (``zf_no_ris``, ``mrt``, ``zf``, ``zf_wf``,
            ``rzf``, ``wmmse``, ``method1``, ``method2``, ``ao``, ``rcg``, ``random``, ``align``).
        channels: :class:`ris_thz.channel.Channels` with B realisations.
        power: P_t in W, scalar or [B] (> 0).
        noise_power: sigma_n^2 in W, scalar or [B] (> 0); default ``channels.noise_tensor()``.
        generator: torch.Generator for random phases / restarts; default ``make_generator(seed, device)``.
        seed: used only when ``generator`` is None (results are deterministic given either).
        design_channels: imperfect CSI (:mod:`ris_thz.channel.csi`): the BS's estimate of ``channels`` (same
            sizes); the solver designs (F, phases) on it and the returned sum rate is scored on ``channels``
            (the truth); ``history`` is then the solver's view (estimated rates) and ``info["estimated_sum_rate"]``
            the rate it believes. None: designs on ``channels`` (perfect CSI).
        **options: solver options, see :func:`solver_options` (``phases``, ``phase_init``, ``max_iters``,
            ``tol``, ``restarts``, ...). Unknown options raise ValueError.

    Returns:
        :class:`Beamformer` with F scaled to tr(F F^H) = P_t and the sum rate on the original channels.
    """
    fn = _get(name)
    if not isinstance(channels, Channels):
        raise ValueError(f"channels: expected ris_thz.channel.Channels, got {type(channels).__name__}")
    if channels.network is not None and name not in NETWORK_SOLVERS:
        raise ValueError(f"schemes: {name!r} designs a RIS chain; scenario.kind=network takes "
                         f"{sorted(NETWORK_SOLVERS)}")
    allowed = solver_options(name)
    unknown = sorted(set(options) - set(allowed))
    if unknown:
        raise ValueError(f"options: solver {name!r} has no option(s) {unknown}; accepted: {sorted(allowed)}")
    if generator is None:
        generator = make_generator(seed, channels.device)
    cuda = channels.w.is_cuda
    if cuda:
        torch.cuda.synchronize(channels.device)
    start = time.perf_counter()
    design = channels if design_channels is None else _check_design(design_channels, channels)
    problem, sqrt_p = normalise(design, power, noise_power, generator)
    problem.hardware = channels.ris_hardware  # the BS knows its RIS hardware, whatever its CSI
    out = fn(problem, **options)
    F = normalize_power(out["F"], sqrt_p.square())  # full power: the optimum always uses all of P_t
    # What the RIS realises (ideal hardware: project_unit_modulus); the reported rate is scored with it.
    phases = [feasible_phases(t, channels.ris_hardware) for t in out["phases"]]
    noise = channels.noise_tensor() if noise_power is None else _positive_batch(
        noise_power, "noise_power", channels.batch_size, channels.w.real.dtype, channels.device)
    with torch.no_grad():
        if out.get("direct_only", False):  # zf_no_ris: the I = 0 system, channel w only
            h_eval = channels.w
        else:
            h_eval = composite_channel(channels, phases)
        rate = sum_rate(h_eval, F, noise)
    history = out.get("history")
    history = rate.unsqueeze(0) if history is None else history
    info = dict(out.get("info", {}))
    if design_channels is not None:  # imperfect CSI: what the solver believes it reaches (on its estimate)
        with torch.no_grad():
            h_design = design.w if out.get("direct_only", False) else composite_channel(design, phases)
            info["estimated_sum_rate"] = sum_rate(h_design, F, noise).detach()
    if cuda:
        torch.cuda.synchronize(channels.device)
    elapsed = time.perf_counter() - start
    return Beamformer(
        F=F.detach(),
        phases=[t.detach() for t in phases],
        sum_rate=rate.detach(),
        history=history.detach(),
        iterations=int(out.get("iterations", 0)),
        solve_time_s=elapsed,
        name=name,
        info=info,
    )


def composite_channel(channels: Channels, phases: Sequence[Tensor]) -> Tensor:
    """h [B, K, M] of ``channels`` at ``phases``: :func:`ris_thz.system.network_channel` for a RIS network,
    :func:`ris_thz.system.cascaded_channel` for a chain."""
    if channels.network is not None:
        return network_channel(channels.network, channels.w, phases)
    return cascaded_channel(channels.H, channels.g, channels.w, phases)


def best_of_restarts(values: Tensor, restarts: int) -> tuple[Tensor, Tensor]:
    """values [R * B] -> (best value [B], best restart index [B]) with index r * B + b = restart r."""
    v = values.view(restarts, -1)
    best, idx = v.max(0)
    return best, idx


def select_restart(t: Tensor, idx: Tensor, restarts: int) -> Tensor:
    """Pick restart ``idx[b]`` of every channel from t [R * B, ...] -> [B, ...]."""
    if restarts == 1:
        return t
    tv = t.view(restarts, -1, *t.shape[1:])
    B = tv.shape[1]
    return tv[idx, torch.arange(B, device=t.device)]
