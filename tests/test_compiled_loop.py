"""The compiled closed loop (issue 28) against the Python reference loop it replaces.

Both loops run the same CasADi sources compiled by the same gcc without contraction, on the same
references and draws, so on one machine they agree bit for bit: every field of every flight result,
the log included (every float is an IEEE operation or the one libm both call). The bound the issue
states (TT-MAE within 1e-6 relative) is therefore met with zero; a test of equality is the stronger
check and what these assert. Seen failing: the rotor-speed limit of the compiled step raised by 1 rad/s
(the challenged flights differ), the servo reach of the safe output's beta_hat unclipped (the
envelope flights differ), the envelope flag left out (status counts differ)."""
from __future__ import annotations

import dataclasses
import sys
from pathlib import Path

import casadi as ca
import numpy as np
import pytest

from tiltctl.control.smc import SMC
from tiltctl.learning import envelope, nets
from tiltctl.learning.casadi_nets import SymbolicPDPSource
from tiltctl.vehicle import compiled_loop, model, sim, trajectory, vehicles
from tiltctl.vehicle.params import NOMINAL
from tiltctl.vehicle.plant import Challenges

sys.path.insert(0, str(Path(__file__).resolve().parent / "codegen"))
from test_envelope import _envelope  # noqa: E402

TRAJS = [trajectory.maneuver(5), trajectory.maneuver(1), *trajectory.Envelope().draw(1, seed=7)]


def _same(a: sim.FlightResult, b: sim.FlightResult):
    assert a.summary() == b.summary(), (a.summary(), b.summary())
    for k in sim.LOG_FIELDS:
        assert a.log[k].shape == b.log[k].shape and np.array_equal(a.log[k], b.log[k], equal_nan=True), k


def _both(ctrl, duration, challenges=Challenges(), trajs=TRAJS, log_every=37):
    seeds = list(range(1, len(trajs) + 1))
    py, _ = sim.simulate(ctrl, trajs, seeds, duration, challenges, log_every=log_every, loop="python")
    fast, _ = sim.simulate(ctrl, trajs, seeds, duration, challenges, log_every=log_every, loop="compiled")
    for a, b in zip(py, fast):
        _same(a, b)
    return py


@pytest.mark.parametrize("challenged", [False, True])
def test_the_exact_smc_flies_the_same_flights_compiled(challenged):
    """Nominal and with all five challenges (bias actuation errors, wind from its onset time),
    1.3 s: two chunks and a part of a third, logs at a rate that does not divide the chunk."""
    ch = Challenges.parse(None, all_on=challenged, wind_t_on=0.4)
    res = _both(SMC(), 1.3, ch)
    assert not any(r.diverged for r in res) and all(r.steps == 1300 for r in res)


def test_divergence_and_the_last_flight_down_are_booked_alike():
    """On five times the paper's parameter changes the nominal SMC diverges: the step, the TT-MAE of
    the part flown and the log up to it agree, for a batch in which every flight goes down."""
    ch = Challenges(vehicle=vehicles.named("paper-x5"))
    res = _both(SMC(slew_dps=0.0), 4.0, ch, log_every=10)
    assert all(r.diverged for r in res), [r.t_diverge for r in res]


def test_the_learned_source_with_its_envelope_flag():
    """A residual PDP (untrained: the nominal model through the nets' graph) with an envelope drawn
    from a small box: the flights leave it, and the compiled loop flags the same steps outside."""
    net_a, net_g = (nets.make_pdp("mlp", w, "wrap", residual=True) for w in "aG")
    src = SymbolicPDPSource(net_a, net_g, "pdp-mlp-residual", base=NOMINAL)
    src.envelope, src.outside = envelope.Envelope(_envelope("wrap")), "fly"
    res = _both(SMC(source=src), 1.0, Challenges.parse("wind,servo-rate"))
    assert any(r.status_counts.get("2", 0) > 0 for r in res), [r.status_counts for r in res]


class _FaultySource:
    """The exact model with a fault in each of two regions of the state, so that the flights pass
    through every status rule: a non-finite a where psi > PSI (the input rejected: the safe output, and
    beta_hat slewing towards it) and a zero G where phi > PHI (singular), fine elsewhere."""

    name, params = "faulty", NOMINAL
    PSI, PHI = 0.02, 0.01

    def symbolic(self, x):
        a, g = model.functions(NOMINAL.layout)["affine"](x, ca.DM(NOMINAL.vector()))
        a = a + 1e-30 * ca.sqrt(self.PSI - x[5])                    # NaN where psi > PSI
        return a, g * ca.if_else(x[3] > self.PHI, 0.0, 1.0)

    def reset(self, batch: int = 1) -> None:
        pass


def test_rejected_and_singular_steps_and_the_way_back_are_the_same_compiled():
    # "clip": on this flight its path enters both fault regions (the status rules do not depend on the
    # allocation; under "ls" the flight stays in the rejected region)
    res = _both(SMC(source=_FaultySource(), allocation="clip"), 1.5, Challenges.parse("servo-rate"))
    counts = [r.status_counts for r in res]
    assert all(c.get("-1", 0) > 0 and c.get("-2", 0) > 0 and c.get("0", 0) + c.get("1", 0) > 0 for c in counts[:2]), counts


def test_the_rotor_speed_limit_of_a_weaker_vehicle_binds_alike():
    """A vehicle whose rotors top out at 1.02 x hover while the controller plans with the nominal
    1200 rad/s: the plant's clip binds on most steps, in both loops."""
    weak = vehicles.Vehicle("weak", dataclasses.replace(NOMINAL, w_max=1.02 * NOMINAL.w_hover), "test")
    res = _both(SMC(), 1.0, Challenges(vehicle=weak))
    assert all(r.max_w > weak.params.w_max for r in res)


