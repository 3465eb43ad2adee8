"""Observation pipeline: complex split -> concatenation -> whitening (paper IV.A/IV.B.1).

``RISEnv`` emits structured real views of complex tensors; :func:`build_transforms` turns them into the flat
float ``observation`` [B, D_s] the actor and critic read:

1. :class:`ComplexSplit` -- each ``[B, *shape, 2]`` view -> ``("features", name)`` [B, 2 prod(shape)]
   (layout ``blocks`` = [Re, Im] ports as in the paper, or ``interleaved``); invertible (:meth:`ComplexSplit.inv`).
2. ``CatTensors`` -> ``observation`` (D_s = 2MK + 2 sum N_i + 2 M N_1 + 2 sum N_i N_{i+1} + 2 K N_I + 2KM
   for ``observation=full``: the paper's D_s plus the direct channel w_k, which its formula leaves out).
3. ``ObservationNorm`` with explicit loc/scale (:func:`estimate_observation_stats`, seeded) or ``VecNormV2``.
4. ``ExcludeTransform`` of the raw structured state unless ``env.keep_state``.
"""

from __future__ import annotations

import math
import os
from collections.abc import Sequence

import torch
from tensordict import TensorDictBase
from tensordict.utils import NestedKey
from torchrl.data import Composite, Unbounded
from torchrl.envs import TransformedEnv
from torchrl.envs.transforms import CatTensors, Compose, ExcludeTransform, ObservationNorm, Transform, VecNormV2

from .config import EnvConfig
from .layout import features_to_real_view, real_view_to_features

RAW_KEYS = ("channels", "prev_action", "cascaded")


def feature_keys(env) -> list[tuple[str, str]]:
    """Structured keys that enter the observation, in order (prev action first, then channel information)."""
    keys = [("prev_action", "F")] + [("prev_action", f"theta_{i + 1}") for i in range(env.I)]
    if not env.cfg.observe_prev_action:
        keys = []
    if env.cfg.observation == "full":
        keys += [("channels", f"H_{i + 1}") for i in range(env.I)]
        keys += [("channels", "g")] if env.I else []
        keys += [("channels", "w")]
    else:
        keys += [("channels", "w"), ("cascaded", "h_eff")]
        for i in range(env.I):
            keys += [("cascaded", f"L_{i + 1}"), ("cascaded", f"R_{i + 1}")]
    return keys


class ComplexSplit(Transform):
    """Complex (as a real view [B, *shape, 2]) -> flat real features [B, 2 prod(shape)].

    Args:
        in_keys: keys of real views of complex tensors (last dim 2 = (Re, Im)).
        out_keys: keys of the features (default ``("features", *in_key)``).
        layout: ``blocks`` ([Re(vec z), Im(vec z)]) or ``interleaved`` (see :mod:`ris_thz.envs.layout`).
        dtype: dtype of the features (float32 for the networks).

    :meth:`inv` maps features back to the real views (and :meth:`to_complex` to complex tensors); it is not
    used on the action path (the env decodes its flat action with the same layout).
    """

    def __init__(self, in_keys: Sequence[NestedKey], out_keys: Sequence[NestedKey] | None = None, *,
                 layout: str = "blocks", dtype: torch.dtype = torch.float32):
        in_keys = [k if isinstance(k, tuple) else (k,) for k in in_keys]
        if out_keys is None:
            out_keys = [("features", *k) for k in in_keys]
        super().__init__(in_keys=in_keys, out_keys=list(out_keys))
        self.layout, self.dtype = layout, dtype
        self.shapes: dict = {}

    def _split(self, key, value: torch.Tensor, batch_ndim: int) -> torch.Tensor:
        ndim = value.ndim - batch_ndim - 1
        self.shapes.setdefault(key, tuple(value.shape[batch_ndim:-1]))
        return real_view_to_features(value, ndim, self.layout).to(self.dtype)

    def _call(self, next_tensordict: TensorDictBase) -> TensorDictBase:
        b = next_tensordict.batch_dims
        for in_key, out_key in zip(self.in_keys, self.out_keys):
            value = next_tensordict.get(in_key, None)
            if value is None:
                raise KeyError(f"{type(self).__name__}: {in_key!r} not found")
            next_tensordict.set(out_key, self._split(in_key, value, b))
        return next_tensordict

    forward = _call

    def _reset(self, tensordict: TensorDictBase, tensordict_reset: TensorDictBase) -> TensorDictBase:
        return self._call(tensordict_reset)

    def transform_observation_spec(self, observation_spec: Composite) -> Composite:
        batch = observation_spec.shape
        for in_key, out_key in zip(self.in_keys, self.out_keys):
            spec = observation_spec[in_key]
            shape = tuple(spec.shape[len(batch):-1])
            self.shapes[in_key] = shape
            observation_spec[out_key] = Unbounded(shape=(*batch, 2 * math.prod(shape)), dtype=self.dtype,
                                                  device=spec.device)
        return observation_spec

    def inv(self, tensordict: TensorDictBase) -> TensorDictBase:
        """Features -> real views [B, *shape, 2] (in the original keys' dtype of the features)."""
        out = tensordict.clone(recurse=False)
        for in_key, out_key in zip(self.in_keys, self.out_keys):
            feats = tensordict.get(out_key, None)
            if feats is not None:
                out.set(in_key, features_to_real_view(feats, self.shapes[in_key], self.layout))
        return out

    def to_complex(self, tensordict: TensorDictBase, key: NestedKey) -> torch.Tensor:
        key = key if isinstance(key, tuple) else (key,)
        out_key = self.out_keys[self.in_keys.index(key)]
        view = features_to_real_view(tensordict.get(out_key), self.shapes[key], self.layout)
        return torch.view_as_complex(view.contiguous())


