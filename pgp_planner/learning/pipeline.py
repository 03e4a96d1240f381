"""One method's networks from one data set: the value net, then the policy (which, for
PGP and SF-PGP, is weighted by the value net read as Q~), each saved as a checkpoint."""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

from pgp_planner.learning import hparams
from pgp_planner.learning.calibration import in_reward_units
from pgp_planner.learning.checkpoint import load_checkpoint, save_checkpoint
from pgp_planner.learning.fetch_data import FetchPrefixTable
from pgp_planner.learning.models import (
    HistoryEncoderConfig,
    PolicyConfig,
    ValueConfig,
    ValueNetwork,
)
from pgp_planner.learning.prefixes import PrefixTable
from pgp_planner.learning.training import TrainConfig, train_policy, train_value

VALUE_FILE, POLICY_FILE = "value.pt", "policy.pt"


@dataclass(frozen=True)
class MethodRun:
    """Everything that decides one method's networks."""

    method: str
    data: Path
    trees: int
    seed: int
    value: TrainConfig
    policy: TrainConfig
    encoder: HistoryEncoderConfig = field(default_factory=HistoryEncoderConfig)
    domain: str = "light_dark"
    """"light_dark" or "fetch": which prefix table reads the trees."""
    value_config: ValueConfig | None = None
    """Full network configs (fetching's heads differ); None: the light-dark defaults
    around encoder."""
    policy_config: PolicyConfig | None = None


def appendix_configs(trees: int, seed: int, value_steps: int,
                     policy_steps: int) -> tuple[TrainConfig, TrainConfig]:
    """Training configs with appendix B.2's batch sizes and learning rate for trees."""
    lr = hparams.learning_rate(trees)
    return (TrainConfig(value_steps, hparams.value_batch_size(trees), lr, seed=seed),
            TrainConfig(policy_steps, hparams.POLICY_BATCH_SIZE, lr, seed=seed))


def calibrate_value_file(value_path: Path, model: ValueNetwork, meta: dict[str, Any],
                         table: PrefixTable) -> dict[str, float]:
    """Fit the success link of the preference value model (loaded from value_path with
    meta) on table, rewrite the checkpoint with it (config and training summary; an
    earlier least-squares "reward_map" entry is dropped) and return the fit."""
    training = {k: v for k, v in meta["training"].items() if k != "reward_map"}
    training["success_link"] = link = in_reward_units(model, table)
    save_checkpoint(value_path, model, method=meta["method"], seed=meta["seed"],
                    data=meta["data"], training=training)
    return link


def train_method(run: MethodRun, out_dir: Path, log_dir: Path | None = None,
                 progress: bool = True, reuse_value: bool = False) -> tuple[Path, Path]:
    """Train and save value.pt (as soon as it is trained) and policy.pt under out_dir;
    return their paths. reuse_value loads an existing out_dir/value.pt instead of
    training it again (e.g. after an interrupted policy run)."""
    loader = FetchPrefixTable if run.domain == "fetch" else PrefixTable
    table = loader.load(run.data, run.trees)
    settings = hparams.SETTINGS[run.method]
    scale = hparams.RETURN_SCALE if settings.value_loss == "mse" else 1.0
    value_config = replace(run.value_config or ValueConfig(encoder=run.encoder),
                           output_scale=scale)
    out_dir = Path(out_dir)
    common = {"method": run.method, "seed": run.seed, "data": table.manifest}
    value_path = out_dir / VALUE_FILE
    calibrate = settings.value_loss == "preference" and run.domain == "light_dark"
    if reuse_value and value_path.exists():
        value_model, meta = load_checkpoint(value_path)
        if calibrate and "success_link" not in meta["training"]:
            calibrate_value_file(value_path, value_model, meta, table)
    else:
        value = train_value(table, run.method, run.value, value_config,
                            None if log_dir is None else log_dir / "value", progress)
        value_model = value.model
        training = value.summary(run.value)
        if calibrate:
            training["success_link"] = in_reward_units(value_model, table)
        save_checkpoint(value_path, value_model, training=training, **common)
    policy = train_policy(table, run.method, replace(run.policy, seed=run.seed),
                          value_model if settings.policy_loss == "preference" else None,
                          run.policy_config or PolicyConfig(encoder=run.encoder),
                          None if log_dir is None else log_dir / "policy", progress)
    policy_path = save_checkpoint(out_dir / POLICY_FILE, policy.model,
                                  training=policy.summary(run.policy), **common)
    return value_path, policy_path
