"""The error budget's rows (issue 36, ``connector-bc study budget``): why BC loses to a blind search
in its own twin.

Each row changes one thing against Table IV's cell (k = h = 10, 108 demos of ``human-like-2``, the
``cpu`` preset, the ``hardware`` profile), along three axes, and every row is evaluated on 100
fresh poses per seed (seed 1000 + s: the poses of issues 16-18's fresh evaluations, so the rows
pair with those and with each other). Beside each BC row, its demonstrator runs on the same poses.

| axis | rows | the question |
|---|---|---|
| reference | ``human-like-2`` as frozen, k = 10 and k = 1 | today's BC and its history gain |
| sight | ``oracle`` input, exact and at σ = 0.25 mm / 0.5°, 0.5 / 1°, 1 / 2° | how precisely a perception module must see for BC to work (an upper bound: `robot run` refuses it) |
| motion | ``--inputs wrench,image,motion`` | does the robot's own displacement since the start help (a real UR has it) |
| teacher | ``human-like-2-coarse-sight`` (k = 10, 1); ``spiral`` without and with the motion input (k = 10; with motion also k = 1) | a teacher who searches by feel, as a person a metre away must: can BC clone a search |
| labels | ``human-like-2-clean-labels`` | what the tremor and jitter in the labels cost |
| teacher (issue 37) | ``human-like-4``: the profile's sight, and a slide over the socket's face when the plug lands beside the mouth | the ``hardware-2`` operator: can BC clone a person who aims to a millimetre and finds the mouth by sliding |
| sight, learned (issue 37) | ``--pose-head aux``, ``input`` and ``label``: a head on the vision features trained on hindsight labels (the demo's last TCP pose, data/hindsight.py) | can BC learn the oracle's input from the camera, with labels a real UR has |
| sight, learned (issue 37) | ``input`` + 100 own rollouts: the ``input`` row's policy drives alone on 100 fresh poses, and its successful insertions label its pose head on the states BC visits (5 epochs of fine-tuning, ``improve --gate none``) | the estimate's errors on BC's own states cost 26 car-door and 14 D points (the true-pose probe): do labels there win them back |
| sight, learned (issue 37) | the same, and a failed rollout labelled where the spiral search, run again from the same start on the same placement, finds the socket (``--recover spiral``) | the failures are where the estimate misled the policy: do their labels add |
| sight, learned (issue 37) | the same, fine-tuning the pose head's MLP alone (``train --train-only pose-head``) | does the fine-tune of every weight move the features the action head was fitted on |
| teacher (issue 37) | ``human-like-2-descend-first``: straight down to 3 mm above the mouth, then human-like-2 | a teacher whose corrections happen where the camera resolves them (the pose head's finding) |
| sight, ROI (issue 37) | ``camera.crop=96``: the 96-px input cut as a 96-px square of the VGA frame around the socket (0.53 mm a px, the sensor's own), not a 206-px square resized (1.14 mm a px) | does the camera's resolution at the socket limit BC |
| data (issue 37) | 300 demos of ``human-like-2``, the scale's 300-demo set (3 x 10 x 10 grid, 30 validation demos: Tables II-III's), 2.8 x Table IV's 108, the same 10 epochs | is BC short of demos: the twin's Fig. 4 still climbs at m = 100 (13.3, 23.3, 30.0 % at m = 10, 50, 100) |
| selection (issue 37) | ``--select-by sim-success``: the epoch that inserts most of the 10 validation demos' start poses in the twin, ties to the lower MSE | five more epochs on D cost 15.7 points while the validation MSE fell (the fine-tune control): does the MSE pick the wrong epoch |
| data (issue 37) | the 300 demos with the pose head's ``input`` | each gained about 10 points on D alone: do they add, as the ROI crop and the pose head did not |
| beyond BC (issue 37) | ACT (ensemble execution, the policies study's row) on the 300 demos, car door | on 108 demos ACT stayed below BC: does its ranking hold on the new base |
| selection (issue 37) | the 300 demos with ``--select-by sim-success``: 30 validation demos' start poses score each epoch, not 10 | over 300 demos the validation MSE is flat from epoch 2 to 6 and picked epochs 4 / 2 / 3, the seeds spread 64 / 33 / 79 %: is the epoch the noise, and can 30 poses pick it |
| candidate defaults (issue 37) | the reference, the pose head's ``input``, the ROI crop and both together, the 300 demos and the 300 demos with the epoch by success, also on A-C (:data:`CANDIDATE_CONNECTORS`), with the spiral on the same poses | does a row that wins on D win on every Table IV connector, and where does BC stand against the blind search |

The ROI row stops at the sensor's native resolution: a smaller crop would be resized up, and the
twin's supersampled render would then show detail the webcam cannot (sim/realism.CameraFactor).
"""

from __future__ import annotations

from dataclasses import dataclass

