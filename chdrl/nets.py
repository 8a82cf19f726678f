"""Networks. The paper's "what to transfer" is the mean policy mu_phi(s) (Section 4, CE).

Every agent holds a :class:`MeanPolicy` with identical structure, so it can move between them:

* SAC actor = mu_phi + a state-dependent log-std head on mu_phi's trunk, tanh-squashed Gaussian;
* PPO actor = mu_phi + a state-independent log-std parameter, tanh-squashed Gaussian;
* a CEM member = the deterministic ``squash(mu_phi(s))``.

All three agents therefore act deterministically as ``squash(mu_phi(s))``: moving mu_phi moves
the deterministic policy exactly, while the exploration noise (log-std) stays with the receiver.
"""

from __future__ import annotations

import contextlib
import contextvars

import torch
from tensordict.nn import TensorDictModule
from torch import nn
from torch.distributions.utils import _sum_rightmost
from torchrl.modules import MLP, ProbabilisticActor, TanhNormal, ValueOperator
from torchrl.modules.tensordict_module.probabilistic import SafeProbabilisticModule

from chdrl.core import compat as _compat  # noqa: F401  (upstream work-arounds for these modules' forwards)

ACTIVATIONS = {"relu": nn.ReLU, "tanh": nn.Tanh, "elu": nn.ELU}


@torch.no_grad()
def load_vector(vector: torch.Tensor, module: nn.Module) -> nn.Module:
    """Copy a flat parameter vector (``parameters_to_vector``'s order) into ``module``'s own parameters.

    Not ``torch.nn.utils.vector_to_parameters``: that makes each parameter a view into ``vector``, so the
    parameters' memory alignment follows the vector's offset (a population row's) and MKL's float kernels
    on AMD EPYC round differently at different alignments. A CEM member then acted differently played
    from its row than from a copy on a Ray worker (``tests/test_worker.py``); a module's own,
    aligned parameters make a member's episode the same wherever it is played.
    """
    offset = 0
    for param in module.parameters():
        n = param.numel()
        param.copy_(vector[offset : offset + n].view_as(param))
        offset += n
    if offset != vector.numel():
        raise ValueError(f"a flat vector of {vector.numel()} values for a module of {offset} parameters")
    return module


# network.bias_init: zero - every Linear layer of an MLP (actor trunks, V and Q critics) starts with zero bias,
# as the reference's MLP does (its _core.py: nn.init.zeros_(bias)); the mean and log-std heads keep PyTorch's
# default. Set around an agent's construction (:func:`bias_init`), so its target networks copy the zeros.
_ZERO_BIAS: contextvars.ContextVar[bool] = contextvars.ContextVar("chdrl_zero_bias", default=False)


@contextlib.contextmanager
def bias_init(kind: str):
    """The networks built inside start with PyTorch's default biases (``"default"``) or zero MLP biases
    (``"zero"``); the weights are drawn the same either way, so the random streams after it are too."""
    if kind not in ("default", "zero"):
        raise ValueError(f"bias_init must be 'default' or 'zero', got {kind!r}")
    token = _ZERO_BIAS.set(kind == "zero")
    try:
        yield
    finally:
        _ZERO_BIAS.reset(token)


def mlp(in_dim: int, out_dim: int, hidden: list[int], activation: str, activate_last: bool = False) -> MLP:
    net = MLP(
        in_features=in_dim,
        out_features=out_dim,
        num_cells=list(hidden),
        activation_class=ACTIVATIONS[activation],
        activate_last_layer=activate_last,
    )
    if _ZERO_BIAS.get():
        with torch.no_grad():
            for layer in net.modules():
                if isinstance(layer, nn.Linear) and layer.bias is not None:
                    layer.bias.zero_()
    return net


class MeanPolicy(nn.Module):
    """mu_phi(s): an MLP trunk and a linear mean head (pre-squash action mean)."""

    def __init__(self, obs_dim: int, act_dim: int, hidden: list[int], activation: str = "relu"):
        super().__init__()
        self.trunk = mlp(obs_dim, hidden[-1], hidden[:-1], activation, activate_last=True)
        self.mean = nn.Linear(hidden[-1], act_dim)

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        return self.mean(self.trunk(obs))


