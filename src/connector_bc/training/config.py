"""The one config of ``connector-bc train``: the policy preset plus overrides, and the run."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from pathlib import Path
from typing import Literal

from connector_bc.data.inputs import check_oracle_noise, extra_dim, parse_inputs
from connector_bc.policy.model import PolicyConfig


@dataclass
class TrainConfig:
    """Train a BC policy on a dataset. Any preset field can be overridden."""

    data: Path
    """The zarr store written by `connector-bc collect`."""
    out: Path
    """The run folder (with --seeds: one sub-folder per seed)."""
    preset: str = "cpu"
    """cpu | paper | tiny (see `connector_bc.policy.presets`)."""
    policy: Literal["bc", "act", "diffusion"] = "bc"
    """The policy kind: bc (the paper's network) | act (ACT, policy/act.py) | diffusion (Diffusion
    Policy, policy/diffusion.py). act and diffusion take the preset's backbones, k, image size and
    epochs, and their own h, lr and network sizes (policy/presets.py); --horizon etc. override them."""
    inference_steps: int | None = None
    """--policy diffusion only: DDIM steps at inference (default: the preset's, 10 on cpu)."""
    act_image_encoder: Literal["stacked", "per_frame"] | None = None
    """--policy act only: stacked (the k frames as channels of the vision backbone, default) or
    per_frame (ACT's: the small_cnn conv stack per frame, one token per feature-map cell)."""
    vision: str | None = None
    """Override the vision backbone (a torchvision name, small_cnn or efficientnet_lite0)."""
    pretrained: str | None = None
    """ImageNet weights of the vision backbone: a torchvision Weights member (DEFAULT, IMAGENET1K_V1,
    ...) read from the torch cache, never downloaded; IMAGENET for efficientnet_lite0 (its PyPI
    package's checkpoint). Default: the preset's (random init)."""
    stem_init: Literal["reinit", "rgb_mean"] | None = None
    """efficientnet_lite0 with --pretrained: its first conv for the k frames re-initialised (the
    paper's, default) or the RGB filters' mean scaled by 3 / k."""
    frozen: bool = False
    """efficientnet_lite0 with --pretrained IMAGENET: keep the ImageNet network as it is and train a
    per-frame projection on its features, computed once per store frame and cached beside the
    store (<store>.features/); no augmentation (policy/lite0.py)."""
    sensor: str | None = None
    """Override the sensor backbone: feedforward | lstm | cnn1d | rocket."""
    head: str | None = None
    """Override the action head: feedforward | transformer_encoder | transformer_full."""
    inputs: str | None = None
    """What the policy reads, e.g. wrench,image,motion (data/inputs.py): the paper's wrench and image
    and the extras motion (the robot's own displacement since the episode's start, from its
    kinematics) and oracle (the true relative pose: analysis only, `robot run` refuses it);
    default: the preset's (wrench,image)."""
    oracle_noise: tuple[float, float] | None = None
    """With the oracle input: per-step Gaussian σ of its (dx, dy) in mm and of its yaw in deg."""
    pose_head: Literal["off", "aux", "input", "label"] | None = None
    """--policy bc only: a head that estimates the plug's offset from the socket from the camera,
    trained on hindsight labels (the demo's last TCP pose; policy/pose_head.py): aux (its loss
    only), input (its estimate also joins the action head's features) or label (as input, but the
    action head trains on the labels plus noise). Default: the preset's (off)."""
    pose_weight: float | None = None
    """With --pose-head: the pose MSE's weight in the loss (default 0.1)."""
    history: int | None = None
    """k; default: the preset's."""
    horizon: int | None = None
    """h; default: the preset's."""
    epochs: int | None = None
    image_size: int | None = None
    """Input image side, px; default: the preset's (cpu 96). The dataset must have been collected at it."""
    lr: float | None = None
    batch_size: int | None = None
    seed: int = 0
    seeds: str | None = None
    """Comma-separated seeds, e.g. 0,1,2: trains one run per seed under OUT/seed<S>, then
    evaluates each and reports mu_SR and sigma_SR over seeds."""
    max_demos: int | None = None
    """Use only the first m training demos (the number-of-demos study)."""
    select_by: Literal["val-mse", "sim-success"] = "val-mse"
    """Checkpoint selection: the lowest validation MSE (paper), or the highest success of a rollout
    of every epoch's model on the validation start poses in the twin."""
    episode_end: Literal["pad", "drop"] = "pad"
    """Samples near an episode's end: pad the horizon (masked) or drop them (the paper's sum to T-h)."""
    augment: bool = True
    """The paper's brightness/contrast augmentation of the image history (training split only)."""
    resume: bool = False
    """Continue an interrupted run from OUT/last."""
    base_run: Path | None = None
    """Take the policy config (architecture, k, h, lr, epochs ...) from this run's checkpoint instead
    of --preset; --epochs, --lr and the other overrides still apply (connector-bc improve)."""
    init: Literal["scratch", "base"] = "scratch"
    """scratch: random weights; base: start from --base-run's weights and normalisation (fine-tuning)."""
    train_only: Literal["all", "pose-head"] = "all"
    """With --init base: all: every weight trains; pose-head: only the pose head's MLP, so that the
    features the action head reads stay the base run's and only the estimate it is given moves
    (improve --gate none)."""
    learn_from: Literal["all", "operator"] = "all"
    """Samples from every step, or only from the operator's steps (HG-DAgger; data/dataset.py).
    Demos are operator steps throughout; this matters for intervention episodes."""
    operator_weight: float | None = 1.0
    """With --learn-from all: the sampling weight of the operator's steps in intervention episodes
    (None: balanced against all other samples; 1: no weighting)."""
    device: str = "auto"
    """auto (CUDA when available) | cpu | cuda."""
    threads: int = 1
    """torch CPU threads. 1 by default: on a 2-core machine shared with the simulator (or another
    job), 2 threads measured up to 20x slower than 1 under contention (spinning OpenMP workers)."""
    trials: int = 30
    """After training: J test trials on the dataset's stored test poses (0 = skip evaluation)."""
    progress: bool = True

    def check(self) -> TrainConfig:
        """Refuse every bad value, naming its flag (a silent skip or clamp hides it). Called after
        parsing, not in ``__post_init__``: tyro would wrap the message in a multi-line box."""
        at_least = {"epochs": 1, "batch_size": 1, "history": 1, "horizon": 1, "max_demos": 1, "threads": 1,
                    "trials": 0, "image_size": 16, "inference_steps": 1}
        for name, low in at_least.items():
            value = getattr(self, name)
            if value is not None and value < low:
                raise ValueError(f"--{name.replace('_', '-')} {value}: must be >= {low}")
        if self.lr is not None and not self.lr > 0:
            raise ValueError(f"--lr {self.lr}: must be > 0")
        if self.operator_weight is not None and not self.operator_weight > 0:
            raise ValueError(f"--operator-weight {self.operator_weight}: must be > 0 (or None: balanced)")
        if self.inputs is not None:
            inputs = parse_inputs(self.inputs)
            if extra_dim(inputs) and self.policy != "bc":
                raise ValueError(f"--inputs {self.inputs}: extra inputs are for --policy bc only, not {self.policy}")
        if self.oracle_noise is not None:
            check_oracle_noise(self.oracle_noise)
            if "oracle" not in parse_inputs(self.inputs or "wrench,image"):
                raise ValueError(f"--oracle-noise {self.oracle_noise}: only with --inputs ...,oracle")
        if self.pose_weight is not None and not self.pose_weight > 0:
            raise ValueError(f"--pose-weight {self.pose_weight}: must be > 0")
        if self.pose_head not in (None, "off") and self.policy != "bc":
            raise ValueError(f"--pose-head {self.pose_head}: only for --policy bc, not --policy {self.policy}")
        if self.pose_weight is not None and self.pose_head in (None, "off"):
            raise ValueError(f"--pose-weight {self.pose_weight}: only with --pose-head aux, input or label")
        if self.train_only != "all" and self.init != "base":
            raise ValueError(f"--train-only {self.train_only}: only with --init base (a fine-tune of a run's head)")
        if self.init == "base" and self.base_run is None:
            raise ValueError("--init base: needs --base-run RUN (the run whose weights to start from)")
        only = {"inference_steps": "diffusion", "act_image_encoder": "act", "head": "bc"}
        for name, kind in only.items():
            if getattr(self, name) is not None and self.policy != kind:
                raise ValueError(f"--{name.replace('_', '-')} {getattr(self, name)}: only for --policy {kind}, "
                                 f"not --policy {self.policy}")
        return self

    def seed_list(self) -> list[int]:
        if self.seeds is None:
            return [self.seed]
        try:
            seeds = [int(s) for s in self.seeds.split(",") if s.strip()]
        except ValueError:
            raise ValueError(f"--seeds {self.seeds!r}: expected comma-separated integers, e.g. 0,1,2") from None
        if not seeds or len(set(seeds)) != len(seeds):
            raise ValueError(f"--seeds {self.seeds!r}: expected distinct integers, e.g. 0,1,2")
        return seeds

    def policy_config(self) -> PolicyConfig:
        from connector_bc.policy.presets import get_preset

        if self.base_run is not None:
            from connector_bc.policy.checkpoint import read_checkpoint, resolve_checkpoint

            config = read_checkpoint(resolve_checkpoint(self.base_run))[0]
        else:
            config = get_preset(self.preset, kind=self.policy)
        top = {name: getattr(self, name) for name in ("history", "horizon", "epochs", "lr", "batch_size", "image_size")
               if getattr(self, name) is not None}
        config = dataclasses.replace(config, **top)
        for part in ("vision", "sensor", "head"):
            name = getattr(self, part)
            if name is not None:
                config = dataclasses.replace(config, **{part: dataclasses.replace(getattr(config, part), name=name)})
        vision = {k: v for k, v in (("pretrained", self.pretrained), ("stem_init", self.stem_init),
                                    ("frozen", self.frozen or None)) if v is not None}
        if vision:  # one replace: VisionConfig checks the weights against the backbone
            config = dataclasses.replace(config, vision=dataclasses.replace(config.vision, **vision))
        if self.inference_steps is not None:
            config = dataclasses.replace(config, diffusion=dataclasses.replace(config.diffusion,
                                                                               inference_steps=self.inference_steps))
        if self.act_image_encoder is not None:
            config = dataclasses.replace(config, act=dataclasses.replace(config.act,
                                                                         image_encoder=self.act_image_encoder))
        if self.inputs is not None:
            config = dataclasses.replace(config, inputs=parse_inputs(self.inputs))
        if self.oracle_noise is not None:
            config = dataclasses.replace(config, oracle_noise=tuple(self.oracle_noise))
        pose = {k: v for k, v in (("pose_head", self.pose_head), ("pose_weight", self.pose_weight)) if v is not None}
        if pose:
            config = dataclasses.replace(config, **pose)
        return config
