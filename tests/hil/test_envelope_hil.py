"""The validity envelope through the harness: a flight that leaves the nets' training envelope shows
the same per-step status (TILT_OUTSIDE_ENVELOPE) in SIL, on the host firmware and on the M4F under
QEMU, bit for bit, and the firmware's own TILT_STATUS counter agrees with the steps flagged.

Real parts: an exported controller (untrained MLP nets, an envelope narrower than the flight), gcc,
arm-none-eabi-gcc, qemu-system-arm, pymavlink.
"""
from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np
import pytest

from hil.compare import envelope_counts
from hil.plant_link import PlantLink, traj_dict
from hil.targets import run_target
from hil_support import require_tool
from tiltctl.app import export
from tiltctl.learning import envelope, modeldir, nets
from tiltctl.vehicle.plant import Challenges
from tiltctl.vehicle.trajectory import maneuver

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "codegen"))
from random_nets import make_net  # noqa: E402

DT = 1e-3
STEPS = 600
# The training states of the envelope: a box the flight's attitude rates leave after about 180 steps
# (maneuver 5, untrained nets: the attitude rates stay small but grow past 1e-4 rad/s).
SPAN = np.array([1, 1, 1, .05, .05, 1.0, 1, 1, 1, 1e-4, 1e-4, 1e-4])


def _model(tmp: Path, span=SPAN) -> Path:
    x = np.random.default_rng(0).uniform(-1, 1, (300, 12)) * span
    env = envelope.record({w: nets.input_features(w, "paper", x) for w in ("a", "G")}, "paper")
    return modeldir.save_pdp(tmp / "pdp-mlp", make_net("mlp", "a", 1), make_net("mlp", "G", 2), arch="mlp",
                             envelope=env)


@pytest.fixture(scope="module")
def gens(tmp_path_factory):
    for tool in ("gcc", "make", "arm-none-eabi-gcc", "qemu-system-arm"):
        require_tool(tool)
    tmp = tmp_path_factory.mktemp("envelope_hil")
    model = _model(tmp)
    fly, safe, wide = tmp / "gen-fly", tmp / "gen-safe", tmp / "gen-wide"
    export.export(model, fly, measure=False)
    export.export(model, safe, measure=False, outside="safe")
    (tmp / "w").mkdir()
    export.export(_model(tmp / "w", SPAN * 1000), wide, measure=False)
    return {"fly": fly, "safe": safe, "wide": wide}


def _fly(target, gen, reference=None, firmware_gen=None):
    traj = maneuver(5)
    return run_target(target, gen, traj_dict(traj), DT, STEPS, lambda: PlantLink(traj, Challenges(), 1, DT),
                      np.zeros(6, np.float32), np.zeros(6, np.float32), reference=reference,
                      firmware_gen_dir=firmware_gen)


@pytest.mark.parametrize("policy, flag", [("fly", 2), ("safe", -4)])
def test_outside_steps_bit_exact_and_counted_on_host_and_m4f(gens, policy, flag):
    sil = _fly("sil", gens[policy])
    n = sil["outside_envelope_steps"]
    status = sil["result"].status
    assert 0 < n < STEPS and n == int((status == flag).sum()), (n, np.unique(status, return_counts=True))
    assert sil["outside_envelope_fraction"] == n / STEPS and sil["outside_envelope_target"] is None
    for target in ("host", "m4f"):
        out = _fly(target, gens[policy], reference=sil["reference"])
        assert out["bit_exact"] is True, (target, out["first_mismatch"])
        assert out["outside_envelope_steps"] == n, target
        assert out["outside_envelope_target"] == n and out["outside_envelope_match"] is True, (target, out["link_status"])


def test_a_flag_only_one_side_raises_is_a_mismatch(gens):
    """The firmware built from the same nets with a box wide enough never to flag: the commands are
    the same bits (fly policy), only the status differs, and the comparison fails on it."""
    sil = _fly("sil", gens["fly"])
    out = _fly("host", gens["fly"], reference=sil["reference"], firmware_gen=gens["wide"])
    assert out["bit_exact"] is False and out["first_mismatch"]["field"] == "status"
    assert out["mismatches"] == sil["outside_envelope_steps"]
    assert out["outside_envelope_steps"] == 0 and out["outside_envelope_match"] is True


def test_a_dropped_count_is_a_mismatch(gens):
    """envelope_counts against a TILT_STATUS that lost one count (as a firmware that did not count a
    step would report): outside_envelope_match is False, which fails the hil verdict."""
    from tiltctl.app.hil_run import link_verdict
    sil = _fly("sil", gens["fly"])
    out = _fly("host", gens["fly"], reference=sil["reference"])
    res = out["result"]
    res.link_status = dict(res.link_status, outside_envelope=res.link_status["outside_envelope"] - 1)
    counts = envelope_counts(res)
    assert counts["outside_envelope_match"] is False
    failed = link_verdict({**out, **counts})
    assert any("outside the envelope" in f for f in failed), failed


