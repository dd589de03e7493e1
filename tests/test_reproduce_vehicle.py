"""reproduce's stage "vehicle": its verdicts fail when a learned model diverges where the nominal SMC
flew, or when the residual PDP does not beat the nominal SMC (synthetic part results, no flights)."""
from __future__ import annotations

import copy

import pytest

from tiltctl.app import report, reproduce_vehicle as rv
from tiltctl.app.reproduce_context import Context

N = 3        # flights per plant: the test maneuver and two envelope trajectories


def _flights(scale: dict, div: dict | None = None) -> dict:
    """Every controller's TT-MAE = the nominal SMC's x scale[controller]."""
    base = [0.01, 0.02, 0.03]
    return {plant: {c: {"tt": [b * s for b in base], "div": list((div or {}).get((plant, c), [0] * N))}
                    for c, s in scale.items()} for plant in rv.PLANTS}


SCALE = {"smc": 1.0, "oracle": 0.5, "identified": 0.5, "residual": 0.6}


def _learn(name: str, named: bool, flights=None) -> dict:
    return {"vehicle": {"name": name}, "named": named, "data_samples": 2000, "flight_s": 200.0,
            "identify": {"samples": 2000, "ratio_error": {"kf/m": 1e-5}, "fitted": {}, "truth": {}},
            "residual": {"samples": 800, "epochs": 100, "wall_s": 5.0, "accel_mae_norm": 0.1, "base_accel_mae_norm": 2.0},
            "duration_s": 20.0 if named else 10.0, "trajectories": ["m5", "e0", "e1"],
            "flights": flights or _flights(SCALE)}


@pytest.fixture
def parts() -> dict:
    p = {f"learn-{v}": _learn(v, True) for v in rv.VEHICLES}
    p["learn-family0-0"] = _learn("family0-0", False)
    for v in rv.VEHICLES:
        p[f"logs-{v}"] = {"logs": 6, "log_s": 20.0, "samples": 10000, "epochs": 100,
                          "flights": {plant: {"residual-logs": c["residual"]} for plant, c in _flights(SCALE).items()}}
        p[f"curve-{v}"] = {"points": [{"flights": k, "flight_s": 20.0 * k, "samples": 100 * k,
                                       "flights_flown": _flights(SCALE)["nominal"]["residual"]} for k in (1, 2)]}
    return p


def _failed(ctx, parts) -> list[str]:
    return [c["name"] for c in rv.merge_vehicle(ctx, parts)["checks"] if not c["ok"]]


def test_the_stage_holds_and_renders(tmp_path, parts):
    ctx = Context(tmp_path, quick=False, progress=False)
    d = rv.merge_vehicle(ctx, parts)
    assert _failed(ctx, parts) == []
    t = {(x["vehicle"], x["plant"]): x for x in d["targets"]}
    assert t[("paper", "nominal")]["best"] in ("identified",) and t[("paper", "nominal")]["vs_smc"] == pytest.approx(0.5)
    assert t[("paper", "nominal")]["reached"] and not t[("paper-x2", "nominal")]["reached"]     # 0.5 > 0.3
    assert (tmp_path / d["figure"]).is_file()
    title, body = report.render_vehicle(d)
    assert title == "Learning the vehicle" and "1 random vehicles" in body and "residual-logs" in body


def test_a_learned_divergence_where_the_smc_flew_fails(tmp_path, parts):
    ctx = Context(tmp_path, quick=False, progress=False)
    bad = copy.deepcopy(parts)
    bad["learn-family0-0"]["flights"]["challenged"]["residual"]["div"][2] = 1
    assert _failed(ctx, bad) == ["no learned model diverges on a flight the nominal SMC flies (every vehicle, plant "
                                 "and flight)"]
    both = copy.deepcopy(bad)       # the SMC diverged on that flight too: not the learned model's failure
    both["learn-family0-0"]["flights"]["challenged"]["smc"]["div"][2] = 1
    assert _failed(ctx, both) == []


@pytest.mark.parametrize("where", ["paper", "paper-x2", "family0-0"])
def test_a_residual_no_better_than_the_nominal_smc_fails(tmp_path, parts, where):
    ctx = Context(tmp_path, quick=False, progress=False)
    bad = copy.deepcopy(parts)
    bad[f"learn-{where}"]["flights"] = _flights(dict(SCALE, residual=1.02))
    failed = _failed(ctx, bad)
    assert len(failed) == 1 and "residual PDP below the nominal SMC" in failed[0]
    assert (where if where != "family0-0" else "random vehicles") in failed[0]
    assert _failed(Context(tmp_path, quick=True, progress=False), bad) == []       # --quick: shown, not judged