class SACActorNet(nn.Module):
    """mu_phi plus a state-dependent log-std head on its trunk.

    ``bound="tanh"`` (the reference): log-std = min + (max - min) (tanh(x) + 1) / 2, smooth, with a gradient
    everywhere; ``"clamp"``: a hard clip into [min, max] (no gradient outside it).
    """

    def __init__(
        self,
        mu_phi: MeanPolicy,
        act_dim: int,
        log_std_min: float = -20.0,
        log_std_max: float = 2.0,
        bound: str = "tanh",
    ):
        super().__init__()
        if bound not in ("tanh", "clamp"):
            raise ValueError(f"log-std bound must be 'tanh' or 'clamp', got {bound!r}")
        self.mu_phi = mu_phi
        self.log_std = nn.Linear(mu_phi.mean.in_features, act_dim)
        self.log_std_min, self.log_std_max = log_std_min, log_std_max
        self.tanh_bound = bound == "tanh"

    def forward(self, obs):
        h = self.mu_phi.trunk(obs)
        x = self.log_std(h)
        if self.tanh_bound:
            log_std = self.log_std_min + 0.5 * (self.log_std_max - self.log_std_min) * (torch.tanh(x) + 1)
        else:
            log_std = x.clamp(self.log_std_min, self.log_std_max)
        return self.mu_phi.mean(h), log_std.exp()


class PPOActorNet(nn.Module):
    def __init__(self, mu_phi: MeanPolicy, act_dim: int, log_std_init: float = -0.5):
        super().__init__()
        self.mu_phi = mu_phi
        self.log_std = nn.Parameter(torch.full((act_dim,), float(log_std_init)))

    def forward(self, obs):
        loc = self.mu_phi(obs)
        return loc, self.log_std.exp().expand_as(loc)


def squash(mu: torch.Tensor, low: torch.Tensor, high: torch.Tensor) -> torch.Tensor:
    """Same map as TanhNormal's deterministic sample: tanh, then affine onto [low, high]."""
    return (high + low) / 2 + (high - low) / 2 * torch.tanh(mu)


def tanh_gaussian_actor(net: nn.Module, action_spec) -> ProbabilisticActor:
    module = TensorDictModule(net, in_keys=["observation"], out_keys=["loc", "scale"])
    return ProbabilisticActor(
        module,
        in_keys=["loc", "scale"],
        spec=action_spec,
        distribution_class=TanhNormal,
        distribution_kwargs={"low": action_spec.space.low, "high": action_spec.space.high, "tanh_loc": False},
        return_log_prob=True,
    )


# --- TorchRL gap, worked around here only: the log-probability of a saturated tanh action -------------------
# The collector scores each draw exactly (SafeProbabilisticModule: TanhNormal.rsample_and_log_prob, from the
# pre-tanh value u), but a loss re-scores the stored action with TanhNormal.log_prob(action), which recovers u
# as atanh(action). Once tanh saturates in float32 (|u| > ~8.7) the action rounds to the bound and that inverse
# returns ~8-9 whatever u was: the score is off by up to thousands of nats (TorchRL's own
# rsample_and_log_prob docstring warns of it). Seen here: PPO receiving TD3's policy measured a first-pass
# KL of ~86 and its early stop never took a step; A2C's policy gradient on such actions grew mu_phi(s) to ~1e3.
# The on-policy actor therefore also stores u (``PRE_TANH_KEY``), and a loss scores the stored actions from it
# wherever TorchRL's re-score disagrees with that exact score; everywhere else the score is TorchRL's, bit for bit.
PRE_TANH_KEY = "action_pre_tanh"
_SCORE_TOLERANCE = 1e-4  # nats: TorchRL's re-score and the exact one disagree by more where the inverse is off


