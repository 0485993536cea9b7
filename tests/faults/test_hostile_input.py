"""Bad input on the command line (issue 16, "Must show"): one table of hostile scenario
files, FILE arguments and URDFs. Each case: a non-zero exit, one line on stderr naming
the key or file, no traceback, nothing written anywhere, no earlier run touched."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

from vlink.cli import main
from vlink.scenario import bundled_scenarios

PLANAR = bundled_scenarios()["planar-visibility"].read_text()
SAMM = bundled_scenarios()["samm-tracking"].read_text()


def _edit(old: str, new: str, base: str = PLANAR) -> str:
    assert old in base, old
    return base.replace(old, new, 1)


def _joint(i: int, parent: str, child: str, kind: str = "revolute", extra: str = "") -> str:
    return (f'<joint name="j{i}" type="{kind}"><parent link="{parent}"/><child link="{child}"/>'
            f'<axis xyz="0 0 1"/><limit lower="-1" upper="1" velocity="1" effort="1"/>{extra}</joint>')


def _urdf(body: str, links: int = 2) -> str:
    names = [f"l{i}" for i in range(links)]
    parts = [f'<link name="{n}"/>' for n in names]
    return f'<robot name="r">{"".join(parts)}{body}</robot>'


CHAIN = _urdf("".join(_joint(i, f"l{i}", f"l{i + 1}") for i in range(1200)), links=1201)
GOOD_JOINT = _joint(0, "l0", "l1")
URDFS = {
    "urdf-too-many-links": (CHAIN, "at most 1000 links"),
    "urdf-no-movable-joint": (_urdf('<joint name="j0" type="fixed"><parent link="l0"/><child link="l1"/></joint>'),
                              "movable joint"),
    "urdf-lower-above-upper": (_urdf(GOOD_JOINT.replace('lower="-1" upper="1"', 'lower="1" upper="-1"')),
                               "lower"),
    "urdf-zero-axis": (_urdf(GOOD_JOINT.replace('xyz="0 0 1"', 'xyz="0 0 0"')), "axis"),
    "urdf-zero-velocity": (_urdf(GOOD_JOINT.replace('velocity="1"', 'velocity="0"')), 'velocity="0"'),
    "urdf-negative-sphere": (_urdf(GOOD_JOINT).replace('<link name="l1"/>', '<link name="l1"><collision><geometry>'
                             '<sphere radius="-0.1"/></geometry></collision></link>'), "radius"),
    "urdf-negative-capsule-length": (_urdf(GOOD_JOINT).replace('<link name="l1"/>', '<link name="l1"><collision>'
                                     '<geometry><cylinder radius="0.1" length="-1"/></geometry></collision></link>'),
                                     "length"),
    "urdf-nan-box": (_urdf(GOOD_JOINT).replace('<link name="l1"/>', '<link name="l1"><visual><geometry>'
                     '<box size="nan 1 1"/></geometry></visual></link>'), "box"),
    "urdf-zero-mesh-scale": (_urdf(GOOD_JOINT).replace('<link name="l1"/>', '<link name="l1"><visual><geometry>'
                             '<mesh filename="m.stl" scale="0 1 1"/></geometry></visual></link>'), "mesh scale"),
}

# (id, scenario text or None, FILE argument (None: the scenario written as bad.toml), words the line must hold)
CASES = [
    ("mobile-base-omni-on-samm", _edit('mobile_base = "none"', 'mobile_base = "omni"', SAMM)
     if 'mobile_base = "none"' in SAMM else _edit('model = "samm"', 'model = "samm"\nmobile_base = "omni"', SAMM),
     None, ["robot.mobile_base", "base_x"]),
    ("name-300-characters", _edit('name = "planar-visibility"', f'name = "{"n" * 300}"'), None, ["'name'"]),
    ("sigma-1e-300", _edit('type = "visibility"', 'type = "visibility"\nform = "force"\nsigma = 1e-300'), None,
     ["tasks[1].sigma"]),
    ("damping-1e300", _edit("damping = 0.03", "damping = 1e300"), None, ["solver.damping"]),
    ("depth-range-1e300", _edit("depth_range = [0.05, 5.0]", "depth_range = [0.0, 1e300]"), None,
     ["virtual_link.depth_range"]),
    ("target-velocity-1e200", _edit("velocity = [0.0, 0.1]", "velocity = [0.0, 1e200]"), None, ["target.velocity"]),
    ("noise-1e10", _edit("noise = [0.0, 0.0]", "noise = [1e10, 1e10]"), None, ["sensor.noise"]),
    ("obstacle-radius-1e300", _edit("radius = 0.05", "radius = 1e300"), None, ["obstacles[0].radius"]),
    ("too-many-steps", _edit("dt = 0.01 ", "dt = 1e-6 ").replace("duration = 12.0", "duration = 49.0"), None,
     ["'duration'", "max_steps"]),
    *[(f"output-folder-{label}", _edit("[output]", f'[output]\nfolder = "{folder}"'), None, ["output.folder"])
      for label, folder in (("proc", "/proc/self/x"), ("dev-full", "/dev/full"), ("absolute", "/tmp/vlink-x"),
                            ("dotdot", "../x"), ("symlink-out", "out/x"))],
    ("file-dev-zero", None, "/dev/zero", ["/dev/zero", "regular"]),
    ("file-dev-urandom", None, "/dev/urandom", ["/dev/urandom", "regular"]),
    ("file-fifo", None, "fifo.toml", ["fifo.toml", "regular"]),
    ("file-folder", None, "folder.toml", ["folder.toml", "regular"]),
    ("file-too-large", None, "large.toml", ["large.toml", "bytes"]),
    *[(case, _edit('model = "planar3"', 'model = "robot.urdf"'), None, ["robot.urdf", words])
      for case, (_, words) in URDFS.items()],
]


def _tree(root: Path) -> dict[str, tuple[int, int]]:
    return {str(p.relative_to(root)): (p.stat().st_size, p.stat().st_mtime_ns)
            for p in root.rglob("*") if p.is_file() and not p.is_fifo()}


@pytest.mark.parametrize("case", CASES, ids=[case[0] for case in CASES])
def test_hostile_input_is_one_line_naming_the_key_or_file(case, tmp_path, monkeypatch, capsys):
    name, text, argument, words = case
    monkeypatch.chdir(tmp_path)
    (tmp_path / "out").symlink_to("/tmp")
    earlier = tmp_path / "runs" / "planar-visibility"
    earlier.mkdir(parents=True)
    (earlier / "log.npz").write_bytes(b"an earlier run")
    if name in URDFS:
        (tmp_path / "robot.urdf").write_text(URDFS[name][0])
    if argument is None:
        (tmp_path / "bad.toml").write_text(text)
        argument = "bad.toml"
    elif argument == "fifo.toml":
        os.mkfifo(tmp_path / argument)
    elif argument == "folder.toml":
        (tmp_path / argument).mkdir()
    elif argument == "large.toml":
        (tmp_path / argument).write_text("# padding\n" * 200_000)
    before = _tree(tmp_path)
    status = main(["run", argument, "--no-plots", "--no-animation"])
    captured = capsys.readouterr()
    assert status != 0
    assert "Traceback" not in captured.err
    lines = captured.err.strip().splitlines()
    assert len(lines) == 1, captured.err
    for word in words:
        assert word in lines[0], (word, lines[0])
    assert _tree(tmp_path) == before  # nothing written, the earlier run untouched
    assert not Path("/tmp/vlink-x").exists()
