"""`halfpipe derive` end to end through a subprocess, including its error exits."""

from __future__ import annotations

import json

import numpy as np
import pytest

from tests.codegen import test_torque
from tests.conftest import ROOT, run_cli


def test_derive_prints_the_taylor_table_with_its_parameters():
    result = run_cli("derive")
    assert result.returncode == 0, result.stderr.decode()
    text = result.stdout.decode()
    assert "Second-order Taylor polynomial" in text
    assert "mass m = 70 kg" in text and "origin O = (0, 6.7)" in text
    assert "x1*x3" in text and "x6^2" in text
    assert "up to date" in text  # generated/ is in sync, nothing re-derived


def test_derive_json_to_stdout_has_the_documented_keys():
    result = run_cli("derive", "--json", "-", "--mass", "80", "--g", "9.8",
                     "--origin", "0.5,6", "--h", "0.7 + 0.2*atan(y - 3)")
    assert result.returncode == 0, result.stderr.decode()
    payload = json.loads(result.stdout)
    assert payload["parameters"]["mass"] == 80.0
    assert payload["parameters"]["g"] == 9.8
    assert payload["parameters"]["origin"] == [0.5, 6.0]
    assert payload["parameters"]["h"] == "0.7 + 0.2*atan(y - 3)"
    assert len(payload["expansion_point"]) == 6
    taylor = payload["taylor"]
    assert len(taylor["gradient"]) == 6 and len(taylor["hessian"]) == 6
    assert all(len(row) == 6 for row in taylor["hessian"])
    assert len(payload["polynomial"]) == 28
    assert payload["polynomial"][0]["monomial"] == "1"


def test_derive_json_taylor_data_match_an_independent_transcription(monkeypatch):
    """taylor.value, .gradient and .hessian of ``derive --json -`` are τ and its central
    finite differences from test_torque's NumPy transcription of physics.md §2/§4, with
    the mass, g, origin and h(y) given on the command line (O_x ≠ O_y, so that swapping
    them, or mass and g, changes τ)."""
    mass, g, origin = 80.0, 9.7, (0.4, 5.2)
    point = np.array([0.3, 1.2, 6.0, 4.0, -3.0, 5.0])

    def h_derivatives(y):
        """h = 0.9 + 0.2 atan(2(y - 1)) and h' = 0.4/(1 + 4(y - 1)^2), analytically."""
        y = np.atleast_1d(np.asarray(y, float))
        return np.column_stack([0.9 + 0.2 * np.arctan(2 * (y - 1)),
                                0.4 / (1 + 4 * (y - 1) ** 2)])

    monkeypatch.setattr(test_torque, "MASS", mass)
    monkeypatch.setattr(test_torque, "G", g)
    monkeypatch.setattr(test_torque, "ORIGIN", np.array(origin))
    monkeypatch.setattr(test_torque, "h_derivatives", h_derivatives)
    tau = test_torque.tau_numpy
    result = run_cli("derive", "--json", "-", "--mass", str(mass), "--g", str(g),
                     "--origin", f"{origin[0]},{origin[1]}", "--h", "0.9 + 0.2*atan(2*(y - 1))",
                     "--expand-at", ",".join(str(v) for v in point))
    assert result.returncode == 0, result.stderr.decode()
    payload = json.loads(result.stdout)
    assert payload["expansion_point"] == point.tolist()
    taylor = payload["taylor"]
    assert taylor["value"] == pytest.approx(tau(point), rel=1e-12)
    gradient = np.array(taylor["gradient"])
    hessian = np.array(taylor["hessian"])
    scale = np.maximum(np.abs(point), 1.0)
    for i in range(6):
        step = np.zeros(6)
        step[i] = 1e-5 * scale[i]
        fd = (tau(point + step) - tau(point - step)) / (2 * step[i])
        assert gradient[i] == pytest.approx(fd, rel=1e-6, abs=1e-7 * np.abs(gradient).max())
        for j in range(6):
            other = np.zeros(6)
            other[j] = 1e-4 * scale[j]
            fd2 = (tau(point + step + other) - tau(point + step - other)
                   - tau(point - step + other) + tau(point - step - other)) / (
                       4 * step[i] * other[j])
            assert hessian[i, j] == pytest.approx(fd2, rel=2e-4,
                                                  abs=2e-4 * np.abs(hessian).max())
    # The constant of the expanded polynomial is the value minus the linear and quadratic
    # terms at the point: tau(a) - g.a + a.H.a/2.
    constant = {c["monomial"]: c["coefficient"] for c in payload["polynomial"]}["1"]
    assert constant == pytest.approx(taylor["value"] - gradient @ point
                                     + 0.5 * point @ hessian @ point, rel=1e-9,
                                     abs=1e-9 * abs(taylor["value"]))


