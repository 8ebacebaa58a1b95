"""Actors and critics (Fig. 2b of the paper).

- ``PixelActor``: CNN on the uint8 RGB image + MLP on the robot low-dim ``observation`` -> tanh action, plus a
  detection head that predicts object, gripper and target positions (9 numbers, metres) from the image features.
- ``StateActor``: MLP on the full low-dim ``state`` -> tanh action (the state-based baselines).
- ``TwinCritic``: K critics (K = 2 twin, 1 plain) on (``state``, action), evaluated together: the first layer
  is one matmul with the K weight matrices side by side, the others one batched matmul (``baddbmm``), so two
  critics cost about one bigger one instead of two Python-level passes.

Every actor maps a dict of input tensors (keys in ``input_keys``) to ``(action (B, A) in [-1, 1], detection
(B, 9) or None)``.

- ``RunningNorm``: the low-dim inputs are standardised before any network sees them,
  z = clip((x - mean) / std, -5, 5), with mean and std of every observation stored so far (as in the HER code).
  The raw state mixes joint angles (about 1 rad), positions (0.4-0.7 m) and the finger opening (0-0.05 m); without
  it an MLP cannot resolve the centimetres that decide a grasp, and behaviour cloning on 100 demos reached 0 %.
"""

from __future__ import annotations

import math

import torch
from torch import Tensor, nn
from torch.nn import functional as F

DETECTION_DIM = 9
"""Detection head outputs: object_pos (3), gripper_pos (3), target_pos (3), in that order."""


def mlp(in_dim: int, hidden: tuple[int, ...], out_dim: int) -> nn.Sequential:
    """Linear-ReLU stack: in_dim -> hidden[0] -> ... -> out_dim (no activation after the last layer)."""
    layers: list[nn.Module] = []
    for width in hidden:
        layers += [nn.Linear(in_dim, width), nn.ReLU()]
        in_dim = width
    layers.append(nn.Linear(in_dim, out_dim))
    return nn.Sequential(*layers)


def _small_last_layer(layer: nn.Linear, scale: float = 3e-3) -> None:
    """DDPG's initialisation of the output layer: U(-scale, scale), so initial outputs are near 0."""
    nn.init.uniform_(layer.weight, -scale, scale)
    nn.init.uniform_(layer.bias, -scale, scale)


class RunningNorm(nn.Module):
    """z = clip((x - mean) / std, -clip, clip), with mean and std over every vector passed to ``update``.

    Sums are float64 buffers (they travel in ``state_dict``, so a resumed run normalises identically);
    std is floored at ``min_std`` so a feature that never varies (a goal height on the table) stays finite.
    Before the first ``update`` it is the identity (mean 0, std 1).
    """

    def __init__(self, dim: int, clip: float = 5.0, min_std: float = 1e-2) -> None:
        super().__init__()
        self.clip, self.min_std = clip, min_std
        self.register_buffer("count", torch.zeros((), dtype=torch.float64))
        self.register_buffer("total", torch.zeros(dim, dtype=torch.float64))
        self.register_buffer("total_sq", torch.zeros(dim, dtype=torch.float64))
        self.register_buffer("mean", torch.zeros(dim))
        self.register_buffer("std", torch.ones(dim))

    @torch.no_grad()
    def update(self, x: Tensor) -> None:
        """Add the rows of x (N, dim) to the statistics."""
        x = x.detach().double().reshape(-1, self.total.shape[0])
        self.count += x.shape[0]
        self.total += x.sum(dim=0)
        self.total_sq += x.pow(2).sum(dim=0)
        mean = self.total / self.count
        var = (self.total_sq / self.count - mean.pow(2)).clamp(min=0.0)
        self.mean.copy_(mean.float())
        self.std.copy_(var.sqrt().clamp(min=self.min_std).float())

    def forward(self, x: Tensor) -> Tensor:
        return ((x - self.mean) / self.std).clamp(-self.clip, self.clip)


class StateActor(nn.Module):
    """pi(state): (B, S) float32 -> (B, A) in [-1, 1]."""

    input_keys = ("state",)

    def __init__(self, state_dim: int, action_dim: int, hidden: tuple[int, ...] = (256, 256, 256)) -> None:
        super().__init__()
        self.net = mlp(state_dim, hidden, action_dim)
        _small_last_layer(self.net[-1])

    def forward(self, inputs: dict[str, Tensor]) -> tuple[Tensor, Tensor | None]:
        return torch.tanh(self.net(inputs["state"])), None


