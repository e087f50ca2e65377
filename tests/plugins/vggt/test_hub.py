"""`hf://` checkpoints, with no network: a hub cache laid out in a temporary HF_HOME, HF_HUB_OFFLINE=1, and the
hub client's exceptions raised by a stand-in for the download (each must become one line that says what to do)."""

from __future__ import annotations

import hashlib
import json
import logging
import os
import subprocess
import sys
from pathlib import Path

import pytest

torch = pytest.importorskip("torch")
hf = pytest.importorskip("huggingface_hub")
from huggingface_hub import constants as hf_constants  # noqa: E402
from huggingface_hub import errors as hf_errors  # noqa: E402
from safetensors.torch import load_file  # noqa: E402
from vgmvs_vggt import hub  # noqa: E402
from vgmvs_vggt.checkpoint import load_checkpoint  # noqa: E402
from vgmvs_vggt.cli import inspect_checkpoint  # noqa: E402

REPO = "vgmvs-test/VGGT-Omega-tiny"
FILE = "vggt_omega_tiny.pt"
COMMIT = "0123456789abcdef0123456789abcdef01234567"
ROOT = Path(__file__).resolve().parents[3]


def _official_pt(data_dir: Path, path: Path, text_alignment: bool = False) -> dict:
    """The golden fixture as the official checkpoints ship: a float32 state dict with the upstream key names,
    saved with torch.save (optionally with a text-alignment head's keys, like the text-aligned checkpoint)."""
    sd = {k: v.float() for k, v in load_file(data_dir / "vggt_omega_tiny" / "model.safetensors").items()}
    if text_alignment:
        sd["text_alignment_head.token_norm.weight"] = torch.ones(128)
        sd["text_alignment_head.token_norm.bias"] = torch.zeros(128)
        sd["text_alignment_head.language_token"] = torch.zeros(1, 1, 128)
    path.parent.mkdir(parents=True, exist_ok=True)
    torch.save(sd, path)
    return sd


def _cache_file(hf_home: Path, repo: str, filename: str, src: Path, commit: str = COMMIT) -> Path:
    """Put ``src`` into a hub cache as huggingface_hub lays it out: blobs/<sha256>, snapshots/<commit>/<file>
    (a relative symlink to the blob) and refs/main holding the commit."""
    root = hf_home / "hub" / ("models--" + repo.replace("/", "--"))
    data = src.read_bytes()
    blob = root / "blobs" / hashlib.sha256(data).hexdigest()
    blob.parent.mkdir(parents=True, exist_ok=True)
    blob.write_bytes(data)
    snap = root / "snapshots" / commit / filename
    snap.parent.mkdir(parents=True, exist_ok=True)
    snap.symlink_to(os.path.relpath(blob, snap.parent))
    (root / "refs").mkdir(exist_ok=True)
    (root / "refs" / "main").write_text(commit)
    return snap


@pytest.fixture
def offline_cache(tmp_path, data_dir, monkeypatch):
    """A temporary HF_HOME whose hub cache holds the fixture as REPO/FILE; HF_HUB_OFFLINE=1."""
    hf_home = tmp_path / "hf_home"
    src = tmp_path / "src" / FILE
    _official_pt(data_dir, src)
    _cache_file(hf_home, REPO, FILE, src)
    monkeypatch.setenv("HF_HOME", str(hf_home))
    monkeypatch.setenv("HF_HUB_OFFLINE", "1")
    monkeypatch.delenv("HF_HUB_CACHE", raising=False)
    # huggingface_hub reads HF_HOME once, at import: point the imported module at the new cache too
    monkeypatch.setattr(hf_constants, "HF_HUB_CACHE", str(hf_home / "hub"))
    return hf_home


