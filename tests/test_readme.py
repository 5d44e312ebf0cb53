"""Every command in the README runs (the Quick start's two are run by .ci/run on a fresh venv)."""

import json
import re
import shlex
import subprocess
import sys
from pathlib import Path


from conftest import require_cmu

README = Path(__file__).resolve().parents[1] / "README.md"


def readme_commands() -> list[tuple[str, list[str]]]:
    """(section, commands) of each ```bash block outside the Quick start, continuation lines joined."""
    text = README.read_text(encoding="utf-8")
    out = []
    for section, body in re.findall(r"^## (.+?)\n(.*?)(?=^## |\Z)", text, flags=re.S | re.M):
        if section.strip() == "Quick start":
            continue
        for block in re.findall(r"```bash\n(.*?)```", body, flags=re.S):
            joined = re.sub(r"\\\n\s*", " ", block)
            cmds = [c.strip() for c in joined.splitlines() if c.strip() and not c.startswith("#")]
            out.append((section.strip(), cmds))
    return out


def test_readme_has_the_two_quick_start_commands():
    text = README.read_text(encoding="utf-8")
    block = re.search(r"## Quick start.*?```bash\n(.*?)```", text, flags=re.S).group(1)
    lines = [l for l in block.splitlines() if l.strip()]
    assert len(lines) == 2
    assert "pip install ." in lines[0] and "pftrack demo" in lines[0]
    assert 'pip install ".[test]"' in lines[1] and "pytest" in lines[1]


def _my_videos(folder: Path) -> None:
    """The README's `my_videos` folder: two short synthetic walks, an MP4 and a JPEG frames folder."""
    import cv2

    from pftrack.synthetic import walking_scene, write_video

    folder.mkdir()
    write_video(folder / "walk_a.mp4", walking_scene(14, 15.0, seed=2, even=True)["frames"], 15.0)
    (folder / "walk_b").mkdir()
    for k, f in enumerate(walking_scene(14, 15.0, seed=5)["frames"]):
        cv2.imwrite(str(folder / "walk_b" / f"frame{k}.jpg"), f)


def readme_python_blocks() -> list[str]:
    text = README.read_text(encoding="utf-8")
    return re.findall(r"```python\n(.*?)```", text, flags=re.S)


def test_readme_python_runs(tmp_path):
    blocks = readme_python_blocks()
    assert blocks, "the README shows no Python"
    for code in blocks:
        r = subprocess.run([sys.executable, "-c", code], cwd=tmp_path, capture_output=True, text=True)
        assert r.returncode == 0, f"{code}\n{r.stderr}"
        m = re.search(r"joint angle error ([0-9.]+) deg", r.stdout)
        # The snippet tracks a held-out walk from its true first two frames: it must track it.
        assert m and float(m.group(1)) < 6.0, r.stdout


def test_every_other_readme_command_runs(tmp_path):
    cmu = require_cmu()
    blocks = readme_commands()
    assert blocks, "the README shows no commands beyond the Quick start"
    _my_videos(tmp_path / "my_videos")
    for section, cmds in blocks:
        for cmd in cmds:
            args = shlex.split(cmd.replace("../shared/data/cmu", str(cmu)))
            assert args[0] == "pftrack", cmd
            r = subprocess.run([sys.executable, "-m", "pftrack", *args[1:]], cwd=tmp_path,
                               capture_output=True, text=True)
            assert r.returncode == 0, f"[{section}] {cmd}\n{r.stderr}"
    summary = json.loads((tmp_path / "my_poses" / "summary.json").read_text())
    assert [e["status"] for e in summary["inputs"]] == ["done", "done"], summary
