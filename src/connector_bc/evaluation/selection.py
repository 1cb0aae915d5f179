"""The rollout that ``train --select-by sim-success`` scores each epoch with (training/trainer.py's
``sim_success``): the epoch's policy on the store's validation poses, in the twin and under the
profile the demos were collected in, with evaluate's own runner, so that the selection and the
evaluation measure the same thing."""

from __future__ import annotations


def validation_success(policy, store, setup: str, connector: str, seed: int) -> float:
    from connector_bc.connectors import spec_from_attrs
    from connector_bc.evaluation.runner import evaluate_controller
    from connector_bc.sim.realism import realism_from_attrs

    poses = store.start_poses()["val"]
    # under the profile the demos were collected in: selection must not pick for another twin
    result = evaluate_controller(lambda spec: policy, spec_from_attrs(store.attrs, str(store.path)), setup, poses,
                                 image_size=policy.config.image_size, seed=seed, progress=False,
                                 realism=realism_from_attrs(store.attrs))
    return result["success_rate"]


__all__ = ["validation_success"]
