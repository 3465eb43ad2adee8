"""Actor and critic networks (paper Section IV.A, Fig. 3).

Both are fully connected: input layer, two hidden layers with batch norm between them, output layer::

    x -> Whiten -> Linear(in, h1) -> act -> BatchNorm1d(h1) -> Linear(h1, h2) -> act -> Linear(h2, out)

* Actor: ReLU, output ``action_dim`` reals through tanh (``actor_output: tanh``) or linear. The actor does
  **not** normalise power or project onto the unit circle itself: the environment applies the feasibility
  projection (tr(FF^H) = P_t, |theta| = 1) to whatever reals it receives, so the critic and the reward see the
  same feasible action. The projection is scale invariant, so bounding the reals with tanh loses nothing and keeps
  the critic's inputs in a fixed box.
* Critic: Q(s, a), tanh activations (the paper's choice), scalar output; the action enters at the second
  hidden layer so that batch norm (after the first) acts on state features only (see :class:`Critic`).
* Whitening: per-feature loc/scale buffers fitted once on the first collected batch (the paper whitens the state;
  THz channel entries are ~1e-6, far from unit scale). They are part of ``state_dict`` and so of checkpoints.

Hidden widths come from ``network=small|paper|large``; any number of hidden layers works, batch norm goes after
every hidden layer except the last one (with two layers: between them, as the paper has it).

Optional (``agent.feasible_actions=true``): a :class:`FeasibleProjection` after the actor's output maps its reals
onto the feasible set in the env's feature layout, so that what the critic sees is the action the env executes.
"""

from __future__ import annotations

import math

import torch
from tensordict.nn import TensorDictModule
from torch import nn
from torchrl.modules import ValueOperator

from ..envs import unwrap
from ..envs.layout import complex_to_features, features_to_complex
from ..system import project_unit_modulus
from .config import NetworkConfig

_ACTIVATIONS = {"relu": nn.ReLU, "tanh": nn.Tanh, "elu": nn.ELU}


def _activation(name: str) -> type[nn.Module]:
    if name not in _ACTIVATIONS:
        raise ValueError(f"network activation: expected one of {sorted(_ACTIVATIONS)}, got {name!r}")
    return _ACTIVATIONS[name]


class Whiten(nn.Module):
    """x -> (x - loc) / scale with per-feature buffers (identity until :meth:`fit` is called)."""

    def __init__(self, dim: int):
        super().__init__()
        self.register_buffer("loc", torch.zeros(dim))
        self.register_buffer("scale", torch.ones(dim))
        self.register_buffer("fitted", torch.zeros((), dtype=torch.bool))

    @torch.no_grad()
    def fit(self, x: torch.Tensor, eps: float = 1e-30) -> None:
        x = x.reshape(-1, x.shape[-1]).to(self.loc)
        self.loc.copy_(x.mean(0))
        std = x.std(0) if x.shape[0] > 1 else x.abs().mean(0)
        # Features that never vary (zero-padding, constants) keep unit scale rather than blowing up.
        floor = eps
        self.scale.copy_(torch.where(std > floor, std, torch.ones_like(std)))
        self.fitted.fill_(True)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return (x - self.loc) / self.scale


class MLP(nn.Module):
    """Input layer, hidden layers (batch norm between them), output layer; works on any leading batch shape."""

    def __init__(self, in_dim: int, hidden: list[int], out_dim: int, *, activation: str, batch_norm: bool,
                 whiten: bool, output: str = "linear", projection: nn.Module | None = None):
        super().__init__()
        self.projection = projection  # stateless (no parameters or buffers): state_dict keys are unchanged
        if len(hidden) < 1 or any(int(h) <= 0 for h in hidden):
            raise ValueError(f"network hidden widths: expected positive integers, got {list(hidden)}")
        act = _activation(activation)
        self.whiten = Whiten(in_dim) if whiten else None
        layers: list[nn.Module] = []
        prev = in_dim
        for i, width in enumerate(hidden):
            layers += [nn.Linear(prev, width), act()]
            if batch_norm and i < len(hidden) - 1:
                layers.append(nn.BatchNorm1d(width))
            prev = width
        layers.append(nn.Linear(prev, out_dim))
        if output == "tanh":
            layers.append(nn.Tanh())
        elif output != "linear":
            raise ValueError(f"network.actor_output: expected tanh or linear, got {output!r}")
        self.body = nn.Sequential(*layers)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        if self.whiten is not None:
            x = self.whiten(x)
        lead = x.shape[:-1]
        y = self.body(x.reshape(-1, x.shape[-1]))  # BatchNorm1d wants [N, C]
        if self.projection is not None:
            y = self.projection(y)
        return y.reshape(*lead, y.shape[-1])