def test_derive_matches_the_python_api(tmp_path):
    from halfpipe_cli.design.derivation import derive

    target = tmp_path / "sub" / "derive.json"
    result = run_cli("derive", "--json", str(target), "--quiet",
                     "--expand-at", "0,0,12,0,0,20")
    assert result.returncode == 0, result.stderr.decode()
    assert result.stdout == b""
    from_cli = json.loads(target.read_text())
    api = derive(expand_at=[0, 0, 12, 0, 0, 20]).to_dict()
    assert from_cli["taylor"] == api["taylor"]
    assert from_cli["polynomial"] == api["polynomial"]


def test_derive_into_another_directory_rederives_once(tmp_path):
    out = tmp_path / "gen"
    first = run_cli("derive", "--out", str(out))
    assert first.returncode == 0, first.stderr.decode()
    assert "re-derived" in first.stdout.decode()
    second = run_cli("derive", "--out", str(out))
    assert second.returncode == 0
    assert "up to date" in second.stdout.decode()
    # An output may not overwrite one of the emitted files ...
    clash = run_cli("derive", "--out", str(out), "--json", str(out / "torque.c"))
    assert clash.returncode == 2 and b"--out (torque.c)" in clash.stderr
    # ... and a damaged directory is stale: re-derived, byte-identical to generated/.
    (out / "torque.c").unlink()
    (out / "forward.c").write_text("{}\n")
    truncated = (out / "pumping.c").read_bytes()[:3000]  # header and stamp intact
    (out / "pumping.c").write_bytes(truncated)
    third = run_cli("derive", "--out", str(out))
    assert third.returncode == 0, third.stderr.decode()
    assert "re-derived" in third.stdout.decode()
    for name in ("torque.c", "forward.c", "pumping.c"):
        assert (out / name).read_bytes() == (ROOT / "generated" / name).read_bytes()


@pytest.mark.parametrize(
    ("args", "needle"),
    [
        (["--h", "__import__('os').system('echo pwned')"], "--h"),
        (["--h", "y +"], "--h"),
        (["--h", "0.8 + z"], "unknown name 'z'"),
        (["--h", "0.5 + s"], "feet height y only"),
        (["--expand-at", "1,2,3"], "--expand-at: expected 6 finite numbers"),
        (["--expand-at", "1,2,3,4,5,six"], "--expand-at"),
        (["--expand-at", "0,0,nan,0,0,1"], "finite"),
        (["--expand-at", "0,0,0,0,0,1"], "|alpha'| = 0"),
        (["--h", "0.5", "--expand-at", "0,0,1,0,0,2"], "curvature denominator"),
        (["--mass", "-1"], "--mass"),
        (["--origin", "1"], "--origin"),
        (["--preset", "nope"], "unknown preset"),
        (["--mass", "abc"], "mass"),
        (["--origin", "0,1e300"], "--origin: 1e+300 is outside the range halfpipe handles"),
        (["--expand-at", "0,0,1e7,0,0,0"], "--expand-at: 10000000.0 is outside the range"),
    ],
)
def test_derive_bad_input_exits_2_with_a_message(args, needle):
    result = run_cli("derive", *args)
    message = result.stderr.decode()
    assert result.returncode == 2, (result.returncode, message)
    assert needle in message
    assert "Traceback" not in message
