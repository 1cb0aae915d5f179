"""Beyond BC: the operator corrects the policy (HG-DAgger, issue 16).

- ``gate.py``: who holds the puck during a rollout (the twin's watching demonstrator, the UR's
  SpaceMouse), plugged into ``rollout.run_episode(gate=...)``;
- ``loop.py``: ``connector-bc improve``, rounds of gated rollouts, recorded corrections,
  fine-tuning or retraining and evaluation, with the equal-effort more-demos baseline;
- ``report.py``: ``connector-bc improve report``, the chains of several seeds beside their baselines;
- ``commands.py``: the command line.
"""
