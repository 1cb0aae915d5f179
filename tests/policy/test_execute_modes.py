"""--execute first | n:N | ensemble:m (issue 18) on a fake policy with known chunks, and the old
spellings (receding, chunk:N) as aliases."""

from __future__ import annotations

import numpy as np
import pytest

from chunk_policies import ChunkPolicy

from connector_bc.policy.execution import ChunkExecutor, ExecutionConfig, with_execution

H = 5


def _known_chunk(plans: int) -> np.ndarray:
    """plan() number p returns the chunk whose step i is the action 10 * p + i in fx."""
    chunk = np.zeros((H, 6), np.float32)
    chunk[:, 0] = (10 * plans + np.arange(H)) / 100  # in [-1, 1]: not clipped
    return chunk


def known_policy() -> ChunkPolicy:
    return ChunkPolicy(H, _known_chunk)


def _fx(execute: str, steps: int) -> tuple[ChunkPolicy, list[float]]:
    policy = known_policy()
    controller = with_execution(policy, ExecutionConfig.parse(execute))
    controller.reset()
    return policy, [round(float(controller.select_action({}, {})[0]) * 100, 4) for _ in range(steps)]


def test_first_executes_the_first_action_of_a_new_plan_every_step():
    policy, fx = _fx("first", 4)
    assert fx == [10, 20, 30, 40] and policy.plans == 4 and policy.observed == 4
    executor = ChunkExecutor(known_policy(), ExecutionConfig.parse("first"))  # the executor agrees
    executor.reset()
    assert [round(float(executor.select_action({})[0]) * 100, 4) for _ in range(3)] == [10, 20, 30]


@pytest.mark.parametrize("n", [1, 2, 3, H])
def test_n_executes_n_steps_of_each_chunk_then_replans(n):
    policy, fx = _fx(f"n:{n}", 2 * H)
    expected = [10 * (t // n + 1) + t % n for t in range(2 * H)]
    assert fx == expected
    assert policy.observed == 2 * H and policy.plans == -(-2 * H // n)


def test_ensemble_averages_the_predictions_for_this_step_with_weights_exp_minus_m_i():
    m = 0.5
    _, fx = _fx(f"ensemble:{m}", H + 2)
    for t, value in enumerate(fx):
        # plans 1..t+1 exist; plan p (made at step p - 1) predicted step t at index t - p + 1; only the
        # last H plans are kept; i = 0 is the oldest kept prediction
        plans = [p for p in range(1, t + 2) if t - p + 1 < H]
        preds = np.array([10 * p + (t - p + 1) for p in plans], float)
        w = np.exp(-m * np.arange(len(plans)))
        assert value == pytest.approx((w * preds).sum() / w.sum(), abs=1e-3), t
    _, plain = _fx("ensemble", 2)  # ACT's m = 0.01 by default
    assert plain[1] == pytest.approx((11 + 20 * np.exp(-0.01)) / (1 + np.exp(-0.01)), abs=1e-3)


def test_issue_spellings_and_old_aliases_parse_to_the_same_modes_and_labels_round_trip():
    assert ExecutionConfig.parse("first") == ExecutionConfig.parse("receding") == ExecutionConfig()
    assert ExecutionConfig.parse("n:8") == ExecutionConfig.parse("chunk:8") == ExecutionConfig("chunk", steps=8)
    assert ExecutionConfig.parse("ensemble") == ExecutionConfig.parse("ensemble:0.01")
    for text, label in (("receding", "first"), ("chunk:3", "n:3"), ("n:3", "n:3"), ("ensemble", "ensemble:0.01"),
                        ("ensemble:0.2", "ensemble:0.2")):
        config = ExecutionConfig.parse(text)
        assert config.label() == label and ExecutionConfig.parse(label) == config
    for bad in ("n:0", "n", "first:2", "ensemble:-1", "replay", "n:x"):
        with pytest.raises(ValueError, match="--execute"):
            ExecutionConfig.parse(bad)
    with pytest.raises(ValueError, match="horizon"):
        ChunkExecutor(known_policy(), ExecutionConfig.parse(f"n:{H + 1}"))
