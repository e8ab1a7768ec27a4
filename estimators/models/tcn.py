"""The causal dilated TCN of :class:`~estimators.models.neural_residual.NeuralResidualEstimator` and its
training loss (the band-passed residual error, the quantity P2 scores)."""

from __future__ import annotations

import torch
from torch import nn

__all__ = ["ResidualTCN", "band_loss"]


class ResidualTCN(nn.Module):
    """Causal dilated TCN: 1×1 input layer, ``n_layers`` residual blocks ``h += tanh(conv_d(h))`` with dilation
    ``kernel_size**i``, 1×1 output layer initialised at zero."""

    def __init__(self, n_features: int, channels: int, n_layers: int, kernel_size: int) -> None:
        super().__init__()
        self.kernel_size = kernel_size
        self.dilations = [kernel_size**i for i in range(n_layers)]
        self.inp = nn.Conv1d(n_features, channels, 1)
        self.convs = nn.ModuleList(
            nn.Conv1d(channels, channels, kernel_size, dilation=d) for d in self.dilations
        )
        self.out = nn.Conv1d(channels, 1, 1)
        nn.init.zeros_(self.out.weight)
        nn.init.zeros_(self.out.bias)

    @property
    def receptive_field(self) -> int:
        """Input samples one output depends on."""
        return 1 + (self.kernel_size - 1) * sum(self.dilations)

    def forward(self, f: torch.Tensor) -> torch.Tensor:
        """``f`` (batch, n_features, T) -> residual (batch, T), causal (left zero padding)."""
        h = self.inp(f)
        for conv, d in zip(self.convs, self.dilations, strict=True):
            h = h + torch.tanh(conv(nn.functional.pad(h, ((self.kernel_size - 1) * d, 0))))
        return self.out(h)[:, 0]


def band_loss(net, f, s_w, tgt, h_re, h_im, mask) -> torch.Tensor:
    """Normalised band MSE of the residual: ``Σ mask · (tgt − band(s_w · r))²`` per batch (mean over records)."""
    L = f.shape[-1] - tgt.shape[-1]
    r = net(f)[:, L:] * s_w
    n = tgt.shape[-1]
    band = torch.fft.irfft(torch.fft.rfft(r, 2 * n) * torch.complex(h_re, h_im), 2 * n)[:, :n]
    return ((tgt - band) ** 2 * mask).sum() / f.shape[0]
