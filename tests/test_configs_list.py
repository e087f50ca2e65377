"""`vgmvs configs list` groups the bundled configs by the command they are for."""

from __future__ import annotations

from vgmvs.cli import main


def _groups(text: str) -> dict[str, list[str]]:
    groups: dict[str, list[str]] = {}
    current = None
    for line in text.splitlines():
        if line.endswith(":") and not line.startswith(" "):
            current = groups.setdefault(line[:-1], [])
        elif line.startswith("  ") and current is not None:
            current.append(line.split()[0])
    return groups


def test_configs_list_groups_by_command(capsys):
    from vgmvs import resources

    assert main(["configs", "list"]) == 0
    groups = _groups(capsys.readouterr().out)
    assert "ram_insertion_oracle" in groups["vgmvs run / validate"]
    assert "calibrate/hand_eye_panda" in groups["vgmvs calibrate hand-eye"]
    assert not any(n.startswith(("calibrate/", "bench/", "collect/")) for n in groups["vgmvs run / validate"])
    assert groups["vgmvs teach"] == ["real/franka_teach", "real/ur_teach"]
    assert all(n.startswith("bench/") for n in groups["vgmvs bench"])
    assert sorted(n for names in groups.values() for n in names) == sorted(resources.config_names())  # each once
