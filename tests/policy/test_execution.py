"""Chunk execution modes: receding, open-loop chunks and ACT's temporal ensembling."""

from __future__ import annotations

import numpy as np
import pytest

from chunk_policies import ChunkPolicy

from connector_bc.policy.execution import ChunkExecutor, ExecutionConfig, with_execution


def _counting_chunk(plans: int) -> np.ndarray:
    """Step i of plan() number p holds (p / 10, i / 10)."""
    chunk = np.zeros((4, 6), np.float32)
    chunk[:, 0] = 0.1 * plans
    chunk[:, 1] = 0.1 * np.arange(4)
    return chunk


def counting_policy() -> ChunkPolicy:
    return ChunkPolicy(4, _counting_chunk)


def _run(config: ExecutionConfig, steps: int) -> tuple[ChunkPolicy, list[np.ndarray]]:
    policy = counting_policy()
    executor = ChunkExecutor(policy, config)
    executor.reset()
    return policy, [executor.select_action({}, {}) for _ in range(steps)]


def test_chunk_mode_plans_every_n_steps_and_observes_every_step():
    policy, actions = _run(ExecutionConfig("chunk", steps=3), 7)
    assert policy.observed == 7 and policy.plans == 3  # steps 0, 3, 6
    np.testing.assert_allclose([a[1] for a in actions], [0, 0.1, 0.2, 0, 0.1, 0.2, 0], atol=1e-6)
    np.testing.assert_allclose([a[0] for a in actions], [0.1] * 3 + [0.2] * 3 + [0.3], atol=1e-6)


def test_ensemble_averages_every_chunks_prediction_for_the_step():
    policy, actions = _run(ExecutionConfig("ensemble", decay=0.0), 3)
    assert policy.plans == 3
    # step 2: chunks 1, 2, 3 predicted it at indices 2, 1, 0 -> fx mean(0.1, 0.2, 0.3), fy mean(0.2, 0.1, 0)
    np.testing.assert_allclose(actions[2][:2], [0.2, 0.1], atol=1e-6)
    _, weighted = _run(ExecutionConfig("ensemble", decay=1.0), 2)
    w = np.exp(-np.arange(2))  # the oldest prediction weighs most (ACT)
    np.testing.assert_allclose(weighted[1][0], (w * [0.1, 0.2]).sum() / w.sum(), atol=1e-6)


def test_receding_is_the_policy_itself_and_parse_rejects_bad_modes():
    policy = counting_policy()
    assert with_execution(policy, ExecutionConfig.parse("receding")) is policy
    assert ExecutionConfig.parse("chunk:5").steps == 5
    assert ExecutionConfig.parse("ensemble:0.1").decay == pytest.approx(0.1)
    for bad in ("chunk:0", "ensemble:-1", "replay", "receding:2", "chunk:x"):
        with pytest.raises(ValueError, match="execution|ExecutionConfig"):
            ExecutionConfig.parse(bad)
    with pytest.raises(ValueError, match="horizon"):
        ChunkExecutor(policy, ExecutionConfig("chunk", steps=5))