BUDGET_TRIALS = 100
"""Fresh test poses per seed for every row (the issue: 100)."""
BUDGET_CONNECTORS: tuple[str, ...] = ("car_door", "D")
CANDIDATE_CONNECTORS: tuple[str, ...] = (*BUDGET_CONNECTORS, "A", "B", "C")
"""Where the candidate defaults run: a default must hold on every connector of Table IV (issue 37).
On A-C only those rows run, and the spiral beside them (:data:`SPIRAL`)."""
SPIRAL = "spiral"
"""The blind search the product's BC must at least match (issue 37: BC - spiral >= 0)."""


DEMO_SETS = (108, 300)
"""The demo counts a row may train on (:attr:`BudgetRow.demos`)."""


@dataclass(frozen=True)
class BudgetRow:
    label: str
    axis: str
    demonstrator: str = "human-like-2"
    inputs: str = "wrench,image"
    oracle_noise: str = "0,0"
    """σ mm,deg of the oracle input."""
    history: int = 10
    pose_head: str = "off"
    """train --pose-head (policy/pose_head.py)."""
    pose_rollouts: int = 0
    """Then this many rollouts of the policy alone label its pose head on its own states
    (``improve --gate none``, experiments/cells.BCCell.pose_rollouts)."""
    pose_recovery: str = "none"
    """With pose_rollouts: spiral labels a failed rollout where the spiral then finds the socket."""
    pose_rollout_train: str = "all"
    """With pose_rollouts: pose-head fine-tunes the pose head alone (``train --train-only pose-head``)."""
    select_by: str = "val-mse"
    """The epoch kept (train --select-by): the paper's validation MSE, or ``sim-success``, each epoch's
    success on the validation demos' start poses in the twin."""
    policy: str = "bc"
    """The policy kind (experiments/studies.POLICY_ROWS): bc, or act / diffusion, with ``execute``."""
    execute: str = "first"
    """--execute of a non-bc policy (ACT: ensemble, the policies study's row)."""
    demos: int = 108
    """108: the scale's 108-demo set (Table IV's); 300: its 300-demo set (Tables II-III's grid and
    validation demos). The teacher's own run does not depend on it, so both share one."""
    realism: str = ""
    """Overrides of the study's realism profile, e.g. ``camera.crop=96`` (sim/realism.resolve_realism)."""
    connectors: tuple[str, ...] = BUDGET_CONNECTORS
    """Where the row's BC runs: a teacher must give its 108 demos there (``CAR_DOOR_SPIRAL``,
    ``D_COARSE``); its own success is measured on both."""

    def __post_init__(self) -> None:
        if "," in self.label:  # `--rows` splits its patterns on commas
            raise ValueError(f"BudgetRow {self.label!r}: a label cannot hold a comma (--rows splits on them)")
        if self.demos not in DEMO_SETS:
            raise ValueError(f"BudgetRow {self.label!r}: demos {self.demos}; known: {', '.join(map(str, DEMO_SETS))}")


CAR_DOOR_SPIRAL = ("The spiral inserted 13 of 111 car-door attempts under hardware while collecting (2026-12-19), "
                   "so its 108 demos would take hours and cover a biased set of poses: its BC rows run on D only")
D_COARSE = ("human-like-2 with coarse sight inserted 6 of 112 attempts on D under hardware while collecting "
            "(2026-12-19): its search in contact does not find D's mouth from a 1 mm aim, so its BC rows run "
            "on the car door only")