class PreTanhScoredNormal(TanhNormal):
    """TanhNormal that keeps its last reparameterised draw's pre-tanh value, and that scores a batch of stored
    actions from their stored pre-tanh values (``remember``) wherever inverting the action is off."""

    last_pre_tanh: torch.Tensor | None = None
    _pre_tanh: torch.Tensor | None = None
    _action: torch.Tensor | None = None

    def rsample_and_log_prob(self, sample_shape=()):
        # TanhNormal.rsample_and_log_prob, step for step (the same draw and score), keeping the pre-tanh value
        preimage = self.base_dist.rsample(torch.Size(sample_shape))
        transform = self.transforms[0]
        sample = transform(preimage)
        log_prob = self.base_dist.log_prob(preimage) - _sum_rightmost(
            transform.log_abs_det_jacobian(preimage, sample), len(self.event_shape)
        )
        self.last_pre_tanh = preimage
        return sample, log_prob

    def remember(self, pre_tanh: torch.Tensor, action: torch.Tensor) -> None:
        self._pre_tanh, self._action = pre_tanh, action

    def log_prob(self, value: torch.Tensor) -> torch.Tensor:
        log_prob = super().log_prob(value)
        u, action = self._pre_tanh, self._action
        if u is None or value.shape != action.shape or not (value is action or torch.equal(value, action)):
            return log_prob  # not the stored actions (e.g. a fresh draw for an entropy estimate)
        exact = self.base_dist.log_prob(u) - _sum_rightmost(
            self.transforms[0].log_abs_det_jacobian(u, value), len(self.event_shape)
        )
        off = (exact - log_prob).detach().abs() > _SCORE_TOLERANCE
        return torch.where(off, exact, log_prob) if bool(off.any()) else log_prob


class _PreTanhProbabilisticModule(SafeProbabilisticModule):
    """The actor's sampling module: SafeProbabilisticModule, keeping its last random draw's pre-tanh value, and
    handing stored ones back to the distribution when a loss rebuilds it from a rollout."""

    last_pre_tanh: torch.Tensor | None = None
    stored: tuple[torch.Tensor, torch.Tensor] | None = None  # (pre-tanh draws, actions) of the rollout being scored
    _last_dist: PreTanhScoredNormal | None = None  # the distribution of the call in progress

    def get_dist(self, tensordict):
        dist = super().get_dist(tensordict)
        pre_tanh, action = tensordict.get(PRE_TANH_KEY, None), tensordict.get("action", None)
        if (pre_tanh is None or action is None) and self.stored is not None:
            pre_tanh, action = self.stored  # (A2CLoss builds the distribution from the observations alone)
        if pre_tanh is not None and action is not None and pre_tanh.shape[:-1] == tensordict.batch_size:
            dist.remember(pre_tanh, action)
        self._last_dist = dist
        return dist

    def forward(self, tensordict, tensordict_out=None, _requires_sample=True):
        self._last_dist = None
        out = super().forward(tensordict, tensordict_out, _requires_sample=_requires_sample)
        self.last_pre_tanh = getattr(self._last_dist, "last_pre_tanh", None)  # None: no random draw
        self._last_dist = None
        return out


class OnPolicyActor(ProbabilisticActor):
    """``tanh_gaussian_actor`` whose random steps also write their pre-tanh draw (``PRE_TANH_KEY``), and whose
    distribution re-scores stored actions from it (above)."""

    @contextlib.contextmanager
    def scoring(self, rollout):
        """Within: a distribution built from ``rollout``'s observations alone still re-scores its stored actions
        from their draws. TorchRL's A2CLoss hands ``get_dist`` only the actor's in_keys; ClipPPOLoss needs none."""
        sampler = self.module[-1]
        sampler.stored = (rollout.get(PRE_TANH_KEY, None), rollout.get("action", None))
        if sampler.stored[0] is None:
            sampler.stored = None
        try:
            yield
        finally:
            sampler.stored = None

    def forward(self, tensordict, tensordict_out=None, **kwargs):
        sampler = self.module[-1]
        sampler.last_pre_tanh = None
        out = super().forward(tensordict, tensordict_out, **kwargs)
        # a deterministic action is tanh(loc): its pre-tanh value is loc. Always writing the key matters: a
        # collector fixes its output keys from a first (deterministic) call
        pre_tanh = sampler.last_pre_tanh if sampler.last_pre_tanh is not None else out.get("loc", None)
        if pre_tanh is not None:
            out.set(PRE_TANH_KEY, pre_tanh)
        sampler.last_pre_tanh = None
        return out


