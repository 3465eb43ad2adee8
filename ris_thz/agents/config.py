"""Schemas of the Hydra groups ``agent``, ``network`` and ``budget`` (one dataclass per component).

``agent=<preset>`` composes one of :data:`AGENT_SCHEMAS` (selected by the preset's ``defaults: [<algorithm>_schema]``),
``network=<preset>`` one of :data:`NETWORK_SCHEMAS`; a new agent adds its dataclass here, a YAML preset in
``conf/agent/`` and one :func:`ris_thz.training.register_agent` entry.

Step vocabulary used everywhere in training: one *env step* advances all ``num_envs`` batched environments
once (``num_envs`` frames); an *update* is one gradient step of critic and actor on a minibatch of ``W``
transitions. The paper's Algorithm 1 has one environment and one update per env step.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Optional

from ..schema import ABSENT, Checks, rng
from .router import RouterConfig  # the learned router's schema lives beside its code


@dataclass
class MLPConfig:
    """Actor / critic widths (paper Section IV.A: FC input layer, two hidden layers, output).

    Layout of both networks: ``Linear(in, h1) -> act -> [BatchNorm(h1)] -> Linear(h1, h2) -> act -> Linear(h2, out)``,
    i.e. batch norm sits between the two hidden layers. The actor uses ReLU, the critic ``critic_activation``
    (tanh in the paper, "to have negative inputs"). Inputs are whitened with per-feature statistics of the first
    collected batch (paper: "the input state needs the whitening process"), stored in the checkpoint.
    """

    name: str = "paper"
    kind: str = "mlp"  # the NETWORK_SCHEMAS key
    actor_hidden: list[int] = field(default_factory=lambda: [512, 512])
    critic_hidden: list[int] = field(default_factory=lambda: [512, 512])
    batch_norm: bool = True  # between the two hidden layers (paper)
    actor_activation: str = "relu"  # relu | tanh | elu
    critic_activation: str = "tanh"  # paper: tanh in the critic
    actor_output: str = "tanh"  # tanh (bounded reals, the env projects) | linear (unbounded reals)
    whiten_inputs: bool = True
    # Where the action enters the critic: 1 = at the second hidden layer, after the state's input layer and
    # batch norm (Lillicrap et al.; the default); 0 = concatenated with the state at the input (every hidden
    # layer can mix state and action: needed for Q(s, a) with strong state-action products).
    critic_action_layer: int = 1


NetworkConfig = MLPConfig  # the fully connected actor / critic of the paper


@dataclass
class GNNConfig:
    """Permutation-equivariant policy (:mod:`ris_thz.agents.gnn`): K user nodes and one node per RIS, message
    passing over ``layers`` layers, phases from heads normalised to |theta| = 1; runs at any K, N_i and I.
    Reads the raw channels (the env keeps its structured state). The defaults here are the pure one-pass
    network; ``conf/network/gnn.yaml`` sets the measured best (width 128, refine_steps 3, user_chains 5).

    Attributes:
        arch: ``gnn`` (equivariant, any K) | ``mlp`` (flat features of all users, fixed K).
        hidden: width of every embedding / hidden layer.
        layers: message-passing layers (``gnn``) or hidden layers (``mlp``).
        phase_head: linear | beam | both (module doc of :mod:`ris_thz.agents.gnn`).
        activation: relu | elu | tanh.
        layer_norm: LayerNorm after every update (stabilises the unnormalised-input start).
        refine_steps: unrolled phase-alignment steps after the heads (``gnn`` only, 0 = pure one-pass network):
            per step and hop i, with the user weights a = softmax_k(Linear(x_k)) of the network,
            theta_i <- Proj_1(sum_k a_k conj(G_k^(i) conj(h_k)) / rms_k + softplus(gamma) theta_i), G_k^(i) at the
            current phases of the other hops and h_k the current composite channel (the MRT beam of user k).
        user_chains: ``gnn`` with ``refine_steps`` > 0 only; 0 = off. Otherwise, before the network, run that many
            single-user alignment rounds per user from theta = 1 (no gradient; K chains batched), append
            log(1 + ||h_k||^2 sigma^-2 P) of user k's focused channel to its node input and (times a learned
            beta) to its selection score, and add the chains' phases mixed by the selection to the heads' theta_i:
            the selection learns "how strong would user k be if the RIS chain focused on it".
        chain_rates: with ``user_chains``: also score every user's chain by the sum rate of ALL users at its
            phases (RZF precoder; K closed-form evaluations in the forward pass, the choice ``solve("align")``
            makes), appended as log(1 + C_k) to node k's input and, times a learned beta, to its selection score.
        rate_steps: ``gnn`` only; unrolled sum-rate ascent steps at the end of the forward pass (0 = off): per step
            and hop i, theta_i <- Proj_1(theta_i + softplus(mu_s) d_i / rms(d_i)), d_i the sum-rate direction at
            fixed precoder (:func:`ris_thz.beamforming.alignment.sum_rate_direction`, wmmse3 F), mu_s learned
            (starts at 1 rad-scale). Unlike the alignment steps it weighs every user by what it adds to the sum
            rate, so the network can serve several users where that pays (deep-unfolded projected gradient).
        select_best: ``gnn`` with ``user_chains`` only; at inference (eval mode) keep, per channel, the best of
            the network's phases and the user chains by the closed-form sum rate with the wmmse3 precoder
            (:func:`ris_thz.beamforming.alignment.candidate_sum_rates`): the single action is then never below
            the best of those chains. Training (train mode) is unchanged.
        select_chains: the chains that compete with ``select_best``: the m of highest single-user gain
            (min(K, m) + 1 evaluations per channel; at low SNR the best chain is among the strongest).
    """

    name: str = "gnn"
    kind: str = "gnn"
    arch: str = "gnn"
    hidden: int = 256
    layers: int = 2
    phase_head: str = "both"
    activation: str = "relu"
    layer_norm: bool = True
    refine_steps: int = 0
    user_chains: int = 0
    chain_rates: bool = False
    rate_steps: int = 0
    select_best: bool = False
    select_chains: int = 8


@dataclass
class AgentBase:
    """Fields every agent schema has: its preset ``name``, the registry key ``algorithm`` (labels read
    ``<algorithm>_<mode>``, e.g. ``ddpg_heldout``) and the env keys its preset chooses."""

    name: str = "ddpg"
    algorithm: str = "ddpg"
    env_overrides: dict[str, Any] = field(default_factory=dict)  # e.g. {action_mode: full} for the paper recipe


@dataclass
class DDPGConfig(AgentBase):
    """DDPG hyper-parameters: the defaults of ``agent=ddpg`` (the preset adds only ``actor_lr = critic_lr = lr``,
    the top-level key); ``agent=ddpg_paper`` lists what the paper's Table I changes (beta = 0.99, tau = 1e-3,
    W = 16, the exploration schedule, the full action).

    ``lr_decay_mode`` interprets the paper's mu^(t) = lambda mu^(t-1) with lambda = 0.005, which taken
    literally makes the learning rate vanish after one step:
      * ``per_step``     mu <- (1 - lambda) mu after every update,
      * ``per_episode``  mu <- (1 - lambda) mu after every episode (T env steps),
      * ``weight_decay`` constant mu, Adam weight decay lambda (L2 on the weights),
      * ``inverse_time`` mu_t = mu_0 / (1 + lambda t) after t updates (the ``decay`` argument of the Keras /
        TensorFlow optimisers of the paper's era; lambda >= 0, any size),
      * ``none``         constant mu.
    Every decayed rate is floored at ``min_lr``.

    ``feasible_actions``: false (default) -- the actor outputs reals, the env projects them (the critic sees the
    raw reals); true -- the actor's output passes through a differentiable projection onto the feasible set in
    the env's feature layout (phases mode: every complex theta entry to unit modulus; full mode: F to unit
    Frobenius norm, theta to unit modulus), and the replay stores the projection of the executed (noisy)
    action, so the critic sees the feasible action the env executes (not for ``env.residual=true``).

    ``actor_gradient``: ``critic`` (default) -- deterministic policy gradient through Q(s, pi(s)); ``exact``
    -- the actor ascends the known, differentiable sum rate (:func:`ris_thz.agents.exact.feasible_sum_rate`)
    of pi(s) on the env's current channels (the batch just collected); the critic is still trained as usual.
    """

    gamma: float = 0.0  # beta in the paper (0.99); 0 treats the task as the contextual bandit it is
    actor_lr: float = 1e-3  # mu_a
    critic_lr: float = 1e-3  # mu_c
    tau: float = 5e-3  # tau_a = tau_c (one SoftUpdate; Table I: 1e-3)
    lr_decay: float = 0.005  # lambda_a = lambda_c
    lr_decay_mode: str = "per_episode"  # per_episode | per_step | weight_decay | inverse_time | none
    min_lr: float = 1e-5  # floor for the decayed learning rates
    buffer_size: int = 100_000  # D (transitions)
    replay_channel_table: bool = True  # store the static channel features once per env and episode (same numbers, ~1/30 the memory)
    batch_size: int = 256  # W (Table I: 16)
    target_update_interval: int = 1  # U (updates between soft target updates)
    updates_per_batch: int = 1  # gradient updates per collected env step (all num_envs frames)
    exploration: str = "gaussian"  # gaussian | ou
    exploration_sigma_init: float = 0.3  # Gaussian exploration noise, annealed linearly (Table I: 0.2 -> 0.01 over 1e5)
    exploration_sigma_end: float = 0.02
    exploration_annealing_frames: int = 200_000  # frames (env steps x num_envs)
    grad_clip: float = 0.0  # 0 = off; max global grad norm otherwise
    reward_scale: float = 1.0  # the critic regresses reward_scale * r (metrics report raw sum rates)
    eval_noise_sigma: float = 0.0  # Gaussian noise on the actor's reals during evaluation refinement (0 = deterministic)
    feasible_actions: bool = False  # actor output projected onto the feasible set; replay stores projected actions
    actor_gradient: str = "critic"  # critic (DPG through Q) | exact (gradient of the known sum rate, current channels)
    adam: str = "foreach"  # foreach (bit-identical to torch's CPU default single, faster) | single | fused (fastest, not bit-identical)
    # torch.compile the update's critic and actor losses (forward + backward; DDPG's fast path only), as torchrl's
    # sota-implementations/ddpg does with cfg.compile.compile. Off by default: the first updates pay the compile.
    compile: bool = False
    compile_mode: Optional[str] = None  # torch.compile mode: null (torch's default) | reduce-overhead (CUDA graphs on CUDA) | max-autotune | ...
    # the env keys the agent sets: phases actions, F by zf_wf when K <= M, else rzf (auto: resolved by ris_thz.train)
    env_overrides: dict[str, Any] = field(default_factory=lambda: {"action_mode": "phases", "phases_precoder": "auto"})


AgentConfig = DDPGConfig  # the default agent


@dataclass
class TD3Config(DDPGConfig):
    """TD3 (Fujimoto et al. 2018) on top of the DDPG fields: twin critics, target policy smoothing and
    delayed actor / target updates (TorchRL ``TD3Loss``; the delay is applied in the training loop).
    ``target_update_interval`` is not used: the targets move with every (delayed) actor step."""

    name: str = "td3"
    algorithm: str = "td3"
    num_qvalue_nets: int = 2  # passed explicitly (some TorchRL docs state another default)
    policy_noise: float = 0.2  # target policy smoothing noise (in the actor's [-1, 1] reals)
    noise_clip: float = 0.5
    policy_delay: int = 2  # critic updates per actor (and target) update


@dataclass
class SumRateConfig(AgentBase):
    """Critic-free learner on the exact sum rate (deterministic policy gradient through the known, differentiable
    reward; Jiang et al. JSAC 2021, PODS ICML 2021): loss = -mean sum rate of the env's feasible action on a
    batch of channels -- fresh channels at every update (``mode=heldout``) or the fixed pool (``online``).
    One update per env step of the ``num_envs`` batched envs; no replay buffer, no exploration.
    """

    name: str = "sumrate"
    algorithm: str = "sumrate"
    lr: float = 1e-3  # Adam learning rate
    lr_decay_mode: str = "cosine"  # cosine (to min_lr over the run) | inverse_time | none
    lr_decay: float = 0.0  # inverse_time: mu_t = mu_0 / (1 + lr_decay * t)
    min_lr: float = 1e-5
    grad_clip: float = 1.0  # max global gradient norm (0 = off)
    precoder: str = "env"  # differentiable F for phases mode: env (= env.phases_precoder) | rzf | zf_wf | wmmse_unrolled
    # F for the policy's phases at held-out evaluation (evaluate_policy: train's summary, evaluate, figures):
    # any env.phases_precoder (wmmse<T>, wmmse, zf_wf, ...); None = the training one. The network is trained
    # with the cheap differentiable one and served with a stronger one: its phases are the same, F is better.
    eval_precoder: Optional[str] = None


@dataclass
class BudgetConfig:
    """How long to train and evaluate (presets: smoke, quick, paper). Steps are batched env steps."""

    name: str = "quick"
    episodes: int = field(default=20, metadata=rng(lo=1, integer=True))  # Z
    episode_steps: int = field(default=200, metadata=rng(lo=1, integer=True))  # T (sets env.episode_steps)
    init_random_frames: int = field(default=1000, metadata=rng(lo=0, integer=True))  # uniform-random actions before the actor acts (frames)
    eval_channels: int = field(default=64, metadata=rng(lo=1, integer=True))  # held-out channel set size (and the online pool size)
    eval_refine_steps: int = field(default=200, metadata=rng(lo=1, integer=True))  # T at evaluation: policy steps from the initial action per channel
    eval_seed_offset: int = field(default=10_000, metadata=rng(lo=0, hi=2**62, integer=True, hi_text="2**62"))  # held-out channels use seed + this (never the training stream)
    checkpoint_interval: int = field(default=1000, metadata=rng(lo=1, integer=True))  # env steps between checkpoints (and one at the end)
    checkpoint_replay_max_gib: float = field(default=1.0, metadata=rng(lo=0, inf=True, note="0 = never save the replay buffer"))  # replay agents: the buffer goes to replay.pt (exact resume) up to this size
    max_seconds: Optional[float] = field(default=None, metadata=rng(lo=0, none=True, inf=True, note="0 = no cap"))  # wall-clock cap on training (then evaluate and finish)
    num_threads: int = field(default=1, metadata=rng(lo=0, integer=True))  # torch intra-op CPU threads (0 = torch's default); small nets are fastest on 1
    # Policy + refinement: k iterations of a classical solver from the policy's single action, reported beside
    # the same k iterations from one random start (the equal-time classical yardstick). 0 = off.
    eval_polish_iters: int = field(default=10, metadata=rng(lo=0, integer=True))
    eval_polish_solver: str = "ao"  # ao | rcg


AGENT_SCHEMAS: dict[str, type] = {"ddpg": DDPGConfig, "td3": TD3Config, "sumrate": SumRateConfig}  # algorithm -> schema (ConfigStore: agent/<key>_schema)
NETWORK_SCHEMAS: dict[str, type] = {"mlp": MLPConfig, "gnn": GNNConfig, "router": RouterConfig}  # kind -> schema (ConfigStore: network/<key>_schema)


COMPILE_MODES = (None, "default", "reduce-overhead", "max-autotune", "max-autotune-no-cudagraphs")  # torch.compile's


# ---- ranges: checked on the composed config before a run writes anything ----------------------------------
def check_agent(c: Checks) -> None:
    algorithm = c.value("agent.algorithm")
    prec = c.value("agent.eval_precoder")
    if prec not in (ABSENT, None):
        from ..beamforming.wmmse import unrolled_iterations
        from ..envs.config import PHASES_PRECODERS

        if prec not in PHASES_PRECODERS and unrolled_iterations(str(prec)) is None:
            c.fail("agent.eval_precoder", f"null or one of {list(PHASES_PRECODERS)} or wmmse<T> (T unrolled WMMSE "
                   "steps, e.g. wmmse10)", prec)
    for name in ("actor_lr", "critic_lr", "lr"):  # ddpg / td3: actor_lr, critic_lr; sumrate: lr
        value = c.number(f"agent.{name}", lo=0, lo_open=True)
        if value is not None and value > 1 and c.key(f"agent.{name}") != "lr":  # `lr` warned above
            c.warn(f"agent.{name}", f"{value:g} > 1 is an unusually large learning rate")
    c.number("agent.min_lr", lo=0)
    c.number("agent.grad_clip", lo=0, note="0 = off")
    check_lr_decay(c, replay=algorithm in ("ddpg", "td3"))
    c.number("agent.gamma", lo=0, hi=1)
    c.number("agent.tau", lo=0, hi=1, lo_open=True)
    c.number("agent.buffer_size", lo=1, integer=True)
    batch = c.number("agent.batch_size", lo=1, integer=True)
    buffer = c.value("agent.buffer_size")
    if isinstance(batch, int) and isinstance(buffer, int) and batch > buffer:
        raise ValueError(f"agent.batch_size: must be <= agent.buffer_size={buffer}, got {batch}")
    c.number("agent.target_update_interval", lo=1, integer=True)
    c.number("agent.updates_per_batch", lo=0, integer=True)
    c.number("agent.exploration_sigma_init", lo=0)
    c.number("agent.exploration_sigma_end", lo=0)
    c.number("agent.exploration_annealing_frames", lo=1, integer=True)
    c.number("agent.reward_scale", lo=0, lo_open=True)
    c.number("agent.eval_noise_sigma", lo=0)
    c.number("agent.num_qvalue_nets", lo=1, integer=True)
    c.number("agent.policy_noise", lo=0)
    c.number("agent.noise_clip", lo=0)
    c.number("agent.policy_delay", lo=1, integer=True)
    check_compile(c)


def check_lr_decay(c: Checks, *, replay: bool) -> None:
    """``agent.lr_decay`` = lambda: >= 0 under ``inverse_time`` (mu_0 / (1 + lambda t)) and for the critic-free
    learner; in [0, 1) for the replay agents' (1 - lambda) factor (per_step / per_episode / weight_decay)."""
    if replay and c.value("agent.lr_decay_mode") != "inverse_time":
        c.number("agent.lr_decay", lo=0, hi=1, hi_open=True)
    else:
        c.number("agent.lr_decay", lo=0)


