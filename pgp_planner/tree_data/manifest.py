"""The JSON manifest that describes a search-tree data directory."""

from __future__ import annotations

import json
from dataclasses import asdict, dataclass, field
from pathlib import Path

from pgp_ros.version import code_version as code_version  # re-exported for tree data

FORMAT = "pgp-tree-data/1"
MANIFEST_NAME = "manifest.json"


@dataclass(frozen=True)
class TreeFile:
    """One tree file and its counts."""

    path: str
    """Relative to the data directory."""
    episode_seed: int
    step: int
    simulations: int
    successes: int
    rows: int
    """(a, o) steps stored after the prefix, all simulations together."""


@dataclass
class Manifest:
    """What was collected, how, and from which code."""

    domain: dict[str, object]
    options: dict[str, object]
    seed: int
    definition: str
    files: list[TreeFile] = field(default_factory=list)
    code_version: str = "unknown"
    format: str = FORMAT
    layout: str = "episodes"
    """Which definition chose the trees (tree_data.collect.LAYOUTS)."""
    tree_simulations: int | None = None
    """Budget of the recorded searches, where it differs from options' (layout spread)."""
    rollout: str = "random"
    """The recorded searches' rollout policy (domains.light_dark_rollout.ROLLOUTS)."""

    @property
    def counts(self) -> dict[str, int]:
        """Totals over the files."""
        return {"trees": len(self.files),
                "episodes": len({f.episode_seed for f in self.files}),
                "simulations": sum(f.simulations for f in self.files),
                "successful_simulations": sum(f.successes for f in self.files),
                "rows": sum(f.rows for f in self.files)}

    def write(self, directory: Path) -> Path:
        """Write manifest.json into directory."""
        path = Path(directory) / MANIFEST_NAME
        data = {**asdict(self), "counts": self.counts}
        path.write_text(json.dumps(data, indent=2) + "\n")
        return path

    @classmethod
    def read(cls, directory: Path) -> Manifest:
        """Read manifest.json from directory."""
        data = json.loads((Path(directory) / MANIFEST_NAME).read_text())
        if data.get("format") != FORMAT:
            raise ValueError(f"unknown tree-data format {data.get('format')!r}")
        data.pop("counts", None)
        data["files"] = [TreeFile(**f) for f in data["files"]]
        return cls(**data)