class Critic(nn.Module):
    """Q(s, a). The state goes through the input layer and batch norm; the action joins at the second hidden
    layer (as in Lillicrap et al. 2016, the DDPG paper). Batch norm then normalises state features only: on the
    actor's minibatch the actions are nearly identical, and a batch norm over action-dependent features would
    subtract their common level, hiding from Q the absolute action the actor loss differentiates."""

    def __init__(self, obs_dim: int, action_dim: int, cfg: NetworkConfig):
        super().__init__()
        hidden = list(cfg.critic_hidden)
        if len(hidden) < 2 or any(int(h) <= 0 for h in hidden):
            raise ValueError(f"network.critic_hidden: expected at least two positive widths, got {hidden}")
        act = _activation(cfg.critic_activation)
        self.action_layer = int(cfg.critic_action_layer)
        if self.action_layer not in (0, 1):
            raise ValueError(f"network.critic_action_layer: expected 0 (input) or 1 (second hidden layer), "
                             f"got {self.action_layer}")
        self.obs_whiten = Whiten(obs_dim) if cfg.whiten_inputs else None
        in0 = obs_dim + (action_dim if self.action_layer == 0 else 0)
        head: list[nn.Module] = [nn.Linear(in0, hidden[0]), act()]
        if cfg.batch_norm:
            head.append(nn.BatchNorm1d(hidden[0]))
        self.head = nn.Sequential(*head)
        layers: list[nn.Module] = []
        prev = hidden[0] + (action_dim if self.action_layer == 1 else 0)
        for width in hidden[1:]:
            layers += [nn.Linear(prev, width), act()]
            prev = width
        layers.append(nn.Linear(prev, 1))
        self.body = nn.Sequential(*layers)

    def forward(self, observation: torch.Tensor, action: torch.Tensor) -> torch.Tensor:
        if self.obs_whiten is not None:
            observation = self.obs_whiten(observation)
        lead = observation.shape[:-1]
        obs, act = observation.reshape(-1, observation.shape[-1]), action.reshape(-1, action.shape[-1])
        if self.action_layer == 0:
            q = self.body(self.head(torch.cat([obs, act], -1)))
        else:
            q = self.body(torch.cat([self.head(obs), act], -1))
        return q.reshape(*lead, 1)


class FeasibleProjection(nn.Module):
    """Differentiable projection of action reals [..., D_a] onto the feasible set, in the env's feature layout.

    The action is the env's: ``[F (full mode only), theta_1, ..., theta_I]``, each complex block laid out by
    :mod:`ris_thz.envs.layout` (``blocks`` or ``interleaved``). Every theta entry becomes theta / |theta| (zeros
    -> 1, as :func:`ris_thz.system.project_unit_modulus`); F is scaled to unit Frobenius norm (all-zero -> the
    all-ones matrix, normalised, as the env's guard). The env's own projection (theta / |theta|, tr(F F^H) =
    P_t) is scale invariant, so it maps a projected action to the very same feasible (F, Phi) as the raw one,
    and the projection is idempotent. No parameters or buffers.

    With b-bit phases or the practical amplitude this stays the continuous unit-modulus projection: the
    actor emits commanded phases, the env realises them (:func:`ris_thz.system.feasible_phases` only reads
    arg(theta), so it realises the projected action exactly as the raw one), and the critic learns Q of the
    commanded action against the reward of its realisation.
    """

    def __init__(self, *, layout: str, full: bool, antennas: int, users: int, ris_elements: list[int],
                 eps: float = 1e-20):
        super().__init__()
        self.layout, self.full, self.eps = layout, bool(full), float(eps)
        self.shapes = ([(int(antennas), int(users))] if self.full else []) + [(int(n),) for n in ris_elements]
        self.action_dim = sum(2 * math.prod(shape) for shape in self.shapes)
        features_to_complex(torch.zeros(1, 2 * math.prod(self.shapes[0])), self.shapes[0], layout)  # checks layout

    @classmethod
    def for_env(cls, env) -> "FeasibleProjection":
        """The projection matching ``env`` (a TransformedEnv over a RISEnv, or the RISEnv itself)."""
        base = unwrap(env)
        return cls(layout=base.cfg.layout, full=base.full, antennas=base.M, users=base.K, ris_elements=list(base.Ns))

    def forward(self, action: torch.Tensor) -> torch.Tensor:
        if action.shape[-1] != self.action_dim:
            raise ValueError(f"FeasibleProjection: expected {self.action_dim} action features, got {action.shape[-1]}")
        parts, offset = [], 0
        for i, shape in enumerate(self.shapes):
            width = 2 * math.prod(shape)
            z = features_to_complex(action[..., offset:offset + width], shape, self.layout)
            offset += width
            if self.full and i == 0:  # F: unit Frobenius norm (all-zero -> all-ones, the env's guard)
                norm = z.abs().square().sum((-2, -1), keepdim=True).sqrt()
                zero = norm <= self.eps
                z = torch.where(zero, torch.ones_like(z), z) / torch.where(zero, math.prod(shape) ** 0.5, norm)
            else:  # theta: unit modulus, zeros -> 1
                z = project_unit_modulus(z, self.eps)
            parts.append(complex_to_features(z, len(shape), self.layout))
        return torch.cat(parts, -1)


def make_actor(obs_dim: int, action_dim: int, cfg: NetworkConfig, *,
               projection: nn.Module | None = None) -> TensorDictModule:
    """The actor; ``projection`` (e.g. :class:`FeasibleProjection`) is applied to its output when given."""
    net = MLP(obs_dim, list(cfg.actor_hidden), action_dim, activation=cfg.actor_activation,
              batch_norm=cfg.batch_norm, whiten=cfg.whiten_inputs, output=cfg.actor_output, projection=projection)
    return TensorDictModule(net, in_keys=["observation"], out_keys=["action"])


def make_critic(obs_dim: int, action_dim: int, cfg: NetworkConfig) -> ValueOperator:
    return ValueOperator(Critic(obs_dim, action_dim, cfg), in_keys=["observation", "action"])


def fit_whitening(actor: TensorDictModule, critic: ValueOperator, observation: torch.Tensor) -> None:
    """Fit the input whitening of both networks on a batch of observations (once, before the first update)."""
    if actor.module.whiten is not None:
        actor.module.whiten.fit(observation)
    if critic.module.obs_whiten is not None:
        critic.module.obs_whiten.fit(observation)