class PixelActor(nn.Module):
    """pi(image, low-dim numbers) -> (action (B, A) in [-1, 1], detection (B, 9) metres).

    ``image``: (B, H, W, 3) uint8 (scaled to [0, 1] inside); the numbers: the inputs named ``low_keys`` (each
    (B, d) float32, joined in that order before their dense layer of ``obs_hidden`` units): ``("state",)`` for the
    full low-dim state, ``("observation",)`` for the robot's own numbers, ``("observation", "desired_goal")`` with
    the goal as numbers, which hindsight relabelling can rewrite (the goal marker in the image it cannot); their
    total width is ``low_dim``. In place of ``image`` the inputs may hold ``features`` (B, ``image_dense``): the
    encoder's output, stored by a run whose encoder is frozen (``AgentConfig.encoder``).
    Convs: ``conv_layers`` x (3x3, stride 2, padding 1, ``conv_filters`` filters, ReLU), then a dense layer of
    ``image_dense`` units (ReLU). The detection head reads those image features only, so the detection loss
    shapes the CNN (the paper's auxiliary task). ``bf16_encoder``: the convs under bf16 autocast (about half the
    time of a pixel update on CPUs with AMX / AVX512-bf16), everything after them in float32.
    """

    def __init__(
        self,
        image_size: int,
        low_dim: int,
        action_dim: int,
        *,
        low_keys: tuple[str, ...] = ("observation",),
        conv_layers: int = 4,
        conv_filters: int = 32,
        image_dense: int = 256,
        obs_hidden: int = 64,
        hidden: tuple[int, ...] = (256, 256),
        bf16_encoder: bool = False,
    ) -> None:
        super().__init__()
        self.low_keys = tuple(low_keys)
        self.bf16_encoder = bf16_encoder
        self.input_keys = ("image", *self.low_keys)
        convs: list[nn.Module] = []
        channels, side = 3, image_size
        for _ in range(conv_layers):
            # in place: the conv's output is not needed again (its backward needs only its input), so the ReLU
            # writes over it instead of allocating another activation of 16 MB (128 frames at 64 px)
            convs += [nn.Conv2d(channels, conv_filters, 3, stride=2, padding=1), nn.ReLU(inplace=True)]
            channels, side = conv_filters, math.ceil(side / 2)
        self.convs = nn.Sequential(*convs, nn.Flatten())
        self.image_fc = nn.Linear(conv_filters * side * side, image_dense)
        self.obs_fc = nn.Linear(low_dim, obs_hidden)
        self.head = mlp(image_dense + obs_hidden, hidden, action_dim)
        self.detection = nn.Linear(image_dense, DETECTION_DIM)
        _small_last_layer(self.head[-1])

    def encoder_parameters(self) -> list[nn.Parameter]:
        """The encoder's parameters (convs and the image dense layer): what ``encode`` uses."""
        return [*self.convs.parameters(), *self.image_fc.parameters()]

    def encode(self, image: Tensor) -> Tensor:
        """Image features (B, image_dense) from uint8 images (B, H, W, 3); the convs run under bf16 autocast when
        ``bf16_encoder`` (their output is cast back to float32 before the dense layer)."""
        x = image.permute(0, 3, 1, 2).float().div_(255.0)  # (B, 3, H, W)
        if self.bf16_encoder:
            with torch.autocast("cpu", dtype=torch.bfloat16):
                x = self.convs(x)
            x = x.float()
        else:
            x = self.convs(x)
        return F.relu(self.image_fc(x))

    def detect(self, image: Tensor) -> Tensor:
        """The detection head alone: predicted object, gripper and target positions (B, 9), metres."""
        return self.detection(self.encode(image))

    def forward(self, inputs: dict[str, Tensor]) -> tuple[Tensor, Tensor]:
        features = inputs["features"] if "features" in inputs else self.encode(inputs["image"])  # (B, image_dense)
        low = torch.cat([inputs[k] for k in self.low_keys], dim=-1) if len(self.low_keys) > 1 \
            else inputs[self.low_keys[0]]
        low_dim = F.relu(self.obs_fc(low))  # (B, obs_hidden)
        action = torch.tanh(self.head(torch.cat([features, low_dim], dim=-1)))
        return action, self.detection(features)