def on_policy_actor(net: nn.Module, action_spec) -> OnPolicyActor:
    actor = OnPolicyActor(
        TensorDictModule(net, in_keys=["observation"], out_keys=["loc", "scale"]),
        in_keys=["loc", "scale"],
        spec=action_spec,
        distribution_class=PreTanhScoredNormal,
        distribution_kwargs={"low": action_spec.space.low, "high": action_spec.space.high, "tanh_loc": False},
        return_log_prob=True,
    )
    sampler = actor.module[-1]
    assert type(sampler) is SafeProbabilisticModule, type(sampler)
    sampler.__class__ = _PreTanhProbabilisticModule  # methods only: the module ProbabilisticActor built, as built
    return actor


class TanhGaussianSampler(nn.Module):
    """An exploring action ``a ~ TanhNormal(net(s))``: the same draw as ``tanh_gaussian_actor`` makes in a
    collector (``ExplorationType.RANDOM``: base-Normal ``sample``, then the tanh-affine map), without the
    log-probability or the ProbabilisticActor's TensorDict bookkeeping (SAC's replay does not use them).
    """

    def __init__(self, net: nn.Module, action_spec):
        super().__init__()
        self.net = net
        self.register_buffer("low", action_spec.space.low.clone())
        self.register_buffer("high", action_spec.space.high.clone())

    def forward(self, obs):
        loc, scale = self.net(obs)
        if not bool(torch.isfinite(loc + scale).all()):  # (scale > 0: the sum is finite iff both are)
            from chdrl.core.safety import NonFiniteError

            raise NonFiniteError(None, "action (policy mean or std)")
        dist = TanhNormal(loc, scale, low=self.low, high=self.high, tanh_loc=False)
        with torch.no_grad():
            return dist.transforms[0](dist.base_dist.sample())


def sampling_actor(net: nn.Module, action_spec) -> TensorDictModule:
    return TensorDictModule(TanhGaussianSampler(net, action_spec), in_keys=["observation"], out_keys=["action"])


ACTION_MAPS = ("squash", "clip")


class DeterministicPolicy(nn.Module):
    """``squash(mu_phi(s))`` as a TensorDict policy (a CEM member, or any agent's evaluation policy).

    ``action_map="clip"``: ``clip(tanh(mu_phi(s)), low, high)`` instead, the reference's CEM actor (its
    _core.py); the two differ only where the action box is not [-1, 1] (Humanoid's is [-0.4, 0.4])."""

    def __init__(self, mu_phi: MeanPolicy, action_spec, action_map: str = "squash"):
        super().__init__()
        if action_map not in ACTION_MAPS:
            raise ValueError(f"action_map must be one of {', '.join(ACTION_MAPS)}, got {action_map!r}")
        self.mu_phi = mu_phi
        self.clip = action_map == "clip"
        self.register_buffer("low", action_spec.space.low.clone())
        self.register_buffer("high", action_spec.space.high.clone())

    def forward(self, obs):
        if self.clip:
            return torch.maximum(torch.minimum(torch.tanh(self.mu_phi(obs)), self.high), self.low)
        return squash(self.mu_phi(obs), self.low, self.high)


def deterministic_actor(mu_phi: MeanPolicy, action_spec, action_map: str = "squash") -> TensorDictModule:
    return TensorDictModule(
        DeterministicPolicy(mu_phi, action_spec, action_map), in_keys=["observation"], out_keys=["action"]
    )


def state_value(obs_dim: int, hidden: list[int], activation: str) -> ValueOperator:
    return ValueOperator(mlp(obs_dim, 1, hidden, activation), in_keys=["observation"], out_keys=["state_value"])


def action_value(obs_dim: int, act_dim: int, hidden: list[int], activation: str) -> ValueOperator:
    return ValueOperator(
        mlp(obs_dim + act_dim, 1, hidden, activation),
        in_keys=["observation", "action"],
        out_keys=["state_action_value"],
    )
