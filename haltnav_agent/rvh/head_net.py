"""The halting head network (torch): a compact CNN over RGB-D plus the target passage's geometry.

Imported only by :mod:`haltnav_agent.rvh.head_scorer` and :mod:`haltnav_agent.synth.head`, after
torch has been checked for.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import torch
from torch import nn

__all__ = ["HeadConfig", "HaltingHeadNet"]


@dataclass(frozen=True)
class HeadConfig:
    """Shape of the head; saved with the weights so a file loads without guessing.

    Attributes:
        width: Input width in pixels (frames are resized to it).
        height: Input height.
        depth_max_m: Depth is clipped to this and scaled to [0, 1].
        channels: Feature channels of the four conv stages.
        extras: Number of geometry inputs (see
            :func:`haltnav_agent.rvh.head_scorer.geometry_features`).
    """

    width: int = 128
    height: int = 96
    depth_max_m: float = 8.0
    channels: tuple[int, int, int, int] = (16, 32, 48, 64)
    extras: int = 5

    def to_dict(self) -> dict[str, str]:
        """String form for safetensors metadata."""
        return {
            k: ",".join(map(str, v)) if isinstance(v, tuple) else str(v)
            for k, v in asdict(self).items()
        }

    @classmethod
    def from_dict(cls, d: dict[str, str]) -> HeadConfig:
        """Inverse of :meth:`to_dict` (unknown keys ignored)."""
        ch = tuple(int(c) for c in d.get("channels", "16,32,48,64").split(","))
        if len(ch) != 4:
            raise ValueError(f"channels must have 4 entries, got {ch}")
        return cls(
            width=int(d.get("width", 128)),
            height=int(d.get("height", 96)),
            depth_max_m=float(d.get("depth_max_m", 8.0)),
            channels=(ch[0], ch[1], ch[2], ch[3]),
            extras=int(d.get("extras", 5)),
        )


def _stage(cin: int, cout: int, k: int) -> nn.Sequential:
    return nn.Sequential(
        nn.Conv2d(cin, cout, k, stride=2, padding=k // 2, bias=False),
        nn.BatchNorm2d(cout),
        nn.ReLU(inplace=True),
    )


class HaltingHeadNet(nn.Module):
    """Four stride-2 conv stages, a 1x1 squeeze kept spatial, then an MLP with the extras.

    The spatial map is flattened rather than pooled: whether an obstacle blocks the way
    depends on where it is relative to the passage's bearing, which pooling would discard.
    """

    def __init__(self, cfg: HeadConfig) -> None:
        super().__init__()
        c1, c2, c3, c4 = cfg.channels
        self.features = nn.Sequential(
            _stage(4, c1, 5), _stage(c1, c2, 3), _stage(c2, c3, 3), _stage(c3, c4, 3)
        )
        self.squeeze = nn.Sequential(nn.Conv2d(c4, 16, 1), nn.ReLU(inplace=True))
        fh, fw = cfg.height, cfg.width
        for _ in range(4):
            fh, fw = (fh + 1) // 2, (fw + 1) // 2
        self.classifier = nn.Sequential(
            nn.Linear(16 * fh * fw + cfg.extras, 64),
            nn.ReLU(inplace=True),
            nn.Dropout(0.2),
            nn.Linear(64, 1),
        )

    def forward(self, image: torch.Tensor, extras: torch.Tensor) -> torch.Tensor:
        """Logit of P(halt) for ``image`` ``(N, 4, H, W)`` in [0, 1] and ``extras`` ``(N, E)``."""
        f = self.squeeze(self.features(image)).flatten(1)
        return self.classifier(torch.cat([f, extras], dim=1)).squeeze(1)