def check_compile(c: Checks) -> None:
    """``agent.compile`` (a bool; DDPG's update only) and ``agent.compile_mode`` (null or a torch.compile mode)."""
    value = c.value("agent.compile")
    if value is not ABSENT:
        if not isinstance(value, bool):
            c.fail("agent.compile", "true or false", value)
        if value and c.value("agent.algorithm") != "ddpg":
            c.fail("agent.compile", f"false with agent.algorithm={c.value('agent.algorithm')} (the compiled update "
                   "is DDPG's)", value)
    mode = c.value("agent.compile_mode")
    if mode is not ABSENT and mode not in COMPILE_MODES:
        c.fail("agent.compile_mode", f"null or one of {[m for m in COMPILE_MODES if m]}", mode)


def check_network(c: Checks) -> None:
    if c.value("network.kind") == "gnn":
        c.number("network.hidden", lo=1, integer=True)
        c.number("network.layers", lo=1, integer=True)
        c.number("network.refine_steps", lo=0, integer=True)
        c.number("network.user_chains", lo=0, integer=True)
        c.number("network.rate_steps", lo=0, integer=True)
        c.number("network.select_chains", lo=1, integer=True)
        chains = c.value("network.user_chains")
        if c.value("network.select_best") is True and isinstance(chains, int) and chains == 0:
            c.fail("network.select_best", "false with network.user_chains=0 (it compares the network's phases "
                   "with the users' chains)", True)
        return
    c.integers("network.actor_hidden", lo=1)
    c.integers("network.critic_hidden", lo=1, min_len=2)
    layer = c.value("network.critic_action_layer")
    if layer is not ABSENT and (isinstance(layer, bool) or layer not in (0, 1)):
        c.fail("network.critic_action_layer", "0 (input) or 1 (second hidden layer)", layer)