def test_parse_hub_uri():
    """Repository, path in it (folders allowed) and an optional revision after '@' (slashes allowed)."""
    ref = hub.parse_hub_uri("hf://facebook/VGGT-Omega/vggt_omega_1b_512.pt")
    assert (ref.repo_id, ref.filename, ref.revision) == ("facebook/VGGT-Omega", "vggt_omega_1b_512.pt", None)
    assert ref.model_page == "https://huggingface.co/facebook/VGGT-Omega"
    ref = hub.parse_hub_uri("hf://o/r/sub/dir/m.safetensors@refs/pr/3")
    assert (ref.repo_id, ref.filename, ref.revision) == ("o/r", "sub/dir/m.safetensors", "refs/pr/3")
    assert ref.uri == "hf://o/r/sub/dir/m.safetensors@refs/pr/3"
    for bad in ("hf://o/r", "hf://o//m.pt", "hf://o/r/m.pt@", "/local/m.pt"):
        with pytest.raises(hub.HubError, match="OWNER/REPO/FILE"):
            hub.parse_hub_uri(bad)


def test_offline_cache_resolves_loads_strict_and_reproduces_pose_enc(offline_cache, data_dir):
    """hf://REPO/FILE (and @COMMIT) resolve to the cached file; it loads strictly and gives the fixture's pose_enc."""
    path = hub.resolve(f"hf://{REPO}/{FILE}")
    assert path == offline_cache / "hub" / f"models--{REPO.replace('/', '--')}" / "snapshots" / COMMIT / FILE
    assert hub.resolve(f"hf://{REPO}/{FILE}@{COMMIT}") == path
    model = load_checkpoint(f"hf://{REPO}/{FILE}", enable_depth=True)  # every key, none left over (strict)
    assert model.checkpoint_info["preset"] == "vggt_omega_tiny"
    assert model.checkpoint_info["path"] == str(path) and model.checkpoint_info["source"] == f"hf://{REPO}/{FILE}"
    io = {k: v.float() for k, v in load_file(data_dir / "vggt_omega_tiny" / "io.safetensors").items()}
    with torch.inference_mode():
        out = model(io["images"])
    torch.testing.assert_close(out["pose_enc"], io["pose_enc"], atol=1e-5, rtol=0.0)
    assert float((out["pose_enc"] - io["pose_enc"]).abs().max()) < 1e-5


def test_estimator_config_takes_an_hf_uri(offline_cache, data_dir):
    """`estimator.checkpoint: hf://...` builds the pose estimator from the cache (dense head dropped)."""
    from vgmvs_vggt.estimator import VggtOmegaEstimator
    from vgmvs_vggt.estimator_config import VggtOmegaConfig

    est = VggtOmegaEstimator(VggtOmegaConfig(checkpoint=f"hf://{REPO}/{FILE}", device="cpu"))
    assert est.model.checkpoint_info["preset"] == "vggt_omega_tiny" and est.model.checkpoint_info["dropped_keys"] > 0
    ref = load_file(data_dir / "vggt_omega_tiny" / "model.safetensors")
    key = "camera_head.trunk_norm.weight"
    torch.testing.assert_close(est.model.state_dict()[key], ref[key].float())


def test_offline_and_not_cached_is_one_line(offline_cache):
    with pytest.raises(hub.HubError) as info:
        hub.resolve(f"hf://{REPO}/other.pt")
    msg = str(info.value)
    assert "\n" not in msg and "HF_HUB_OFFLINE=1" in msg and "vgmvs vggt fetch" in msg
    assert str(offline_cache / "hub") in msg


def test_fetch_command_offline_in_a_fresh_process(offline_cache, tmp_path):
    """`vgmvs vggt fetch` with HF_HOME / HF_HUB_OFFLINE set as a user would: the path, then the inspect summary."""
    env = {**os.environ, "HF_HOME": str(offline_cache), "HF_HUB_OFFLINE": "1"}
    env.pop("HF_HUB_CACHE", None)
    cmd = [sys.executable, "-m", "vgmvs.cli", "vggt", "fetch", f"hf://{REPO}/{FILE}"]
    out = subprocess.run(cmd, env=env, capture_output=True, text=True, timeout=120, cwd=tmp_path)
    assert out.returncode == 0, out.stderr
    lines = out.stdout.splitlines()
    assert lines[0] == str(offline_cache / "hub" / f"models--{REPO.replace('/', '--')}" / "snapshots" / COMMIT / FILE)
    assert lines[1].startswith(f"{lines[0]}: vggt_omega, preset vggt_omega_tiny, 215 keys")
    missing = subprocess.run(cmd[:-1] + [f"hf://{REPO}/nope.pt"], env=env, capture_output=True, text=True,
                             timeout=120, cwd=tmp_path)
    assert missing.returncode == 2 and missing.stdout == ""
    assert len(missing.stderr.strip().splitlines()) == 1 and "not in the hub cache" in missing.stderr