def test_tilt_status_carries_the_counter_as_an_extension():
    from hil import protocol
    mod = protocol.load_dialect()
    cls = mod.mavlink_map[mod.MAVLINK_MSG_ID_TILT_STATUS]
    assert cls.fieldnames[-1] == "outside_envelope" and cls.ordered_fieldnames[-1] == "outside_envelope"
    assert protocol.frame_sizes()["TILT_STATUS"] == {"payload": 40, "frame": 52}


def test_hil_says_which_inputs_left_the_box(gens, capsys):
    """The run's result names the inputs that took the target's states out, counted at those states."""
    from tiltctl.app import hil_run
    spec = hil_run.HilSpec(target="host", controller=hil_run.ControllerArtefact(gen=gens["fly"]),
                           flight=hil_run.Flight(maneuver(5), duration=STEPS * DT), keep_result=True)
    r = hil_run.run(spec)
    res = r["_lockstep"]
    x = np.concatenate([res.x_in, res.x_dot_in], axis=1).astype(np.float64)
    env = envelope.Envelope(_model_envelope(gens))      # the model's own record, not the manifest's
    rows = r["outside_envelope_inputs"]
    f = nets.input_features("a", "paper", x)
    lo, hi = (np.array(b) for b in env.bounds32["a"])
    want = {name: int(((f[:, i] < lo[i]) | (f[:, i] > hi[i])).sum())
            for i, name in enumerate(env.data["nets"]["a"]["inputs"]) if env.checked["a"][i]}
    assert {rr["input"]: rr["steps"] for rr in rows if rr["net"] == "a"} == {k: v for k, v in want.items() if v}
    assert {"phi_dot", "theta_dot"} <= {rr["input"] for rr in rows}          # the rates leave SPAN's box
    assert max(rr["steps"] for rr in rows) <= r["outside_envelope_steps"]
    assert "out on: a-net" in capsys.readouterr().out


def _model_envelope(gens) -> dict:
    manifest = json.loads((Path(gens["fly"]) / "manifest.json").read_text())
    return json.loads((Path(manifest["model_dir"]) / "model.json").read_text())["envelope"]


def _sil_against(gen, mil_model):
    from tiltctl.app import hil_run
    spec = hil_run.HilSpec(target="sil", controller=hil_run.ControllerArtefact(gen=gen, mil_model=mil_model),
                           flight=hil_run.Flight(maneuver(5), duration=STEPS * DT))
    return hil_run.run(spec, progress_print=False)


def test_sil_fails_when_only_the_design_flags_the_envelope(gens):
    """SIL of the C whose box is 1000 times wider (it never flags) against the design of the narrow
    box (fly on: the same commands): only the status differs, on steps far from any bound, and the
    SIL verdict fails on that row alone."""
    model = Path(json.loads((Path(gens["fly"]) / "manifest.json").read_text())["model_dir"])
    same = _sil_against(gens["fly"], model)
    assert same["exit_status"] == 0 and same["command_difference"]["envelope_flag_mismatches"] == 0, same["verdict"]
    r = _sil_against(gens["wide"], model)
    cd = r["command_difference"]
    assert r["outside_envelope_steps"] == 0 and cd["outside_envelope_steps_python"] > 100, cd
    assert cd["envelope_flag_mismatches"] == cd["outside_envelope_steps_python"]
    # the verdict counts the steps away from a bound (the exemption of the steps within float32
    # rounding of one: tests/hil/test_verdicts.py's command-difference test)
    assert 100 < cd["envelope_flag_mismatches_off_bound"] <= cd["envelope_flag_mismatches"]
    assert cd["safe_output_mismatches"] == 0 and r["exit_status"] == 1
    assert r["verdict"]["failed"] == [f"{cd['envelope_flag_mismatches_off_bound']} steps where only one of C and Python "
                                      "flagged the state outside the envelope, away from its bounds"]


def test_sil_fails_when_only_the_design_gives_the_safe_output(gens, tmp_path):
    """The C of the wide box under the safe policy (it never flags, so never gives the safe output)
    against the narrow box's design under the same policy: the design gives the safe output on the
    steps it flags, and the SIL verdict names those steps."""
    model = Path(json.loads((Path(gens["fly"]) / "manifest.json").read_text())["model_dir"])
    wide_model = Path(json.loads((Path(gens["wide"]) / "manifest.json").read_text())["model_dir"])
    wide_safe = tmp_path / "gen-wide-safe"
    export.export(wide_model, wide_safe, measure=False, outside="safe")
    r = _sil_against(wide_safe, model)
    cd = r["command_difference"]
    n = cd["outside_envelope_steps_python"]
    assert n > 100 and r["outside_envelope_steps"] == 0 and cd["safe_output_mismatches"] == n, cd
    assert r["exit_status"] == 1
    assert f"{n} steps where only one of C and Python gave the safe output" in r["verdict"]["failed"], r["verdict"]