def test_an_identified_model_off_the_truth_fails(tmp_path, parts):
    ctx = Context(tmp_path, quick=False, progress=False)
    parts["learn-paper-x2"]["identify"]["ratio_error"]["kf/m"] = 0.02
    assert _failed(ctx, parts) == ["paper-x2: the identified parameters' ratios within 1 % of the truth"]


def test_an_identified_model_far_from_the_oracle_on_the_test_maneuver_fails(tmp_path, parts):
    ctx = Context(tmp_path, quick=False, progress=False)
    parts["learn-paper"]["flights"]["challenged"]["identified"]["tt"][0] *= 2.6     # 1.3x the oracle (0.5)
    assert _failed(ctx, parts) == ["paper: identified within 1.25x of the oracle on the test maneuver"]


def test_ratios_leave_out_the_flights_either_side_diverged_on():
    assert rv._ratios([1.0, 2.0, 3.0, 4.0, 5.0], [2.0, 2.0, 2.0, 2.0, 0.0], [0, 1, 0, 0, 0], [0, 0, 1, 0, 0]) == [0.5, 2.0]


def test_rows_take_the_test_maneuver_first_and_the_envelope_after(tmp_path, parts):
    f = _flights(SCALE, {("nominal", "residual"): [1, 0, 0]})
    f["nominal"]["residual"]["tt"] = [0.5, 0.1, 0.3, 0.2][:N]
    rows = {(r["plant"], r["controller"]): r for r in rv._rows("v", f)}
    r = rows[("nominal", "residual")]
    assert (r["m5"], r["m5_diverged"], r["envelope_median"], r["n"], r["diverged"]) == (0.5, 1, 0.2, 3, 1)
    assert r["diverged_where_smc_flew"] == 1 and r["ratios_smc"] == [0.1 / 0.02, 0.3 / 0.03]


@pytest.mark.parametrize("error, holds", [(0.0099, True), (0.01, False)])
def test_the_identified_ratios_must_be_strictly_within_1_percent(tmp_path, parts, error, holds):
    ctx = Context(tmp_path, quick=False, progress=False)
    parts["learn-paper"]["identify"]["ratio_error"]["kf/m"] = error
    c = next(c for c in rv.merge_vehicle(ctx, parts)["checks"] if c["name"].startswith("paper: the identified"))
    assert c["ok"] is holds and c["detail"] == f"worst {100 * error:.3g} %"


def test_identified_at_exactly_1_25x_the_oracle_holds(tmp_path, parts):
    ctx = Context(tmp_path, quick=False, progress=False)
    parts["learn-paper"]["flights"]["nominal"]["identified"]["tt"][0] = 1.25 * 0.005
    c = next(c for c in rv.merge_vehicle(ctx, parts)["checks"] if c["name"].startswith("paper: identified within"))
    assert c["ok"] and c["detail"] == "nominal 1.25x, challenged 1x"


def test_the_divergence_check_counts_the_flights_it_judged(tmp_path, parts):
    ctx = Context(tmp_path, quick=False, progress=False)
    c = next(c for c in rv.merge_vehicle(ctx, parts)["checks"] if c["name"].startswith("no learned model"))
    assert c["ok"] and c["detail"] == f"{3 * len(rv.PLANTS) * N} flights per controller"
    parts["learn-paper"]["flights"]["nominal"]["residual"]["div"][1] = 1
    c = next(c for c in rv.merge_vehicle(ctx, parts)["checks"] if c["name"].startswith("no learned model"))
    assert not c["ok"] and c["detail"] == "paper nominal residual (1)"


@pytest.mark.parametrize("where", ["paper", "family0-0"])
def test_a_residual_level_with_the_nominal_smc_fails(tmp_path, parts, where):
    ctx = Context(tmp_path, quick=False, progress=False)
    parts[f"learn-{where}"]["flights"] = _flights(dict(SCALE, residual=1.0))
    assert len(_failed(ctx, parts)) == 1


def test_every_controller_is_told_the_plants_servo():
    """The stage's flights: each controller's law is built for the plant it flies, the paper's law
    (slew 0) on the plant without challenges (an ideal servo) and 150 deg/s on the challenged one."""
    from tiltctl.vehicle import trajectory, vehicles
    from tiltctl.vehicle.plant import Challenges
    told = []

    def make(slew):
        told.append(slew)
        return rv._exact_smc()(slew)

    out = rv._fly({"smc": make}, vehicles.named("paper"), [trajectory.maneuver(5)], 0.05)
    assert told == [0.0, Challenges().servo_rate_dps] and set(out) == {"nominal", "challenged"}
    assert out["nominal"]["smc"]["div"] == [0] and len(out["challenged"]["smc"]["tt"]) == 1