def test_text_aligned_checkpoint_skips_its_head_with_a_message(tmp_path, data_dir, caplog):
    """The text-alignment head's keys are reported by inspect and skipped (with a message) when loading."""
    path = tmp_path / "vggt_omega_1b_256_text.pt"  # the published file name, but a tiny model inside
    _official_pt(data_dir, path, text_alignment=True)
    info = inspect_checkpoint(str(path))
    assert info["text_alignment"] == {"keys": 3, "parameters": 3 * 128, "skipped": True}
    assert info["preset"] == "vggt_omega_tiny"
    pub = info["published"]
    assert pub["name"] == "VGGT-Omega-1B-256-Text-Alignment" and pub["resolution"] == 256 and pub["text_aligned"]
    assert not pub["matches"] and pub["problems"] == ["its architecture is vggt_omega_tiny, not vggt_omega_1b"]
    with caplog.at_level(logging.WARNING, logger="vgmvs_vggt.checkpoint"):
        for depth in (False, True):
            model = load_checkpoint(path, enable_depth=depth)
            assert model.checkpoint_info["skipped_text_alignment"] == 3
            assert not any(k.startswith("text_alignment_head.") for k in model.state_dict())
    assert "skipped the text-alignment head (3 keys, 384 parameters)" in caplog.text


def test_published_checkpoints_are_recognised_by_name():
    """The three upstream checkpoints: names, resolutions, which one is text-aligned, all in facebook/VGGT-Omega."""
    names = {p.filename: (p.name, p.resolution, p.text_aligned) for p in hub.PUBLISHED.values()}
    assert names == {
        "vggt_omega_1b_512.pt": ("VGGT-Omega-1B-512", 512, False),
        "vggt_omega_1b_416_reproduce.pt": ("VGGT-Omega-1B-416-Reproduction", 416, False),
        "vggt_omega_1b_256_text.pt": ("VGGT-Omega-1B-256-Text-Alignment", 256, True),
    }
    assert hub.published("hf://facebook/VGGT-Omega/vggt_omega_1b_512.pt@main").name == "VGGT-Omega-1B-512"
    assert hub.published("/cache/snapshots/abc/vggt_omega_1b_416_reproduce.pt").resolution == 416
    assert hub.published("/data/model.pt") is None
    assert {p.uri for p in hub.PUBLISHED.values()} == {f"hf://facebook/VGGT-Omega/{f}" for f in names}


# ------------------------------------------------------------------ error lines (the hub client monkeypatched)


def _http_error(cls, status: int):
    """An instance of the hub's HTTP error class without an HTTP response (its HTTP library differs by version)."""
    err = cls.__new__(cls)
    Exception.__init__(err, f"{status} stand-in")
    return err


@pytest.fixture
def failing_download(monkeypatch):
    """Make hf_hub_download raise a given exception; return a setter."""
    monkeypatch.delenv("HF_HUB_OFFLINE", raising=False)
    monkeypatch.setattr(hf_constants, "HF_HUB_OFFLINE", False)

    def set_error(exc):
        def download(*args, **kwargs):
            raise exc

        monkeypatch.setattr(hf, "hf_hub_download", download)

    return set_error


def _one_line(uri: str) -> str:
    with pytest.raises(hub.HubError) as info:
        hub.resolve(uri)
    msg = str(info.value)
    assert "\n" not in msg and msg.startswith(uri)
    return msg


def test_error_gated_repo_without_and_with_a_token(failing_download, monkeypatch):
    failing_download(_http_error(hf_errors.GatedRepoError, 401))
    uri = "hf://facebook/VGGT-Omega/vggt_omega_1b_512.pt"
    monkeypatch.setattr(hf, "get_token", lambda: None)
    msg = _one_line(uri)
    assert "gated" in msg and "no Hugging Face token" in msg and "https://huggingface.co/facebook/VGGT-Omega" in msg
    assert "HF_TOKEN" in msg and "hf auth login" in msg
    monkeypatch.setattr(hf, "get_token", lambda: "hf_stand_in")
    msg = _one_line(uri)
    assert "no access" in msg and "request access on https://huggingface.co/facebook/VGGT-Omega" in msg