def test_what_the_compiled_loop_cannot_fly_flies_in_python():
    """The safe policy beyond an envelope and per-step actuation noise: "auto" takes the reference
    loop, "compiled" says why not, and an unknown loop or TILTCTL_LOOP is refused."""
    net_a, net_g = (nets.make_pdp("mlp", w, "wrap", residual=True) for w in "aG")
    src = SymbolicPDPSource(net_a, net_g, base=NOMINAL)
    src.envelope, src.outside = envelope.Envelope(_envelope("wrap")), "safe"
    safe = SMC(source=src)
    assert safe.loop_step() is None
    with pytest.raises(ValueError, match="no compiled step"):
        sim.simulate(safe, TRAJS[:1], [1], 0.01, loop="compiled")
    noise = Challenges.parse("actuation-error", actuation_mode="noise")
    with pytest.raises(ValueError, match="per-step actuation noise"):
        sim.simulate(SMC(), TRAJS[:1], [1], 0.01, noise, loop="compiled")
    from tiltctl.vehicle.plant import Plant
    assert compiled_loop.build(SMC(), Plant(noise, [1])) is None
    with pytest.raises(ValueError, match="loop: expected"):
        sim.simulate(SMC(), TRAJS[:1], [1], 0.01, loop="fast")


def test_the_environment_chooses_the_reference_loop(monkeypatch):
    monkeypatch.setenv("TILTCTL_LOOP", "python")
    assert compiled_loop.build(SMC(), _plant(), sim._env_loop("auto")) is None
    monkeypatch.setenv("TILTCTL_LOOP", "quick")
    with pytest.raises(ValueError, match="TILTCTL_LOOP"):
        sim.simulate(SMC(), TRAJS[:1], [1], 0.01)


def _plant():
    from tiltctl.vehicle.plant import Plant
    return Plant(Challenges(), [1])


def test_the_attitude_controller_flies_its_log_flights_compiled_to_rounding():
    """The attitude-only controller of the log flights: numpy's small matrix products run through BLAS
    (whose sums are the CPU's kernel's), the compiled step through CasADi's fixed sums, so the two loops
    agree to rounding: TT-MAE within 1e-9 relative (the issue asks 1e-6), every logged state within
    1e-9 and every command within 1e-9 rad/s, rad, the statuses equal. Seen failing with the attitude
    derivative gain 1 % off in the compiled step only."""
    from tiltctl.control.attitude import AttitudeController
    from tiltctl.learning.logs.flights import excitation_trajectory
    seeds = [1, 2]
    trajs = [excitation_trajectory(s) for s in seeds]
    for ch in (Challenges(), Challenges.parse("params,wind,motor-lag")):
        py, _ = sim.simulate(AttitudeController(seed=1), trajs, seeds, 3.0, ch, log_every=10, loop="python")
        fast, _ = sim.simulate(AttitudeController(seed=1), trajs, seeds, 3.0, ch, log_every=10, loop="compiled")
        for a, b in zip(py, fast):
            assert abs(a.tt_mae - b.tt_mae) <= 1e-9 * a.tt_mae, (a.tt_mae, b.tt_mae)
            assert np.abs(a.log["x"] - b.log["x"]).max() <= 1e-9
            assert np.abs(a.log["u"] - b.log["u"]).max() <= 1e-9
            assert a.status_counts == b.status_counts and a.steps == b.steps and not a.diverged


def test_the_learned_plant_flies_compiled_around_its_nets():
    """The learned model as the plant (an MX step calling the nets): the loop's step becomes an MX
    function around the same calls, and the flights are the reference loop's bit for bit."""
    from tiltctl.learning.learned_plant import LearnedPlant
    sys.path.insert(0, str(Path(__file__).resolve().parent))
    from test_casadi_nets import scaled_nets
    na, ng, _ = scaled_nets("lstm")
    ch = Challenges.parse("motor-lag,servo-rate,actuation-error")
    py, fast = (sim.simulate(SMC(), TRAJS[:2], [1, 2], 1.2, ch, log_every=50, loop=loop,
                             plant=LearnedPlant(na, ng, ch, [1, 2]))[0] for loop in ("python", "compiled"))
    for a, b in zip(py, fast):
        _same(a, b)


def test_auto_flies_a_short_flight_in_python_until_its_loop_is_compiled():
    """A flight shorter than AUTO_MIN_STEPS whose loop was never built takes the Python loop (its build
    would cost more); once built, or for a long flight, auto takes the compiled one."""
    import os
    from tiltctl.control.smc import Gains
    from tiltctl.vehicle.plant import Plant
    lam = 1.5 + int.from_bytes(os.urandom(4), "little") * 1e-12      # a loop no cache holds yet
    ctl, plant = SMC(gains=Gains(lam=(lam, 1.5, 1.3, 22.0, 22.0, 10.0))), Plant(Challenges(), [1])
    short, long_ = compiled_loop.AUTO_MIN_STEPS - 1, compiled_loop.AUTO_MIN_STEPS
    assert compiled_loop.build(ctl, plant, "auto", short) is None
    assert compiled_loop.build(ctl, plant, "compiled", short) is not None      # asked for: built
    assert compiled_loop.build(ctl, plant, "auto", short) is not None          # built now: used
    other = SMC(gains=Gains(lam=(lam + 1e-9, 1.5, 1.3, 22.0, 22.0, 10.0)))
    assert compiled_loop.build(other, plant, "auto", long_) is not None
