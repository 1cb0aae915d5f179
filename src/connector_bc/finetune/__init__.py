"""Beyond BC, part 2: residual RL on the frozen BC policy in the twin (ResiP-style, issue 17).

- ``policy/residual.py`` (in the policy layer: ``evaluate`` and ``robot run`` load it): the
  residual policy (config, network, save / load without pickle), the observation it reads (the
  BC policy's features, its action and the wrench: nothing privileged) and
  :class:`~connector_bc.policy.residual.ResidualController`, BC + residual as one Controller for
  the run loop (``evaluate`` and ``robot run`` load it with ``--residual auto | none | PATH``);
- ``env.py``: the Gymnasium wrapper PPO trains in, with the reward and its shaping term;
- ``train.py``: ``connector-bc finetune-rl``, Stable-Baselines3 PPO on E twin processes, with
  checkpoints, resume and TensorBoard;
- ``report.py``: ``finetune-rl report``, BC against BC + residual over seeds, with the learning curves;
- ``commands.py``: the command line.

docs/finetune.md says how to run it and what is measured.
"""
