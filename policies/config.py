"""Training configuration: a plain dict (from TOML/JSON or the Rust side), validated here."""

from __future__ import annotations

from dataclasses import asdict, dataclass, field, fields
from typing import Any

from policies.errors import PolicyError

EXECUTIONS = ("first", "temporal_ensemble")
NORMALIZERS = ("per_embodiment", "pooled")
# The action heads (policies/models/heads.py): one Gaussian (fixed or learned std) or a mixture of
# ``model_params.modes`` Gaussians over the action chunk.
LOSSES = ("mse", "gaussian_nll", "gmm")
MAX_MODES = 64


@dataclass
class TrainConfig:
    model: str = "mlp"  # registered name or "module:Class"
    model_params: dict[str, Any] = field(default_factory=dict)
    loss: str = "mse"  # "mse" | "gaussian_nll" | "gmm" (model_params.modes, default 5)
    history: int = 1  # observation history length (transformer: e.g. 4)
    chunk: int = 1  # action chunk length
    batch_size: int = 256  # used by the bare loop and the quality proxy (Rust sets |B| itself)
    lr: float = 1e-3  # peak learning rate (paper: 2e-4 for a 93M Octo; small CPU models: 1e-3)
    weight_decay: float = 0.01
    betas: tuple[float, float] = (0.9, 0.999)
    warmup_steps: int = 0
    total_steps: int = 10_000  # length of the cosine schedule
    min_lr_ratio: float = 0.0  # cosine floor as a fraction of lr
    grad_clip: float = 0.0  # max gradient norm; 0 = off
    seed: int = 0  # model initialisation and the trainer's own sampler
    action_norm: str = "meanstd"  # "meanstd" | "none"
    # Normalisation statistics of observations and actions: "per_embodiment" (one row per robot of
    # the data, an unseen robot gets the pooled row) or "pooled" (every robot, seen or unseen, the
    # pooled row).
    normalizer: str = "per_embodiment"
    tasks: list[str] | None = None  # task vocabulary; default: sorted union of the datasets' tasks
    stats_paths: list[str] | None = None  # normalise with these datasets' stats (default: own)
    heldout_fraction: float = 0.0  # > 0: hold out this fraction of each dataset's episodes
    split_seed: int = 0  # seed of that split
    eval_batch: int = 4096  # batch size of loss evaluation
    # Train on an episode subset: at most this many (training) episodes of each dataset, one int
    # for all or one per dataset (order of the dataset paths); None = all. The kept episodes are
    # the first ones of a permutation seeded by subset_seed, so smaller subsets nest in larger
    # ones. Normalisation statistics still come from the whole datasets.
    max_episodes_per_dataset: int | list[int] | None = None
    subset_seed: int = 0
    # Observation noise augmentation: Gaussian noise of this std (in normalised units) added to
    # every training batch's observations (not to evaluation or loss-measurement batches).
    obs_noise: float = 0.0
    # How the evaluation policy executes a predicted action chunk (chunk > 1): "first" runs the
    # first action of each new chunk (receding horizon); "temporal_ensemble" runs, at step t, the
    # weighted mean of every still-overlapping chunk's prediction for t, weights exp(-m * i) with
    # i = 0 for the oldest prediction (ACT, Zhao et al. 2023), m = ensemble_decay.
    execution: str = "first"
    ensemble_decay: float = 0.01

    @staticmethod
    def from_dict(d: dict[str, Any] | None) -> TrainConfig:
        d = dict(d or {})
        known = {f.name for f in fields(TrainConfig)}
        unknown = sorted(set(d) - known)
        if unknown:
            raise PolicyError(f"training config: unknown key(s) {', '.join(unknown)}")
        if "betas" in d:
            d["betas"] = tuple(d["betas"])
        cfg = TrainConfig(**d)
        cfg.check()
        return cfg

    def check(self) -> None:
        def bad(key: str, why: str) -> PolicyError:
            return PolicyError(f"training config: {key} = {getattr(self, key)!r}: {why}")

        for key in ("history", "chunk", "batch_size", "total_steps", "eval_batch"):
            if not isinstance(getattr(self, key), int) or getattr(self, key) < 1:
                raise bad(key, "expected an integer >= 1")
        if not isinstance(self.warmup_steps, int) or self.warmup_steps < 0:
            raise bad("warmup_steps", "expected an integer >= 0")
        if not self.lr > 0:
            raise bad("lr", "expected > 0")
        if not 0.0 <= self.min_lr_ratio <= 1.0:
            raise bad("min_lr_ratio", "expected 0..1")
        if not 0.0 <= self.heldout_fraction < 1.0:
            raise bad("heldout_fraction", "expected 0 <= f < 1")
        if self.normalizer not in NORMALIZERS:
            raise bad("normalizer", f"expected one of {', '.join(NORMALIZERS)}")
        if self.execution not in EXECUTIONS:
            raise bad("execution", f"expected one of {', '.join(EXECUTIONS)}")
        if not self.ensemble_decay >= 0:
            raise bad("ensemble_decay", "expected >= 0")
        if not self.obs_noise >= 0:
            raise bad("obs_noise", "expected >= 0")
        if self.weight_decay < 0 or self.grad_clip < 0:
            raise bad("weight_decay" if self.weight_decay < 0 else "grad_clip", "expected >= 0")
        caps = self.max_episodes_per_dataset
        if caps is not None:
            items = caps if isinstance(caps, list) else [caps]
            if not items or any(isinstance(c, bool) or not isinstance(c, int) or c < 1
                                for c in items):
                raise bad("max_episodes_per_dataset",
                          "expected an integer >= 1 or a non-empty list of them")
        if not isinstance(self.model_params, dict):
            raise bad("model_params", "expected a table/dict")
        if self.loss not in LOSSES:
            raise bad("loss", f"expected one of {', '.join(LOSSES)}")
        if self.model in ("mlp", "transformer") and "modes" in self.model_params:
            modes = self.model_params["modes"]
            if self.loss != "gmm":
                raise bad("model_params", f"modes = {modes!r} only with loss = \"gmm\"")
            if isinstance(modes, bool) or not isinstance(modes, int) or not 1 <= modes <= MAX_MODES:
                raise bad("model_params", f"modes = {modes!r}: expected an integer 1..{MAX_MODES}")

    def episode_caps(self, n_datasets: int) -> list[int] | None:
        """``max_episodes_per_dataset`` as one cap per dataset (None = no subset)."""
        caps = self.max_episodes_per_dataset
        if caps is None:
            return None
        if isinstance(caps, int):
            return [caps] * n_datasets
        if len(caps) != n_datasets:
            raise PolicyError(f"training config: max_episodes_per_dataset has {len(caps)} "
                              f"entries for {n_datasets} datasets")
        return list(caps)

    def to_dict(self) -> dict[str, Any]:
        d = asdict(self)
        d["betas"] = list(self.betas)
        return d


def check_config(config: dict[str, Any]) -> bool:
    """Raises ``PolicyError`` (one line naming the key) when ``config`` is no valid training
    config; ``bench`` calls it when a preset loads, before any stage runs."""
    TrainConfig.from_dict(config)
    return True