class FlatObservation(Transform):
    """Fused ``ComplexSplit -> CatTensors -> ObservationNorm``: one write of ``observation`` per step.

    Equal (to float rounding, tested) to ``Compose(ComplexSplit(keys), CatTensors(..., "observation"),
    ObservationNorm(loc, scale, standard_normal=True))``, but whitening is ``x * (1/scale) - loc/scale``
    (one ``addcmul``) and the whitened features of every key are cached while the env hands out the same,
    unmodified tensor: with ``channel_process=static`` the channel part (H_2 alone is 128 x 128) is split and
    whitened once per reset and a step only re-whitens F^(t-1), Phi^(t-1) and concatenates. The cache holds
    references to the source tensors, so an equal ``data_ptr`` can never be a recycled allocation.

    Args:
        in_keys: real views [B, *shape, 2], in observation order.
        layout, dtype: as :class:`ComplexSplit`.
        loc, scale: [D_s] whitening statistics, or None for no whitening.
    """

    def __init__(self, in_keys: Sequence[NestedKey], *, layout: str = "blocks", dtype: torch.dtype = torch.float32,
                 loc: torch.Tensor | None = None, scale: torch.Tensor | None = None, out_key: str = "observation"):
        in_keys = [k if isinstance(k, tuple) else (k,) for k in in_keys]
        super().__init__(in_keys=in_keys, out_keys=[out_key])
        self.layout, self.dtype = layout, dtype
        self.whiten = loc is not None
        if self.whiten:
            self.register_buffer("mul", (1.0 / scale).to(dtype))
            self.register_buffer("add", (-loc / scale).to(dtype))
        self.widths: list[int] = []
        self._cache: dict = {}

    def _features(self, td: TensorDictBase) -> torch.Tensor:
        b, pieces, offset = td.batch_dims, [], 0
        for i, key in enumerate(self.in_keys):
            value = td.get(key)
            width = 2 * math.prod(value.shape[b:-1])
            sig = (value.data_ptr(), value._version, tuple(value.shape))
            hit = self._cache.get(key)
            if hit is not None and hit[0] == sig:
                piece = hit[2]
            else:
                piece = real_view_to_features(value, value.ndim - b - 1, self.layout).to(self.dtype)
                if self.whiten:
                    piece = torch.addcmul(self.add[offset:offset + width], piece, self.mul[offset:offset + width])
                self._cache[key] = (sig, value, piece)
            pieces.append(piece)
            offset += width
        return torch.cat(pieces, -1)

    def _call(self, next_tensordict: TensorDictBase) -> TensorDictBase:
        return next_tensordict.set(self.out_keys[0], self._features(next_tensordict))

    forward = _call

    def _reset(self, tensordict: TensorDictBase, tensordict_reset: TensorDictBase) -> TensorDictBase:
        return self._call(tensordict_reset)

    def transform_observation_spec(self, observation_spec: Composite) -> Composite:
        batch = observation_spec.shape
        self.widths = [2 * math.prod(observation_spec[k].shape[len(batch):-1]) for k in self.in_keys]
        if self.whiten and self.mul.shape[-1] != sum(self.widths):
            raise ValueError(f"FlatObservation: loc/scale have {self.mul.shape[-1]} entries, the observation has "
                             f"{sum(self.widths)} (stale env.norm_stats_path?)")
        observation_spec[self.out_keys[0]] = Unbounded(shape=(*batch, sum(self.widths)), dtype=self.dtype,
                                                      device=observation_spec.device)
        return observation_spec


class DropState(ExcludeTransform):
    """``ExcludeTransform`` of whole sub-tensordicts (``"channels"``, ...): the raw structured state."""

    def transform_output_spec(self, output_spec: Composite) -> Composite:
        obs = output_spec["full_observation_spec"]
        for key in self.excluded_keys:
            if key in obs.keys():
                del obs[key]
        return output_spec


