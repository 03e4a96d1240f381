"""Value and policy checkpoints (pgp_ros.checkpoint's format) that describe themselves:
weights plus the model config, the data manifest, the seed, the training settings and the
code version (git commit)."""

from __future__ import annotations

from dataclasses import asdict
from pathlib import Path
from typing import Any

from pgp_planner.learning.models import (
    HistoryEncoderConfig,
    PolicyConfig,
    PolicyNetwork,
    ValueConfig,
    ValueNetwork,
)
from pgp_ros.checkpoint import read_checkpoint, write_checkpoint

Network = ValueNetwork | PolicyNetwork


def save_checkpoint(path: Path, model: Network, *, method: str, seed: int,
                    data: dict[str, Any], training: dict[str, Any]) -> Path:
    """Write model and its description to path (parents created)."""
    kind = "value" if isinstance(model, ValueNetwork) else "policy"
    return write_checkpoint(path, kind, {"config": asdict(model.config), "method": method,
                                         "seed": seed, "data": data, "training": training,
                                         "state_dict": model.state_dict()})


def _config(kind: str, config: dict[str, Any]) -> ValueConfig | PolicyConfig:
    """Rebuild the nested config dataclasses."""
    fields = dict(config)
    encoder = dict(fields["encoder"])
    if "image_channels" in encoder:
        encoder["image_channels"] = tuple(encoder["image_channels"])
    encoder.setdefault("causal", False)  # checkpoints made before the flag attend both ways
    fields["encoder"] = HistoryEncoderConfig(**encoder)
    for name in ("success_link", "success_return"):
        if fields.get(name) is not None:
            fields[name] = tuple(fields[name])
    return ValueConfig(**fields) if kind == "value" else PolicyConfig(**fields)


def load_checkpoint(path: Path) -> tuple[Network, dict[str, Any]]:
    """The model (in eval mode) and the checkpoint's description (without weights)."""
    data = read_checkpoint(path, ("value", "policy"))
    config = _config(data["kind"], data["config"])
    model: Network = (ValueNetwork(config) if data["kind"] == "value"
                      else PolicyNetwork(config))
    model.load_state_dict(data.pop("state_dict"))
    model.eval()
    return model, data
