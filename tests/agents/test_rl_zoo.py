import importlib.util
import subprocess
import sys

import pytest

from agents.rl_zoo import ZOO_FILE, zoo_file_text


def test_committed_zoo_file_is_the_one_the_training_configs_generate():
    assert ZOO_FILE.read_text() == zoo_file_text(), "run: python -m agents.rl_zoo"


@pytest.mark.slow
def test_rl_zoo3_trains_with_the_documented_command(tmp_path):
    # Only look for rl_zoo3: importing it here would patch gymnasium's TimeLimit for the rest of
    # the session (rl_zoo3.gym_patches adds "TimeLimit.truncated" to every info).
    assert importlib.util.find_spec("rl_zoo3"), "rl-zoo3 comes with the test extra: .[test]"
    command = [
        sys.executable,
        "-m",
        "rl_zoo3.train",
        "--algo",
        "ppo",
        "--env",
        "MassProps/SaferInertia-v0",
        "--gym-packages",
        "massprops_env",
        "-conf",
        str(ZOO_FILE),
        "-n",
        "4096",
        "--eval-freq",
        "-1",
        "-f",
        str(tmp_path),
        "--seed",
        "0",
        "--n-eval-envs",
        "1",
    ]
    result = subprocess.run(command, capture_output=True, text=True, timeout=600, check=False)
    assert result.returncode == 0, result.stderr[-2000:]
    models = list(tmp_path.rglob("MassProps-SaferInertia-v0.zip"))
    assert models, result.stdout[-2000:]
