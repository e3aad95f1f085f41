"""The README's quick start runs as written (in a scratch folder, fewer frames)."""

import re
from pathlib import Path

from pxr import Usd

README = Path(__file__).resolve().parents[1] / "README.md"


def test_readme_quick_start_runs_and_writes_its_cache(tmp_path, monkeypatch):
    code = re.search(r"```python\n(.*?)```", README.read_text(), re.S).group(1)
    code = code.replace("range(96)", "range(6)").replace('device="cpu"', 'device="cpu"')
    monkeypatch.chdir(tmp_path)
    exec(compile(code, "README.md", "exec"), {})
    stage = Usd.Stage.Open(str(tmp_path / "out" / "spray.usdc"))
    pts = stage.GetPrimAtPath("/World/Spray").GetAttribute("points")
    assert pts.GetTimeSamples() == [0, 1, 2, 3, 4, 5]
    assert len(pts.Get(5)) == int(2000 * 5 / 24)
