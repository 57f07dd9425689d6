"""B3.1 exponential and B3.2 delayed linear charging."""

import pytest

from core.behaviours.charge import delayed_linear_charge, exponential_charge
from core.behaviours.params import BehaviourParams
from tests.core.behaviours.helpers import DT_S, packed

DEFAULTS = BehaviourParams()


@pytest.mark.parametrize("energy", [0.1, 0.5, 0.9])
def test_exponential_charge_multiplies_by_one_plus_ce_dt(energy):
    c_e = DEFAULTS.charge_exponential_rate_per_s
    assert exponential_charge(energy, DT_S, packed()) == energy * (1.0 + c_e * DT_S)
    assert exponential_charge(energy, DT_S, packed(charge_exponential_rate_per_s=2.5)) == (
        energy * (1.0 + 2.5 * DT_S)
    )


def test_exponential_charge_is_capped_at_full():
    assert exponential_charge(0.999, DT_S, packed(charge_exponential_rate_per_s=5.0)) == 1.0
    assert exponential_charge(1.0, DT_S, packed()) == 1.0
    assert exponential_charge(0.0, DT_S, packed()) == 0.0  # an empty battery stays empty


def test_exponential_charge_compounds():
    bp = packed(charge_exponential_rate_per_s=0.5)
    energy = 0.2
    for _ in range(50):
        energy = exponential_charge(energy, DT_S, bp)
    assert energy == pytest.approx(0.2 * (1.0 + 0.5 * DT_S) ** 50, rel=1e-12)


@pytest.mark.parametrize("delay", [0, 1, 10, 25])
def test_delayed_linear_charge_waits_delay_charging_steps_then_adds_cd_dt(delay):
    c_d = 0.3
    bp = packed(charge_delay_steps=delay, charge_linear_rate_per_s=c_d)
    energy = 0.4
    for step in range(delay + 20):
        after = delayed_linear_charge(energy, step, DT_S, bp)
        if step < delay:
            assert after == energy, f"charged during delay step {step}"
        else:
            assert after == energy + c_d * DT_S
        energy = after
    assert energy == pytest.approx(0.4 + 20 * c_d * DT_S, abs=1e-12)


def test_delayed_linear_charge_is_capped_at_full():
    bp = packed(charge_delay_steps=0, charge_linear_rate_per_s=1.0)
    assert delayed_linear_charge(0.995, 0, DT_S, bp) == 1.0
