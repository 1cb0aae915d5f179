"""Child process for the kill tests: the real `connector-bc collect` with the human-like expert,
wrapped so that it touches MARKER a few steps into attempt MARK_EPISODE and then
slows to 20 ms per step, so the parent's signal arrives mid-episode.

usage: collect_child.py MARKER MARK_EPISODE COLLECT_ARGS...
"""

import sys
import time
from pathlib import Path

import connector_bc.demos.commands as cmd

marker, mark_episode, argv = Path(sys.argv[1]), int(sys.argv[2]), sys.argv[3:]
created = [0]
real_make_expert = cmd.make_expert


def make_expert(env, seed, *args):
    inner = real_make_expert(env, seed, *args)
    index = created[0]
    created[0] += 1

    class Marked:
        steps = 0

        def reset(self):
            inner.reset()

        def select_action(self, obs, info):
            self.steps += 1
            if index == mark_episode and self.steps >= 3:
                marker.touch()
                time.sleep(0.02)
            return inner.select_action(obs, info)

    return Marked()


cmd.make_expert = make_expert
sys.exit(cmd.collect(argv, prog="connector-bc collect"))
