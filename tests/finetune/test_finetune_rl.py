"""`connector-bc finetune-rl` end to end at the tiny preset: a few hundred PPO steps, Ctrl-C,
resume, extension, and `evaluate` picking the residual up."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np
import pytest
from safetensors.torch import load_file

from connector_bc.cli import main

FAST = ["--n-steps", "64", "--batch-size", "32", "--n-epochs", "2", "--hidden", "16", "16", "--max-steps", "40",
        "--checkpoint-every", "64", "--no-progress"]


@pytest.mark.slow
def test_a_few_hundred_ppo_steps_with_ctrl_c_resume_and_evaluate(tiny_run, tmp_path, monkeypatch, capsys):
    import connector_bc.finetune.env as env_module

    run = tmp_path / "run"
    shutil.copytree(tiny_run, run)  # its own copy: the residual goes beside it, RUN/residual
    out = run / "residual"
    args = ["finetune-rl", "--policy", str(run), *FAST]
    real_step = env_module.ResidualEnv.step
    calls = {"n": 0}

    def interrupted(self, action):
        calls["n"] += 1
        if calls["n"] == 150:  # Ctrl-C in the third PPO iteration
            raise KeyboardInterrupt
        return real_step(self, action)

    monkeypatch.setattr(env_module.ResidualEnv, "step", interrupted)
    assert main([*args, "--steps", "256"]) == 130
    assert "the last checkpoint is at 128" in capsys.readouterr().out
    assert not (out / "config.json").exists()  # the residual is written when --steps is reached
    monkeypatch.setattr(env_module.ResidualEnv, "step", real_step)

    assert main([*args, "--steps", "256"]) == 0  # the same command continues from step 128
    train = out / "train"
    ends = [json.loads(line)["env_steps"] for line in (train / "episodes.jsonl").read_text().splitlines()]
    assert ends == sorted(set(ends)) and ends[-1] <= 256 and len(ends) >= 5  # none twice after the resume
    assert not any(120 < e <= 128 for e in ends)  # episodes ending after the checkpoint were dropped
    doc = json.loads((out / "config.json").read_text())
    assert doc["training"]["env_steps"] == 256 and doc["base"]["kind"] == "bc"
    assert doc["twin"]["realism"] == "ideal" and doc["twin"]["setup"] == "positioning"
    assert sorted(p.name for p in (train / "checkpoints").iterdir()) == ["step_000000000192", "step_000000000256"]
    assert [p.name for p in (train / "tensorboard").iterdir()] == ["ppo_1"]  # one curve across the resume
    assert (train / "curve.png").is_file()
    # the residual is the last checkpoint's network, bit for bit
    final, last = load_file(out / "model.safetensors"), load_file(train / "checkpoints/step_000000000256/model.safetensors")
    assert final.keys() == last.keys() and all(np.array_equal(final[k], last[k]) for k in final)

    assert main([*args, "--steps", "256"]) == 0  # done: nothing to train
    assert main([*args, "--steps", "320"]) == 0  # a larger --steps extends it
    assert json.loads((out / "config.json").read_text())["training"]["env_steps"] == 320
    capsys.readouterr()
    assert main([*args, "--steps", "384", "--scale", "0.2"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "finetune_config.json: finetune.scale = 0.1" in err, err

    path = tmp_path / "e.json"  # evaluate --policy RUN picks the run's residual up (--residual auto)
    assert main(["evaluate", "--policy", str(run), "--trials", "1", "--json", str(path)]) == 0
    assert json.loads(path.read_text())["per_seed"][0]["residual"] == str(out)
    assert "+ residual" in capsys.readouterr().out


@pytest.mark.parametrize(("flags", "expected"), [
    (["--scale", "0"], "--scale 0.0: must be in (0, 1]"),
    (["--steps", "0"], "--steps 0: must be >= 1"),
    (["--envs", "0"], "--envs 0: must be >= 1"),
    (["--gamma", "1.5"], "--gamma 1.5: must be in (0, 1]"),
    (["--target-kl", "0"], "--target-kl 0.0: must be > 0"),
])
def test_bad_values_are_one_line_errors(tiny_run, tmp_path, capsys, flags, expected):
    assert main(["finetune-rl", "--policy", str(tiny_run), "--out", str(tmp_path / "r"), *flags]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and expected in err, err
    assert not (tmp_path / "r").exists()


def test_missing_runs_and_residuals_are_one_line_errors(tiny_run, tmp_path, capsys):
    assert main(["finetune-rl", "--policy", str(tmp_path / "nope")]) == 2
    assert "nope: not a training run" in capsys.readouterr().err
    assert main(["evaluate", "--policy", str(tiny_run), "--trials", "1", "--residual", str(tmp_path / "none")]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and f"--residual {tmp_path / 'none'}: no config.json there" in err, err
    assert main(["evaluate", "--policy", "expert", "--trials", "1", "--residual", str(tmp_path)]) == 2
    assert "only for a trained run" in capsys.readouterr().err


def test_target_kl_reaches_ppo_only_when_set_and_is_set_by_default():
    from connector_bc.finetune.train import FinetuneConfig

    # left out of the residual's training record when None, as it was before the flag existed
    assert "target_kl" not in FinetuneConfig(policy=Path("run"), target_kl=None).ppo_kwargs()
    assert FinetuneConfig(policy=Path("run")).check().ppo_kwargs()["target_kl"] == 0.02


def test_a_residual_saved_before_target_kl_resumes_only_under_target_kl_none(tmp_path):
    from connector_bc.finetune.train import _check_settings
    from connector_bc.training.trainer import ResumeMismatch

    def settings(**finetune):
        return {"finetune": {"lr": "0.0003", **finetune}, "base": {"kind": "ff"}, "twin": {"connector": "car_door"}}

    older = settings()  # saved before --target-kl existed: it ran every PPO epoch
    _check_settings(tmp_path / "s.json", older, settings(target_kl="None"))
    with pytest.raises(ResumeMismatch, match=r"finetune.target_kl = None, but this run asks for 0.02"):
        _check_settings(tmp_path / "s.json", older, settings(target_kl="0.02"))
    with pytest.raises(ResumeMismatch, match=r"finetune.new_flag = None, but this run asks for 1"):
        _check_settings(tmp_path / "s.json", older, settings(target_kl="None", new_flag="1"))