def _base_stack(env, cfg: EnvConfig) -> list[Transform]:
    keys = feature_keys(env)
    split = ComplexSplit(keys, layout=cfg.layout, dtype=getattr(torch, cfg.dtype))
    cat = CatTensors(in_keys=list(split.out_keys), out_key="observation", del_keys=True, sort=False)
    return [split, cat]


@torch.no_grad()
def estimate_observation_stats(env, cfg: EnvConfig, seed: int, steps: int = 1) -> dict[str, torch.Tensor]:
    """Per-feature loc/scale of the flat observation over a seeded batch ``env`` (reset + ``steps`` uniform
    random actions, so the prev-action features cover the init and the exploratory distributions).

    Returns ``{"loc": [D_s], "scale": [D_s]}``; scale is floored at 1e-6 x its median (constant features).
    """
    tenv = TransformedEnv(env, Compose(*_base_stack(env, cfg)))
    tenv.set_seed(seed)
    gen = torch.Generator(device=env.device).manual_seed(seed + 1)
    td = tenv.reset()
    obs = [td["observation"]]
    for _ in range(steps):
        a = 2 * torch.rand(env.action_spec.shape, generator=gen, device=env.device) - 1
        td = tenv.step(td.set("action", a.to(env.action_spec.dtype)))
        obs.append(td["next", "observation"])
        td = td["next"]
    x = torch.cat(obs).double()
    loc, scale = x.mean(0), x.std(0)
    scale = torch.maximum(scale, 1e-6 * scale.median().clamp_min(1e-30))
    dtype = getattr(torch, cfg.dtype)
    return {"loc": loc.to(dtype), "scale": scale.to(dtype)}


def build_transforms(env, cfg: EnvConfig, stats: dict[str, torch.Tensor] | None = None) -> Compose:
    """The full stack for ``env`` (a :class:`RISEnv`); ``stats`` is required for ``observation_norm``.

    ``cfg.fused_features`` selects :class:`FlatObservation` (default, fast) or the reference
    ``ComplexSplit -> CatTensors -> ObservationNorm`` stack (same output).
    """
    dtype = getattr(torch, cfg.dtype)
    if cfg.normalization == "observation_norm" and stats is None:
        raise ValueError("env.normalization=observation_norm: loc/scale statistics are required")
    norm = cfg.normalization == "observation_norm"
    if cfg.fused_features:
        stack: list[Transform] = [FlatObservation(
            feature_keys(env), layout=cfg.layout, dtype=dtype,
            loc=stats["loc"].to(env.device) if norm else None, scale=stats["scale"].to(env.device) if norm else None)]
    else:
        stack = _base_stack(env, cfg)
        if norm:
            stack.append(ObservationNorm(loc=stats["loc"].to(env.device), scale=stats["scale"].to(env.device),
                                         in_keys=["observation"], standard_normal=True))
    if cfg.normalization == "vecnorm":
        stack.append(VecNormV2(in_keys=["observation"], decay=cfg.vecnorm_decay, reduce_batch_dims=True))
    drop = [] if cfg.fused_features else ["features"]
    if not cfg.keep_state:
        drop += [k for k in RAW_KEYS if k in env.observation_spec.keys()]
    if drop:
        stack.append(DropState(*drop))
    return Compose(*stack)


def load_or_estimate_stats(make_stats_env, cfg: EnvConfig, seed: int) -> dict[str, torch.Tensor]:
    """Read ``cfg.norm_stats_path`` if it exists, else estimate (and write it when a path is given).

    The file is written only into a directory that exists: no directory is created (``/nonexistent/x.pt`` made
    ``/nonexistent`` at the file system root); a path whose directory is missing, or that is a directory, is a
    ValueError naming ``env.norm_stats_path``, raised before the estimate."""
    path = cfg.norm_stats_path
    problem = norm_stats_path_problem(path)
    if problem:
        raise ValueError(f"env.norm_stats_path: {problem}, got {path!r}")
    if path and os.path.exists(path):
        stats = torch.load(path, map_location="cpu")
        return {"loc": stats["loc"], "scale": stats["scale"]}
    stats = estimate_observation_stats(make_stats_env(), cfg, seed)
    if path:
        torch.save({k: v.cpu() for k, v in stats.items()}, path)
    return stats


def norm_stats_path_problem(path: str | None) -> str | None:
    """Why ``env.norm_stats_path`` cannot be used (None: it can, or it is unset): a directory, or a new file
    in a directory that does not exist (never created: files are written only where the user made room)."""
    if not path:
        return None
    if os.path.isdir(path):
        return "is a directory; give a .pt file"
    if not os.path.exists(path):
        parent = os.path.dirname(os.path.abspath(path))
        if not os.path.isdir(parent):
            return (f"the directory {parent!r} does not exist (the statistics are written only into an existing "
                    "directory: create it, or pick a path in one)")
    return None
