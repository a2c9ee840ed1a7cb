"""The evaluation names what each method acted with: the shipped file and its training seed, the
folder given with --path, or a rule with no learned policy; on stdout and in the --out JSON."""

import json
import shutil

import pytest

from amot_mj.assets import assets_dir
from amot_mj.commands.evaluate import main as evaluate_main

SHORT = ["--episodes", "1", "--episode-steps", "5", "--no-progress"]


def _shipped_seed(key: str) -> int:
    data = json.loads((assets_dir() / "policies" / "SHIPPED.json").read_text())
    return next(s["seeds"][key] for s in data["sweeps"].values() if key in s["seeds"])


def test_shipped_policies_are_named_with_their_training_seed(tmp_path, capsys):
    out = tmp_path / "r.json"
    evaluate_main(["--methods", "hrl", "mappo", "--out", str(out), *SHORT])
    text = capsys.readouterr().out
    results = {r["method"]: r for r in json.loads(out.read_text())["results"]}
    hrl, mappo = results["hrl"]["policy"], results["mappo"]["policy"]
    assert hrl["kind"] == "shipped" and hrl["file"] == "policies/hrl/n4m5/coordinator.pt"
    assert hrl["training_seed"] == _shipped_seed("hrl/n4m5") and hrl["sweep"] == "table1"
    assert hrl["executors"].startswith("policies/executors")
    assert mappo["file"] == "policies/mappo/n4m5/policy.pt"
    assert mappo["training_seed"] == _shipped_seed("mappo/n4m5")
    assert (f"hrl policy: the policy shipped for n4m5: policies/hrl/n4m5/coordinator.pt, "
            f"training seed {hrl['training_seed']} (sweep table1)") in text
    assert f"mappo policy: the policy shipped for n4m5: policies/mappo/n4m5/policy.pt, " \
           f"training seed {mappo['training_seed']}" in text


def test_a_policy_folder_given_is_named_with_the_seed_it_records(tmp_path, capsys):
    mine = tmp_path / "my_mappo"
    shutil.copytree(assets_dir() / "policies" / "mappo" / "n4m5", mine)
    (mine / "config.json").write_text(json.dumps({"seed": 7}))
    out = tmp_path / "r.json"
    evaluate_main(["--methods", "mappo", "--path", str(mine), "--out", str(out), *SHORT])
    policy = json.loads(out.read_text())["results"][0]["policy"]
    assert policy == {"kind": "path", "file": str(mine / "policy.pt"), "path": str(mine),
                      "training_seed": 7, "text": policy["text"]}
    assert f"mappo policy: the policy from --path {mine}: {mine / 'policy.pt'}, training seed 7" \
        in capsys.readouterr().out


@pytest.mark.parametrize("method", ["greedy", "oracle", "scripted", "fixed",
                                    "scripted-oracle-assign"])
def test_rule_methods_say_no_learned_policy_is_used(tmp_path, capsys, method):
    out = tmp_path / "r.json"
    evaluate_main(["--methods", method, "--out", str(out), *SHORT])
    policy = json.loads(out.read_text())["results"][0]["policy"]
    assert policy["kind"] == "rule" and policy["text"].endswith("no learned policy")
    assert f"{method} policy: " in capsys.readouterr().out and "file" not in policy


def test_another_config_of_the_same_setup_names_the_policy_it_took(tmp_path, capsys):
    cfg = tmp_path / "noisy.yaml"
    cfg.write_text("name: noisy\nn_cameras: 4\nn_targets: 5\ndetector_noise_px: 3.0\n")
    evaluate_main(["--preset", str(cfg), "--methods", "hrl", *SHORT])
    assert "hrl policy: the policy shipped for n4m5: policies/hrl/n4m5/coordinator.pt" \
        in capsys.readouterr().out


def test_the_oracle_assignment_with_trained_executors_names_their_training_seed(tmp_path,
                                                                                capsys):
    out = tmp_path / "r.json"
    evaluate_main(["--methods", "hrl", "hrl-oracle-assign", "--out", str(out), *SHORT])
    results = {r["method"]: r["policy"] for r in json.loads(out.read_text())["results"]}
    diag, hrl = results["hrl-oracle-assign"], results["hrl"]
    assert diag["executors"] == hrl["executors"]  # the shipped hierarchy's own executors
    assert diag["training_seed"] == hrl["training_seed"] == _shipped_seed("hrl/n4m5")
    assert diag["sweep"] == "table1"
    assert f"trained executors shipped in {diag['executors']}, training seed " \
           f"{diag['training_seed']} (sweep table1)" in capsys.readouterr().out
    mine = tmp_path / "my_executors"  # a folder given: the seed it records
    shutil.copytree(assets_dir() / "policies" / diag["executors"].split("/", 1)[1], mine)
    (mine / "config.json").write_text(json.dumps({"seed": 7}))
    evaluate_main(["--methods", "hrl-oracle-assign", "--path", str(mine), "--out", str(out),
                   *SHORT])
    policy = json.loads(out.read_text())["results"][0]["policy"]
    assert policy["kind"] == "path" and policy["training_seed"] == 7 and "sweep" not in policy
    assert policy["text"].endswith(", training seed 7")
