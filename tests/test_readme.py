"""The README's example runs and prints what the README says it prints."""

import re
from pathlib import Path

README = Path(__file__).resolve().parents[1] / "README.md"


def test_readme_example_runs(capsys):
    text = README.read_text()
    block = re.search(r"```python\n(.*?)```", text, re.S).group(1)
    namespace: dict = {}
    exec(compile(block, "README example", "exec"), namespace)
    assert capsys.readouterr().out.strip() == "eps(I) = 0.262 %, cond = 110"
    assert namespace["frame"].shape == (400, 640, 3)


def test_readme_commands_match_ci():
    text = README.read_text()
    ci = (README.parent / ".ci" / "run").read_text()
    install_and_test = re.search(r"```bash\n(python -m pip install .*?)\n```", text).group(1)
    lines = ci.splitlines()
    for part in install_and_test.split(" && "):
        assert part in lines, part  # .ci/run runs each part of the README's command