def test_error_no_such_file_lists_the_checkpoints(failing_download, monkeypatch):
    # RemoteEntryNotFoundError since huggingface_hub 1.0; EntryNotFoundError itself before
    failing_download(_http_error(getattr(hf_errors, "RemoteEntryNotFoundError", hf_errors.EntryNotFoundError), 404))
    files = ["README.md", "vggt_omega_1b_512.pt", "vggt_omega_1b_256_text.pt", "x/extra.safetensors", "config.json"]

    class Api:
        def list_repo_files(self, repo_id, revision=None):
            assert (repo_id, revision) == ("facebook/VGGT-Omega", "v1")
            return files

    monkeypatch.setattr(hf, "HfApi", Api)
    msg = _one_line("hf://facebook/VGGT-Omega/vggt_omega_1b_999.pt@v1")
    assert "facebook/VGGT-Omega@v1 has no file 'vggt_omega_1b_999.pt'" in msg
    assert msg.endswith("its checkpoint files: vggt_omega_1b_256_text.pt, vggt_omega_1b_512.pt, x/extra.safetensors")

    class Down:
        def list_repo_files(self, repo_id, revision=None):
            raise ConnectionError("down")

    monkeypatch.setattr(hf, "HfApi", Down)
    assert "could not be listed: ConnectionError" in _one_line("hf://facebook/VGGT-Omega/nope.pt@v1")


def test_error_unreachable_repo_revision(failing_download):
    failing_download(hf_errors.LocalEntryNotFoundError("stand-in"))
    assert "cannot be reached" in _one_line("hf://facebook/VGGT-Omega/vggt_omega_1b_512.pt")
    failing_download(_http_error(hf_errors.RepositoryNotFoundError, 404))
    assert "no repository 'someone/nothing'" in _one_line("hf://someone/nothing/m.pt")
    failing_download(_http_error(hf_errors.RevisionNotFoundError, 404))
    assert "no revision 'v9'" in _one_line("hf://facebook/VGGT-Omega/vggt_omega_1b_512.pt@v9")
    failing_download(RuntimeError("something else"))
    with pytest.raises(RuntimeError, match="something else"):  # unknown failures are not disguised
        hub.resolve("hf://facebook/VGGT-Omega/vggt_omega_1b_512.pt")


def test_error_extra_not_installed(monkeypatch):
    monkeypatch.setitem(sys.modules, "huggingface_hub", None)  # import fails as if not installed
    msg = _one_line("hf://facebook/VGGT-Omega/vggt_omega_1b_512.pt")
    assert 'pip install "vgmvs[hub]"' in msg


def test_cli_errors_are_one_line(failing_download, capsys, monkeypatch):
    """`vgmvs vggt fetch|inspect` print `error: ...` on one line and exit 2; fetch refuses a local path."""
    from vgmvs.cli import main

    monkeypatch.setattr(hf, "get_token", lambda: None)
    failing_download(_http_error(hf_errors.GatedRepoError, 401))
    for cmd in ("fetch", "inspect"):
        assert main(["vggt", cmd, "hf://facebook/VGGT-Omega/vggt_omega_1b_512.pt"]) == 2
        err = capsys.readouterr().err
        assert err.startswith("error: hf://facebook/VGGT-Omega/") and err.count("\n") == 1
    assert main(["vggt", "fetch", str(ROOT / "README.md")]) == 2
    assert "fetch takes hf://" in capsys.readouterr().err


def test_pt_files_load_with_weights_only(tmp_path, data_dir):
    """A .pt that needs pickled code to load is refused (weights_only=True), not executed."""
    sd = _official_pt(data_dir, tmp_path / "ok.pt")
    bad = tmp_path / "bad.pt"
    torch.save({"model": sd, "hook": Path("/tmp")}, bad)  # an arbitrary object: unpickling it needs its class
    with pytest.raises(Exception, match="(?i)weights_only|unsupported global"):
        load_checkpoint(bad)
    assert json.dumps(load_checkpoint(tmp_path / "ok.pt").checkpoint_info)  # and a plain one loads
