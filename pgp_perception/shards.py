"""Compact storage of synthetic scenes: compressed npz shards plus a JSON manifest.

Per shard: rgb (S, H, W, 3) uint8, depth (S, H, W) float16 metres (NaN = no hit),
segmentation (S, H, W) int8, and per-object labels padded to max_objects with class -1.
The manifest records the generator config, seed, code version and shard names, so a
model trained on the data can say what it was trained on.
"""

from __future__ import annotations

import dataclasses
import json
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from tqdm import tqdm

from pgp_perception.classes import DETECTOR_CLASS_NAMES
from pgp_perception.synthetic import SceneSample, SceneSynthesizer, SyntheticConfig
from pgp_ros.version import code_version

MANIFEST = "manifest.json"
FORMAT = "pgp-perception-scenes/1"


@dataclass(frozen=True)
class Manifest:
    """What a data folder holds and how it was made."""

    num_scenes: int
    seed: int
    shards: list[str]
    config: dict
    class_names: list[str]
    max_objects: int
    code_version: str
    format: str = FORMAT

    def write(self, directory: Path) -> None:
        (directory / MANIFEST).write_text(json.dumps(dataclasses.asdict(self), indent=1))

    @classmethod
    def read(cls, directory: Path) -> Manifest:
        data = json.loads((Path(directory) / MANIFEST).read_text())
        if data.get("format") != FORMAT:
            raise ValueError(f"{directory}: unknown scene-data format {data.get('format')!r}")
        return cls(**data)


def _pack(samples: list[SceneSample], max_objects: int) -> dict[str, np.ndarray]:
    n = len(samples)
    classes = np.full((n, max_objects), -1, dtype=np.int64)
    positions = np.zeros((n, max_objects, 3))
    yaws = np.zeros((n, max_objects))
    for i, s in enumerate(samples):
        k = len(s.classes)
        classes[i, :k], positions[i, :k], yaws[i, :k] = s.classes, s.positions, s.yaws
    return {
        "rgb": np.stack([s.rgb for s in samples]),
        "depth": np.stack([s.depth for s in samples]).astype(np.float16),
        "segmentation": np.stack([s.segmentation for s in samples]),
        "classes": classes, "positions": positions, "yaws": yaws,
    }


def generate(directory: Path, num_scenes: int, seed: int, config: SyntheticConfig,
             shard_size: int = 250, progress: bool = True) -> Manifest:
    """Render num_scenes scenes into directory (created), seeded, with a manifest."""
    directory = Path(directory)
    directory.mkdir(parents=True, exist_ok=True)
    max_objects = 1 + config.max_boxes
    rng = np.random.default_rng(seed)
    synthesizer = SceneSynthesizer(config)
    shards: list[str] = []
    batch: list[SceneSample] = []
    try:
        for _ in tqdm(range(num_scenes), desc="scenes", disable=not progress):
            batch.append(synthesizer.sample(rng))
            if len(batch) == shard_size:
                shards.append(_write_shard(directory, len(shards), batch, max_objects))
                batch = []
        if batch:
            shards.append(_write_shard(directory, len(shards), batch, max_objects))
    finally:
        synthesizer.close()
    manifest = Manifest(num_scenes, seed, shards, dataclasses.asdict(config),
                        list(DETECTOR_CLASS_NAMES), max_objects, code_version())
    manifest.write(directory)
    return manifest


def _write_shard(directory: Path, index: int, batch: list[SceneSample],
                 max_objects: int) -> str:
    name = f"shard_{index:04d}.npz"
    np.savez_compressed(directory / name, **_pack(batch, max_objects))
    return name


def read_scenes(directory: Path) -> Iterator[SceneSample]:
    """Every scene of a data folder, in order (depth back to float32)."""
    manifest = Manifest.read(directory)
    for name in manifest.shards:
        with np.load(Path(directory) / name) as shard:
            arrays = {k: shard[k] for k in shard.files}
        for i in range(len(arrays["rgb"])):
            k = int(np.sum(arrays["classes"][i] >= 0))
            yield SceneSample(
                arrays["rgb"][i], arrays["depth"][i].astype(np.float32),
                arrays["segmentation"][i], arrays["classes"][i, :k],
                arrays["positions"][i, :k], arrays["yaws"][i, :k],
            )