BUDGET_ROWS: tuple[BudgetRow, ...] = (
    BudgetRow("reference", "reference", connectors=CANDIDATE_CONNECTORS),
    BudgetRow("reference k=1", "reference", history=1),
    BudgetRow("oracle exact", "sight", inputs="wrench,image,oracle"),
    BudgetRow("oracle 0.25mm/0.5deg", "sight", inputs="wrench,image,oracle", oracle_noise="0.25,0.5"),
    BudgetRow("oracle 0.5mm/1deg", "sight", inputs="wrench,image,oracle", oracle_noise="0.5,1"),
    BudgetRow("oracle 1mm/2deg", "sight", inputs="wrench,image,oracle", oracle_noise="1,2"),
    BudgetRow("own motion", "motion", inputs="wrench,image,motion"),
    BudgetRow("coarse-sight teacher", "teacher", demonstrator="human-like-2-coarse-sight", connectors=("car_door",)),
    BudgetRow("coarse-sight teacher k=1", "teacher", demonstrator="human-like-2-coarse-sight", history=1,
              connectors=("car_door",)),
    BudgetRow("coarse-sight teacher + motion", "teacher", demonstrator="human-like-2-coarse-sight",
              inputs="wrench,image,motion", connectors=("car_door",)),
    BudgetRow("spiral teacher", "teacher", demonstrator=SPIRAL, connectors=("D",)),
    BudgetRow("spiral teacher + motion", "teacher", demonstrator=SPIRAL, inputs="wrench,image,motion",
              connectors=("D",)),
    BudgetRow("spiral teacher + motion k=1", "teacher", demonstrator=SPIRAL, inputs="wrench,image,motion", history=1,
              connectors=("D",)),
    BudgetRow("clean labels", "labels", demonstrator="human-like-2-clean-labels"),
    BudgetRow("sliding teacher", "teacher", demonstrator="human-like-4"),
    BudgetRow("hindsight pose aux", "learned sight", pose_head="aux"),
    BudgetRow("hindsight pose input", "learned sight", pose_head="input", connectors=CANDIDATE_CONNECTORS),
    BudgetRow("hindsight pose label-trained", "learned sight", pose_head="label"),
    BudgetRow("hindsight pose input + own rollouts", "learned sight", pose_head="input", pose_rollouts=100),
    BudgetRow("hindsight pose input + own rollouts + spiral-found socket", "learned sight", pose_head="input",
              pose_rollouts=100, pose_recovery="spiral"),
    BudgetRow("pose head alone on own rollouts + spiral-found socket", "learned sight", pose_head="input",
              pose_rollouts=100, pose_recovery="spiral", pose_rollout_train="pose-head"),
    BudgetRow("ROI crop 96 px", "sight, ROI", realism="camera.crop=96", connectors=CANDIDATE_CONNECTORS),
    BudgetRow("ROI crop + pose input", "sight, ROI", realism="camera.crop=96", pose_head="input",
              connectors=CANDIDATE_CONNECTORS),
    BudgetRow("300 demos", "data", demos=300, connectors=CANDIDATE_CONNECTORS),
    BudgetRow("epoch by success", "selection", select_by="sim-success"),
    BudgetRow("300 demos + pose input", "data", demos=300, pose_head="input", connectors=("D",)),
    BudgetRow("ACT on 300 demos", "beyond BC", demos=300, policy="act", execute="ensemble", connectors=("car_door",)),
    BudgetRow("300 demos + epoch by success", "selection", demos=300, select_by="sim-success",
              connectors=CANDIDATE_CONNECTORS),
    BudgetRow("descend-first teacher", "teacher", demonstrator="human-like-2-descend-first", connectors=("car_door",)),
)
ORACLE_SIGMAS: dict[str, tuple[float, float]] = {r.label: tuple(float(v) for v in r.oracle_noise.split(","))
                                                  for r in BUDGET_ROWS if "oracle" in r.inputs}
"""The perception curve's x: (σ mm, σ deg) of each oracle row."""


def runs_teacher(row: BudgetRow, connector: str) -> bool:
    """Whether the row's teacher runs on the connector's fresh poses: on the budget's two connectors
    always (its own success), on A-C beside the row's BC, and the spiral everywhere (BC - spiral)."""
    return connector in BUDGET_CONNECTORS or connector in row.connectors or row.demonstrator == SPIRAL


def row_realism(base: str, row: BudgetRow) -> str:
    """The study's realism spec with the row's overrides: ``hardware`` + ``camera.crop=96`` ->
    ``hardware:camera.crop=96``."""
    if not row.realism:
        return base
    return f"{base},{row.realism}" if ":" in base else f"{base}:{row.realism}"


VERDICT_ROWS: dict[str, tuple[str, ...]] = {
    "sight": ("oracle exact", "oracle 0.5mm/1deg", "oracle 1mm/2deg"),
    "motion": ("own motion",),
    "teacher": ("coarse-sight teacher", "coarse-sight teacher + motion", "spiral teacher", "spiral teacher + motion",
                "sliding teacher", "descend-first teacher"),
    "labels": ("clean labels",),
    "learned sight": ("hindsight pose aux", "hindsight pose input", "hindsight pose label-trained",
                      "hindsight pose input + own rollouts", "hindsight pose input + own rollouts + spiral-found socket",
                      "pose head alone on own rollouts + spiral-found socket"),
    "sight, ROI": ("ROI crop 96 px", "ROI crop + pose input"),
    "data": ("300 demos", "300 demos + pose input"),
    "selection": ("epoch by success", "300 demos + epoch by success"),
    "beyond BC": ("ACT on 300 demos",),
}
"""The rows whose difference from the reference answers each axis of the verdict."""
ROI_NOTE = ("The ROI row stops at the webcam's native resolution (96 px of the VGA frame into 96 px, 0.53 mm a "
             "px): a smaller crop would be resized up and show detail the sensor cannot.")

__all__ = ["BUDGET_CONNECTORS", "BUDGET_ROWS", "BUDGET_TRIALS", "CANDIDATE_CONNECTORS", "CAR_DOOR_SPIRAL", "D_COARSE",
           "ORACLE_SIGMAS", "ROI_NOTE", "SPIRAL", "VERDICT_ROWS", "BudgetRow", "row_realism", "runs_teacher"]