class TwinCritic(nn.Module):
    """K independent critics Q_k(state, action), evaluated in one batched pass.

    forward: state (B, S), action (B, A) -> (K, B). Layer l of critic k has weight ``weights[l][k]``
    of shape (in, out); each critic is initialised like ``nn.Linear`` (output layer U(-3e-3, 3e-3)).
    """

    def __init__(self, state_dim: int, action_dim: int, hidden: tuple[int, ...] = (256,) * 4, n_critics: int = 2):
        super().__init__()
        self.n_critics = n_critics
        dims = [state_dim + action_dim, *hidden, 1]
        self.weights = nn.ParameterList()
        self.biases = nn.ParameterList()
        for layer, (d_in, d_out) in enumerate(zip(dims[:-1], dims[1:])):
            bound = 1.0 / math.sqrt(d_in) if layer < len(dims) - 2 else 3e-3
            self.weights.append(nn.Parameter(torch.empty(n_critics, d_in, d_out).uniform_(-bound, bound)))
            self.biases.append(nn.Parameter(torch.empty(n_critics, 1, d_out).uniform_(-bound, bound)))

    def forward(self, state: Tensor, action: Tensor) -> Tensor:
        return self._forward(state, action)[0]

    def _forward(self, state: Tensor, action: Tensor) -> tuple[Tensor, list[Tensor]]:
        """(Q (K, B), the pre-activations (K, B, H_l) of every hidden layer)."""
        x = torch.cat([state, action], dim=-1)  # (B, S + A), shared by all critics
        k, d_in, d_out = self.weights[0].shape
        w0 = self.weights[0].permute(1, 0, 2).reshape(d_in, k * d_out)  # critics side by side: one matmul
        h = (x @ w0).view(-1, k, d_out).transpose(0, 1) + self.biases[0]  # (K, B, H0)
        hidden = [h]
        for w, b in zip(self.weights[1:], self.biases[1:]):
            h = torch.baddbmm(b, F.relu(h), w)  # (K, B, H_l)
            hidden.append(h)
        return h.squeeze(-1), hidden[:-1]

    def forward_with_action_grad(self, state: Tensor, action: Tensor) -> tuple[Tensor, Tensor]:
        """Q (K, B) as ``forward``, and grad_a Q1(s, a) (B, A) (no graph), for the priorities' |grad_a Q|^2 term.

        The gradient is back-propagated by hand through critic 1 only, reusing the forward pass's ReLU masks:
        one (B, H) x (H, H) matmul per layer, instead of an autograd pass through all K stacked critics.
        """
        q, hidden = self._forward(state, action)
        with torch.no_grad():
            g = self.weights[-1][0, :, 0].expand(q.shape[1], -1)  # dQ1 / dh_{L-2}: (B, H)
            for pre, w in zip(reversed(hidden), reversed(list(self.weights)[:-1])):
                g = (g * (pre[0] > 0)) @ w[0].T  # through the ReLU and layer l of critic 1
        return q, g[:, state.shape[-1]:]

    def q1(self, state: Tensor, action: Tensor) -> Tensor:
        """Critic 1 alone, (B, S), (B, A) -> (B,): what the actor loss and the Q-filter use (half the work)."""
        h = torch.cat([state, action], dim=-1)
        last = len(self.weights) - 1
        for i, (w, b) in enumerate(zip(self.weights, self.biases)):
            h = torch.addmm(b[0], h, w[0])
            if i < last:
                h = F.relu(h)
        return h.squeeze(-1)

    def weight_matrices(self) -> list[Tensor]:
        """The weight tensors (no biases): what the critic's L2 weight decay acts on."""
        return list(self.weights)

    @torch.no_grad()
    def weight_norm_sq(self) -> float:
        """sum ||W||^2 over the weight tensors (the L2 term's value, for the logs; no gradient)."""
        return float(sum(torch.linalg.vector_norm(w).pow(2) for w in self.weights))


COMPILED_METHODS = ("forward", "forward_with_action_grad", "q1", "detect")
"""The methods of the networks that an update calls (the critic's ``q1`` and ``forward_with_action_grad`` are not
its ``forward``, so compiling the module alone would leave them eager)."""


def compile_methods(module: nn.Module) -> nn.Module:
    """Replace each of ``module``'s ``COMPILED_METHODS`` by its ``torch.compile``d version, in place: the module,
    its parameters (so the optimisers) and its ``state_dict`` keys stay what they were."""
    for name in COMPILED_METHODS:
        if hasattr(module, name):
            setattr(module, name, torch.compile(getattr(module, name), dynamic=False))
    return module


__all__ = ["COMPILED_METHODS", "DETECTION_DIM", "PixelActor", "RunningNorm", "StateActor", "TwinCritic",
           "compile_methods", "mlp"]
